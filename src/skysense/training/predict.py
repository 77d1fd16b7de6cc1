"""Segmenting images with a torch model: ``TorchSegmenter`` (a ``.pt`` file) and the batched
prediction the trainer validates with. Same pre- and post-processing as the ONNX runtime."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import nn

from skysense.core.errors import ModelFormatError
from skysense.formats.model import OUTPUT_DETECTIONS, OUTPUT_PROTOS, input_hw
from skysense.formats.segmentation import Segmentation
from skysense.training.checkpoint import load_checkpoint, load_model
from skysense.training.data import ImgSize, prepare_image
from skysense.training.postprocess import non_max_suppression, to_segmentation


def check_finite(det: torch.Tensor, protos: torch.Tensor, path: str | Path) -> None:
    """Refuse NaN or infinite model outputs, with the ONNX runtime's words.

    NaN scores fail every threshold, so they would read as "no clouds".

    Raises:
        ModelFormatError: ``det`` or ``protos`` holds a value that is not finite.
    """
    for name, out in ((OUTPUT_DETECTIONS, det), (OUTPUT_PROTOS, protos)):
        bad = int((~torch.isfinite(out)).sum())
        if bad:
            raise ModelFormatError(
                f"model returned NaN or infinite values in {name} ({bad} of {out.numel()}): "
                "its weights are broken (a diverged training?); refusing to report no clouds",
                Path(path))


@torch.no_grad()
def segment_batch(
    model: nn.Module,
    images: Sequence[np.ndarray],
    imgsz: ImgSize,
    conf: float = 0.25,
    iou: float = 0.7,
    max_det: int = 300,
    device: torch.device | str = "cpu",
    source: str | Path | None = None,
) -> list[Segmentation]:
    """Segment a few images with an eval-mode model.

    Args:
        model: a skysense segmenter (its ``cfg`` gives channels and classes).
        images: (H, W) or (H, W, 3) BGR uint8 images, any sizes.
        imgsz: the network input: one side or (height, width), multiples of 32.
        conf: decoding confidence threshold (Ultralytics' predict default).
        iou: NMS IoU threshold (likewise).
        max_det: detections kept per image (likewise).
        device: where the model is.
        source: the model's file; given, NaN or infinite outputs raise ``ModelFormatError``
            naming it (``check_finite``); None (validation during training) lets them pass.
    """
    cfg = model.cfg
    prepared = [prepare_image(im, imgsz, cfg.in_channels) for im in images]
    x = torch.from_numpy(np.stack([p[0] for p in prepared])).to(device).float().div_(255)
    raw = model(x)
    out0, proto = model.decode(raw) if isinstance(raw, dict) else raw
    if source is not None:
        check_finite(out0, proto, source)
    dets = non_max_suppression(out0, cfg.nc, conf, iou, max_det)
    return [to_segmentation(d, proto[i], prepared[i][1], cfg.nc) for i, d in enumerate(dets)]


class TorchSegmenter:
    """A ``.pt`` checkpoint as a segmenter: ``seg(image) -> Segmentation``.

    Args:
        checkpoint_path: a skysense checkpoint (``best.pt`` / ``last.pt``).
        conf: confidence threshold (strictly above).
        iou: NMS IoU threshold.
        max_det: at most this many instances per image.
        imgsz: network input (side or (h, w)); default the checkpoint's training size.
        device: ``"cpu"`` or a CUDA device.

    Examples:
        >>> seg = TorchSegmenter("runs/train/best.pt")
        >>> out = seg(cv2.imread("frame.png"))
        >>> out.cloud_mask.mean()
    """

    def __init__(
        self,
        checkpoint_path: str | Path,
        conf: float = 0.25,
        iou: float = 0.7,
        max_det: int = 300,
        imgsz: ImgSize | None = None,
        device: str = "cpu",
    ) -> None:
        ckpt = load_checkpoint(checkpoint_path)
        self.path = Path(checkpoint_path)
        self.model = load_model(checkpoint_path).to(device)
        self.device = torch.device(device)
        self.imgsz = input_hw(imgsz or ckpt.get("imgsz") or 640)  # ValueError if not /32
        self.names = dict(
            enumerate(ckpt.get("names") or [str(i) for i in range(self.model.cfg.nc)])
        )
        self.conf, self.iou, self.max_det = conf, iou, max_det

    @property
    def channels(self) -> int:
        """Input channels the model takes (images are converted to them)."""
        return int(self.model.cfg.in_channels)

    def __call__(self, image: np.ndarray) -> Segmentation:
        """Segment one BGR (or gray) uint8 image; masks and boxes in its own pixels."""
        t0 = time.perf_counter()
        seg = segment_batch(
            self.model, [image], self.imgsz, self.conf, self.iou, self.max_det, self.device,
            source=self.path,
        )[0]
        seg.timing_ms["total"] = (time.perf_counter() - t0) * 1000
        return seg
