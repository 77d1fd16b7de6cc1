"""Segmenter on hand-made YOLOv8-seg ONNX files whose right answers are worked out by hand.

The models (skysense.export.fixed_model) return fixed head outputs for a 64x64 input: 84 anchors
(8x8 + 4x4 + 2x2 at strides 8, 16, 32), prototypes 16x16. Prototype 0 is +1 everywhere (mask =
its box); prototype 1 is +1 on proto columns 0-7 and -1 on 8-15, which bilinear upsampling to
64 px turns into a step exactly at input column 32 (column 31 samples proto x 7.375 -> +0.25,
column 32 samples 7.625 -> -0.25).
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from skysense.core.errors import DataError, ModelFormatError, ShapeError
from skysense.inference import Segmenter

onnx = pytest.importorskip("onnx")
from skysense.export.fixed_model import write_fixed_output_model  # noqa: E402

NC, NM, A = 2, 32, 84
META = {"names": {0: "cloud", 1: "other"}, "task": "segment", "stride": 32, "imgsz": [64, 64]}


def raw_rows() -> np.ndarray:
    """(4 + 2 + 32, 84): six candidate anchors, the rest scoring 0."""
    o = np.zeros((4 + NC + NM, A), np.float32)

    def put(a: int, xywh: tuple[float, ...], cls: int, score: float, proto: int) -> None:
        o[:4, a] = xywh
        o[4 + cls, a] = score
        o[4 + NC + proto, a] = 1.0

    put(0, (20, 20, 16, 16), 0, 0.9, 0)   # kept: box 12..28
    put(1, (21, 21, 16, 16), 0, 0.8, 0)   # IoU 0.78 with anchor 0, same class: suppressed
    put(2, (21, 21, 16, 16), 1, 0.7, 0)   # other class: kept unless agnostic
    put(3, (48, 40, 10, 20), 1, 0.6, 0)   # kept: box 43..53 x 30..50
    put(4, (10, 50, 8, 8), 0, 0.2, 0)     # below conf 0.25
    put(5, (32, 48, 30, 12), 0, 0.5, 1)   # box 17..47 x 42..54, mask only left of column 32
    put(6, (56, 8, 6, 6), 0, 0.4, 2)      # proto 2 is all zero: empty mask, dropped
    return o


def protos() -> np.ndarray:
    p = np.zeros((NM, 16, 16), np.float32)
    p[0] = 1.0
    p[1, :, :8], p[1, :, 8:] = 1.0, -1.0
    return p


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory: pytest.TempPathFactory):
    return tmp_path_factory.mktemp("seg_models")


@pytest.fixture(scope="module")
def raw_model(model_dir):
    return write_fixed_output_model(model_dir / "raw.onnx", raw_rows(), protos(), metadata=META)


def box_mask(h: int, w: int, x1: int, y1: int, x2: int, y2: int) -> np.ndarray:
    m = np.zeros((h, w), bool)
    m[y1:y2, x1:x2] = True
    return m


def test_raw_head_decodes_to_the_hand_worked_instances(raw_model) -> None:
    out = Segmenter(raw_model, conf=0.25, iou=0.7)(np.zeros((64, 64, 3), np.uint8))
    np.testing.assert_allclose(out.scores, [0.9, 0.7, 0.6, 0.5], rtol=1e-6)
    np.testing.assert_array_equal(out.classes, [0, 1, 1, 0])
    np.testing.assert_allclose(out.boxes, [[12, 12, 28, 28], [13, 13, 29, 29], [43, 30, 53, 50],
                                           [17, 42, 47, 54]])
    np.testing.assert_array_equal(out.masks[0], box_mask(64, 64, 12, 12, 28, 28))
    np.testing.assert_array_equal(out.masks[2], box_mask(64, 64, 43, 30, 53, 50))
    np.testing.assert_array_equal(out.masks[3], box_mask(64, 64, 17, 42, 32, 54))
    np.testing.assert_array_equal(out.cloud_mask, out.masks.any(axis=0))
    assert set(out.timing_ms) >= {"preprocess", "inference", "postprocess"}


def test_agnostic_nms_and_max_det_and_class_filter(raw_model) -> None:
    img = np.zeros((64, 64, 3), np.uint8)
    agn = Segmenter(raw_model, agnostic=True)(img)
    np.testing.assert_allclose(agn.scores, [0.9, 0.6, 0.5], rtol=1e-6)
    assert len(Segmenter(raw_model, max_det=2)(img)) == 2
    only1 = Segmenter(raw_model, classes=[1])(img)
    np.testing.assert_array_equal(only1.classes, [1, 1])
    low = Segmenter(raw_model, conf=0.1)(img)
    assert 0.2 in np.round(low.scores, 6)


def test_letterbox_maps_boxes_and_masks_back_to_a_wide_image(raw_model) -> None:
    # 32x64 image: gain 1, 16 px padding on top; box 0 (input y 12..28) -> image y -4..12,
    # clipped to 0..12; the step of proto 1 stays at column 32.
    out = Segmenter(raw_model)(np.zeros((32, 64, 3), np.uint8))
    assert out.masks.shape[1:] == (32, 64)
    np.testing.assert_allclose(out.boxes[0], [12, 0, 28, 12])
    np.testing.assert_array_equal(out.masks[0], box_mask(32, 64, 12, 0, 28, 12))
    # Instance 5 (input y 42..54) lies in the bottom padding beyond the image (y >= 48 -> > 32):
    # its box clips to y 26..32.
    k = int(np.flatnonzero(np.isclose(out.scores, 0.5))[0])
    np.testing.assert_allclose(out.boxes[k], [17, 26, 47, 32])
    np.testing.assert_array_equal(out.masks[k], box_mask(32, 64, 17, 26, 32, 32))


def test_letterbox_scales_a_large_image(raw_model) -> None:
    # 128x256 -> gain 0.25, resized 32x64, top pad 16: box 0 -> (48, 0, 112, 48).
    out = Segmenter(raw_model)(np.zeros((128, 256), np.uint8))
    np.testing.assert_allclose(out.boxes[0], [48, 0, 112, 48])
    assert out.masks[0, :48, 48:112].all() and out.masks[0].sum() == 48 * 64


def test_end_to_end_rows_from_metadata_and_from_shape(model_dir) -> None:
    rows = np.zeros((300, 6 + NM), np.float32)
    rows[0, :6] = [4, 4, 20, 12, 0.95, 1]
    rows[1, :6] = [4, 4, 20, 12, 0.90, 1]  # final rows: no NMS, the overlap stays
    rows[2, :6] = [30, 30, 60, 60, 0.10, 0]
    rows[:3, 6] = 1.0
    meta = dict(META, end2end=True)
    for name, md in (("e2e_meta.onnx", meta), ("e2e_shape.onnx", {"names": META["names"]})):
        path = write_fixed_output_model(model_dir / name, rows, protos(), metadata=md)
        seg = Segmenter(path, conf=0.25)
        assert seg.end2end
        out = seg(np.zeros((64, 64, 3), np.uint8))
        np.testing.assert_allclose(out.scores, [0.95, 0.90], rtol=1e-6)
        np.testing.assert_allclose(out.boxes, [[4, 4, 20, 12]] * 2)
        np.testing.assert_array_equal(out.classes, [1, 1])


def test_nms_export_args_mean_end_to_end(model_dir) -> None:
    rows = np.zeros((300, 6 + NM), np.float32)
    path = write_fixed_output_model(model_dir / "nmsargs.onnx", rows, protos(),
                                    metadata=dict(META, end2end=False, args={"nms": True}))
    assert Segmenter(path).end2end


def test_float16_io_gives_the_same_instances(model_dir, raw_model) -> None:
    half = write_fixed_output_model(model_dir / "half.onnx", raw_rows(), protos(), metadata=META,
                                    float16=True)
    img = np.zeros((48, 64, 3), np.uint8)
    a, b = Segmenter(raw_model)(img), Segmenter(half)(img)
    np.testing.assert_allclose(a.boxes, b.boxes, atol=0.05)
    np.testing.assert_array_equal(a.masks, b.masks)


def test_batches_equal_single_calls(model_dir, raw_model) -> None:
    imgs = [np.zeros((64, 64, 3), np.uint8), np.zeros((32, 64, 3), np.uint8),
            np.zeros((100, 40), np.uint8)]
    static2 = write_fixed_output_model(model_dir / "b2.onnx", raw_rows(), protos(),
                                       input_shape=(2, 3, 64, 64), metadata=dict(META, batch=2))
    for path, kwargs in ((raw_model, {}), (raw_model, {"max_batch": 2}), (static2, {})):
        seg = Segmenter(path, **kwargs)
        batch = seg(imgs)
        assert isinstance(batch, list) and len(batch) == 3
        for img, got in zip(imgs, batch, strict=True):
            one = seg(img)
            np.testing.assert_array_equal(one.boxes, got.boxes)
            np.testing.assert_array_equal(one.masks, got.masks)


def test_channel_conversion_is_said_once(model_dir, raw_model, caplog) -> None:
    seg = Segmenter(raw_model)
    with caplog.at_level(logging.WARNING, logger="skysense.inference.segmenter"):
        seg(np.zeros((64, 64), np.uint8))
        seg(np.zeros((64, 64, 1), np.uint8))
    said = [r for r in caplog.records if "grayscale" in r.getMessage()]
    assert len(said) == 1
    gray = write_fixed_output_model(model_dir / "gray.onnx", raw_rows(), protos(),
                                    input_shape=(1, 1, 64, 64), metadata=dict(META, channels=1))
    seg1 = Segmenter(gray)
    assert seg1.channels == 1
    x, _ = seg1.preprocess(np.full((64, 64, 3), (10, 20, 30), np.uint8))
    assert x.shape == (1, 64, 64)
    # cv2 BGR -> gray: 0.299 R + 0.587 G + 0.114 B = 0.299*30 + 0.587*20 + 0.114*10 = 21.85 -> 22
    assert x[0, 0, 0] == pytest.approx(22 / 255)


def test_preprocess_is_rgb_over_255_with_114_padding(raw_model) -> None:
    seg = Segmenter(raw_model)
    img = np.zeros((32, 64, 3), np.uint8)
    img[..., 0] = 200  # blue in BGR
    x, lb = seg.preprocess(img)
    assert x.dtype == np.float32 and x.shape == (3, 64, 64)
    assert (lb.top, lb.left) == (16, 0)
    assert x[2, 20, 5] == pytest.approx(200 / 255) and x[0, 20, 5] == 0  # B went last (RGB)
    assert x[:, 0, 0] == pytest.approx([114 / 255] * 3)


def test_bad_model_files_raise_model_format_error(tmp_path, raw_model) -> None:
    text = tmp_path / "notes.onnx"
    text.write_text("this is not a model\n")
    cut = tmp_path / "cut.onnx"
    cut.write_bytes(raw_model.read_bytes()[: raw_model.stat().st_size // 2])
    for path in (text, cut, tmp_path / "missing.onnx"):
        with pytest.raises(ModelFormatError, match=path.name):
            Segmenter(path)


def test_a_classifier_is_refused(tmp_path) -> None:
    from onnx import TensorProto, helper

    graph = helper.make_graph(
        [helper.make_node("ReduceMean", ["images"], ["m"], axes=[2, 3], keepdims=0),
         helper.make_node("MatMul", ["m", "w"], ["logits"])],
        "classifier",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, 64, 64])],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 10])],
        [helper.make_tensor("w", TensorProto.FLOAT, [3, 10], np.ones(30, np.float32))],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    path = tmp_path / "classifier.onnx"
    onnx.save(model, str(path))
    with pytest.raises(ModelFormatError, match="not YOLOv8-seg"):
        Segmenter(path)


def test_wrong_channel_count_in_output0_is_refused(tmp_path) -> None:
    rows = np.zeros((4 + 3 + NM, A), np.float32)  # 3 classes of scores but 2 names
    path = write_fixed_output_model(tmp_path / "wrong.onnx", rows, protos(), metadata=META)
    with pytest.raises(ModelFormatError, match="channels"):
        Segmenter(path)


def test_bad_images_raise(tmp_path, raw_model) -> None:
    seg = Segmenter(raw_model)
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"\x89PNG not really")
    with pytest.raises(DataError, match=r"junk\.png"):
        seg(junk)
    with pytest.raises(DataError, match="not found"):
        seg(tmp_path / "none.png")
    with pytest.raises(DataError, match="uint8"):
        seg(np.zeros((8, 8, 3), np.float32))
    with pytest.raises(ShapeError):
        seg(np.zeros((8, 8, 2), np.uint8))
    with pytest.raises(DataError, match="empty"):
        seg(np.zeros((0, 8, 3), np.uint8))


def test_mask_product_runs_on_one_blas_thread_and_restores_it() -> None:
    """Multi-threaded OpenBLAS workers left spinning after the mask product took the cores
    from the next frame's inference (96 vs 46 ms per frame); the product runs on one thread,
    and the process's own setting is back afterwards."""
    from threadpoolctl import threadpool_info

    from skysense.inference.decode import one_blas_thread

    def blas_threads() -> list[int]:
        return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

    before = blas_threads()
    with one_blas_thread():
        assert blas_threads() and set(blas_threads()) == {1}
    assert blas_threads() == before


