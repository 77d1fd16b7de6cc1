"""int8 export: a trained toy model quantised, its masks checked against the float model's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")

from skysense.cli import main  # noqa: E402
from skysense.core.errors import ModelFormatError  # noqa: E402
from skysense.core.paths import REPO_CONFIGS  # noqa: E402
from skysense.datasets.toy import make_toy_dataset  # noqa: E402
from skysense.export.quantize import dataset_images, quantize_int8  # noqa: E402
from skysense.inference import Segmenter  # noqa: E402


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """(toy dataset, checkpoint, float export) of the CI recipe trained for two epochs."""
    root = tmp_path_factory.mktemp("q")
    data = root / "toy"
    make_toy_dataset(data, 16, 8, size=(128, 96), channels=3, seed=0)
    run = root / "run"
    ci = str(REPO_CONFIGS / "train" / "ci.yaml")
    # 2 of the recipe's 5 epochs: the int8 model is judged against this float one, not the truth
    assert main(["train", "--config", ci, "--data", str(data), "--out", str(run),
                 "--epochs", "2"]) == 0
    float_path = root / "float.onnx"
    assert main(["export", "--weights", str(run / "last.pt"), "--out", str(float_path),
                 "--conf", "0.3"]) == 0
    return data, run / "last.pt", float_path


def test_int8_export_keeps_layout_metadata_and_masks(trained, tmp_path, capsys) -> None:
    data, ckpt, float_path = trained
    out = tmp_path / "int8.onnx"
    rc = main(["export", "--weights", str(ckpt), "--out", str(out), "--int8", str(data),
               "--int8-images", "8", "--conf", "0.3"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "int8" in text and "pixel IoU" in text
    proto = onnx.load(str(out))
    ops = {n.op_type for n in proto.graph.node}
    assert {"QuantizeLinear", "DequantizeLinear"} <= ops
    meta = {p.key: p.value for p in proto.metadata_props}
    ref = {p.key: p.value for p in onnx.load(str(float_path)).metadata_props}
    assert meta["quantization"] == "int8-qdq"
    for key in ("names", "imgsz", "stride", "task", "channels", "conf", "skysense_metrics"):
        assert meta[key] == ref[key], key  # carried over from the float export
    assert [o.name for o in proto.graph.output] == ["output0", "output1"]
    assert not list(tmp_path.glob(".*float*"))  # the float reference is not left behind
    seg, fseg = Segmenter(out), Segmenter(float_path)
    assert seg.conf == fseg.conf == 0.3 and seg.conf_source == "model"
    image = dataset_images(data, "val", 1)[0]
    a, b = seg(image).cloud_mask, fseg(image).cloud_mask
    assert a.shape == b.shape == image.shape[:2]
    union = np.logical_or(a, b).sum()
    assert union == 0 or np.logical_and(a, b).sum() / union > 0.8


def test_int8_refuses_masks_that_stray_and_keeps_the_old_file(trained, tmp_path) -> None:
    data, _, float_path = trained
    out = tmp_path / "int8.onnx"
    out.write_bytes(b"earlier file")
    images = dataset_images(data, "train", 4)
    # every rung is tried, and the line says how far each one got
    with pytest.raises(ModelFormatError, match=(
            r"pixel IoU < 1.01 \(all convolutions [01]\.\d+, all but the input block "
            r"[01]\.\d+, all but the input block and the head [01]\.\d+\)")):
        quantize_int8(float_path, out, images, min_iou=1.01)
    assert out.read_bytes() == b"earlier file"
    assert [p.name for p in tmp_path.iterdir()] == ["int8.onnx"]
    with pytest.raises(ModelFormatError, match="at least 4 images"):
        quantize_int8(float_path, out, images[:3])


def test_int8_keeps_the_first_scope_that_passes(trained, tmp_path, monkeypatch) -> None:
    """The ladder is tried in order; its second rung keeps the input block in float."""
    from skysense.export import quantize

    _, _, float_path = trained
    scores = iter([0.5, 0.95, 0.99])  # the first rung strays, the second passes
    monkeypatch.setattr(quantize, "_pooled_iou", lambda a, b: next(scores))
    res = quantize_int8(float_path, tmp_path / "q.onnx", dataset_images(trained[0], "train", 4))
    assert res.scope == "all but the input block" and res.mask_iou == 0.95
    assert res.tried == (("all convolutions", 0.5), ("all but the input block", 0.95))
    graph = onnx.load(str(res.path)).graph
    dequant = {o for n in graph.node if n.op_type == "DequantizeLinear" for o in n.output}
    convs = [n for n in graph.node if n.op_type == "Conv"]
    # an int8 convolution takes its weights through DequantizeLinear; a float one directly
    int8 = [n.input[1] in dequant for n in convs]
    assert not any(int8[: quantize.INPUT_CONVS])  # the stem and the first block stay float
    assert all(int8[quantize.INPUT_CONVS :])  # every other convolution is int8
    assert any(n.name.startswith("/head/") for n in convs[quantize.INPUT_CONVS :])


def test_the_third_rung_keeps_the_head_in_float_too() -> None:
    from skysense.export.quantize import INPUT_CONVS, SCOPES, _excluded

    convs = [f"/encoder/c{i}/Conv" for i in range(5)] + ["/neck/a/Conv", "/head/b/Conv"]
    assert _excluded(SCOPES[0], convs) == frozenset()
    assert _excluded(SCOPES[1], convs) == frozenset(convs[:INPUT_CONVS])
    assert _excluded(SCOPES[2], convs) == frozenset([*convs[:INPUT_CONVS], "/head/b/Conv"])
