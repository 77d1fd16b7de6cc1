"""Our Segmenter and Ultralytics' own predictor agree on a Ultralytics-exported YOLOv8n-seg.

Skipped where ``ultralytics`` is not installed (it is only in the ``[dev]`` extra, AGPL, never a
runtime dependency). The model is built from its yaml (no download) with a fixed seed. An untrained
head scores ~1e-5 everywhere with massive ties (and BatchNorm running stats of 0/1 flatten the
features), so before exporting: BatchNorm statistics are calibrated on the test images, and the
box, class and mask-coefficient convs get spread weights and biases (scores spread over (0, 1)
without saturating, boxes of a few cells, masks that do not fill their boxes). Ultralytics runs
offline with its settings folder in tmp, and any outbound connection during the test is an error.
"""

from __future__ import annotations

import importlib.util
import socket
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(importlib.util.find_spec("ultralytics") is None,
                                reason="ultralytics not installed (pip install -e .[dev])")

IMGSZ = 320
CONF = 0.25


def _guard_network(mp: pytest.MonkeyPatch) -> None:
    real = socket.socket.connect

    def connect(self, address):
        host = address[0] if isinstance(address, tuple) else str(address)
        if isinstance(address, tuple) and host not in ("127.0.0.1", "::1", "localhost"):
            raise OSError(f"test blocked a network connection to {address}")
        return real(self, address)

    mp.setattr(socket.socket, "connect", connect)


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory):
    """(raw.onnx, nms.onnx, ultralytics.YOLO class) built in an offline, tmp-only Ultralytics."""
    root = tmp_path_factory.mktemp("ultralytics")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("YOLO_CONFIG_DIR", str(root / "settings"))
        mp.setenv("YOLO_OFFLINE", "1")
        mp.setenv("YOLO_AUTOINSTALL", "False")
        mp.setenv("YOLO_VERBOSE", "False")
        mp.chdir(root)
        _guard_network(mp)
        import cv2
        import torch
        from ultralytics import YOLO

        with torch.random.fork_rng():
            torch.manual_seed(0)
            yolo = YOLO("yolov8n-seg.yaml")
            net = yolo.model
            g = torch.Generator().manual_seed(0)
            bns = [m for m in net.modules() if isinstance(m, torch.nn.BatchNorm2d)]
            for bn in bns:
                bn.reset_running_stats()
                bn.momentum = None  # cumulative average over the calibration batches
            net.train()  # statistics of the test images (random-noise statistics saturate them)
            with torch.no_grad():
                net(torch.from_numpy(np.stack([
                    cv2.resize(im, (IMGSZ, IMGSZ))[..., ::-1].transpose(2, 0, 1) / 255.0
                    for im in _images()]).astype(np.float32)))
            net.eval()
            for bn in bns:
                bn.momentum = 0.03
            head = net.model[-1]
            with torch.no_grad():
                for seq in head.cv3:  # class logits: spread, so scores do not tie
                    seq[-1].weight.normal_(0, 0.05, generator=g)
                    seq[-1].bias.uniform_(-3.5, -1, generator=g)
                for seq in head.cv2:  # DFL bins favour short distances: boxes of 1-4 cells
                    seq[-1].weight.normal_(0, 0.05, generator=g)
                    seq[-1].bias.copy_(torch.arange(16.0).mul(-0.6).repeat(4))
                for seq in head.cv4:  # mask coefficients
                    seq[-1].weight.normal_(0, 0.05, generator=g)
                    seq[-1].bias.zero_()
        nms = root / "yolov8n-seg-nms.onnx"
        out = yolo.export(format="onnx", imgsz=IMGSZ, opset=17, simplify=True, nms=True,
                          conf=CONF, iou=0.7, verbose=False)
        Path(out).resolve().replace(nms)  # both exports write yolov8n-seg.onnx in the cwd
        raw = Path(yolo.export(format="onnx", imgsz=IMGSZ, opset=17, simplify=True,
                               verbose=False)).resolve()
        yield raw, nms, YOLO


def _images() -> list[np.ndarray]:
    """Textured images of several shapes: square, wide, tall, odd sizes (odd letterbox pads)."""
    import cv2

    rng = np.random.default_rng(0)
    out = []
    for h, w in ((480, 640), (333, 500), (320, 320), (641, 300)):
        img = cv2.GaussianBlur(rng.integers(0, 255, (h, w, 3), dtype=np.uint8), (0, 0), 3)
        for _ in range(8):
            colour = tuple(int(v) for v in rng.integers(0, 255, 3))
            centre = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            cv2.circle(img, centre, int(rng.integers(10, 80)), colour, -1)
        out.append(img)
    return out