# --- the operating threshold: metadata ``conf``, explicit and per-call overrides -------------
# raw_rows() keeps (after NMS, empty mask dropped) scores 0.9, 0.7, 0.6, 0.5 and 0.2.


def test_a_file_without_conf_runs_at_ultralytics_default(raw_model) -> None:
    seg = Segmenter(raw_model)
    assert (seg.conf, seg.conf_source, seg.model_conf) == (0.25, "default", None)
    np.testing.assert_allclose(seg(np.zeros((64, 64, 3), np.uint8)).scores, [0.9, 0.7, 0.6, 0.5],
                               rtol=1e-6)
    assert "default" in seg.conf_note and "0.25" in seg.conf_note


def test_the_models_own_conf_is_used_and_an_explicit_one_wins(model_dir) -> None:
    path = write_fixed_output_model(model_dir / "own.onnx", raw_rows(), protos(),
                                    metadata=dict(META, conf=0.55))
    img = np.zeros((64, 64, 3), np.uint8)
    own = Segmenter(path)
    assert (own.conf, own.conf_source, own.model_conf) == (0.55, "model", 0.55)
    np.testing.assert_allclose(own(img).scores, [0.9, 0.7, 0.6], rtol=1e-6)
    given = Segmenter(path, conf=0.1)
    assert (given.conf, given.conf_source, given.model_conf) == (0.1, "argument", 0.55)
    np.testing.assert_allclose(given(img).scores, [0.9, 0.7, 0.6, 0.5, 0.2], rtol=1e-6)


def test_a_per_call_conf_applies_to_that_call_only(model_dir) -> None:
    path = write_fixed_output_model(model_dir / "own2.onnx", raw_rows(), protos(),
                                    metadata=dict(META, conf=0.55))
    seg = Segmenter(path)
    img = np.zeros((64, 64, 3), np.uint8)
    np.testing.assert_allclose(seg(img, conf=0.65).scores, [0.9, 0.7], rtol=1e-6)
    np.testing.assert_allclose(seg.predict(img, conf=0.3).scores, [0.9, 0.7, 0.6, 0.5],
                               rtol=1e-6)
    both = seg([img, img], conf=0.95)
    assert [len(r) for r in both] == [0, 0]
    assert seg.conf == 0.55 and len(seg(img)) == 3  # the instance's threshold is unchanged


def test_bad_conf_values_are_named(model_dir, raw_model) -> None:
    from skysense.core.errors import ConfigError

    for bad in ("1.5", "'high'", "0"):
        path = write_fixed_output_model(model_dir / "badconf.onnx", raw_rows(), protos(),
                                        metadata=dict(META, conf=bad))
        with pytest.raises(ModelFormatError, match=r"badconf\.onnx.*metadata 'conf'"):
            Segmenter(path)
    with pytest.raises(ConfigError, match=r"conf must be a number in \[0, 1\]"):
        Segmenter(raw_model, conf=1.5)
    with pytest.raises(ConfigError):
        Segmenter(raw_model)(np.zeros((64, 64, 3), np.uint8), conf=-0.1)