_LOADED: dict = {}


def _ultralytics_predict(yolo_cls, path, img):
    model = _LOADED.setdefault(str(path), yolo_cls(str(path), task="segment"))
    r = model.predict(img, conf=CONF, iou=0.7, retina_masks=True, verbose=False)[0]
    n = len(r.boxes)
    masks = r.masks.data.numpy().astype(bool) if n else np.zeros((0, *img.shape[:2]), bool)
    return (r.boxes.xyxy.numpy(), r.boxes.conf.numpy(), r.boxes.cls.numpy().astype(int), masks)


def _assert_same(ours, theirs, min_instances: int) -> None:
    """Same instances in the same (descending score) order: boxes within 1 px, mask IoU >= 0.99.

    Order is compared, not matched: with the spread scores, NMS order is unique, and clipped
    boxes of two instances can coincide, which would confuse a box-based matching.
    """
    boxes, scores, classes, masks = theirs
    assert len(ours) == len(boxes) >= min_instances
    np.testing.assert_array_equal(ours.classes, classes)
    np.testing.assert_allclose(ours.scores, scores, atol=1e-4)
    off = np.abs(ours.boxes - boxes).max(axis=1)
    assert off.max() <= 1.0, f"instance {int(off.argmax())}: box off by {off.max():.2f} px"
    inter = np.logical_and(ours.masks, masks).sum(axis=(1, 2))
    union = np.logical_or(ours.masks, masks).sum(axis=(1, 2))
    iou = inter / np.maximum(union, 1)
    assert iou.min() >= 0.99, f"instance {int(iou.argmin())}: mask IoU {iou.min():.4f}"
    # The test means something only if the masks are not just their boxes.
    w, h = boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]
    fill = masks.sum(axis=(1, 2)) / np.maximum(w * h, 1)
    assert (fill < 0.9).mean() > 0.2


def test_raw_export_same_boxes_and_masks_as_ultralytics(exported) -> None:
    from skysense.inference import Segmenter

    raw, _, yolo_cls = exported
    seg = Segmenter(raw, conf=CONF, iou=0.7)
    assert not seg.end2end and seg.nc == 80 and seg.input_shape == (IMGSZ, IMGSZ)
    for img in _images():
        _assert_same(seg(img), _ultralytics_predict(yolo_cls, raw, img), min_instances=20)


def test_nms_in_graph_export_reads_as_end_to_end(exported) -> None:
    from skysense.inference import Segmenter

    _, nms, yolo_cls = exported
    seg = Segmenter(nms, conf=CONF)
    assert seg.end2end  # found from metadata args['nms'] (its 'end2end' prop says False)
    for img in _images()[:2]:
        _assert_same(seg(img), _ultralytics_predict(yolo_cls, nms, img), min_instances=20)


def test_ultralytics_reads_our_export_like_we_do(exported, tmp_path) -> None:
    """The other direction: Ultralytics' predictor on a skysense export gives our instances."""
    import cv2
    import torch

    from skysense.export.onnx_export import export_onnx
    from skysense.inference import Segmenter
    from skysense.training.checkpoint import model_config_dict, save_checkpoint
    from skysense.training.config import resolve_model_config
    from skysense.training.model import create_model

    size = 160
    cfg = resolve_model_config("n").for_data(nc=1, in_channels=3)
    imgs = _images()
    with torch.random.fork_rng():
        torch.manual_seed(0)
        model = create_model(cfg)
        g = torch.Generator().manual_seed(1)
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.reset_running_stats()
                m.momentum = None
        model.train()
        with torch.no_grad():
            model(torch.from_numpy(np.stack([
                cv2.resize(im, (size, size))[..., ::-1].transpose(2, 0, 1) / 255.0
                for im in imgs]).astype(np.float32)))
            for seq in model.head.cv2:
                seq[-1].weight.normal_(0, 0.05, generator=g)
                seq[-1].bias.copy_(torch.arange(16.0).mul(-0.6).repeat(4))
            for seq in model.head.cv3:
                seq[-1].weight.normal_(0, 0.05, generator=g)
                seq[-1].bias.uniform_(-2, -1, generator=g)
        model.eval()
    ckpt = save_checkpoint(tmp_path / "best.pt", {
        "model_config": model_config_dict(cfg), "model": model.state_dict(),
        "names": ["cloud"], "imgsz": size, "channels": 3})
    path = export_onnx(ckpt, tmp_path / "ours.onnx", simplify=True).path
    seg = Segmenter(path, conf=CONF, iou=0.7)
    yolo_cls = exported[2]
    for img in imgs[:3]:
        _assert_same(seg(img), _ultralytics_predict(yolo_cls, path, img), min_instances=5)
