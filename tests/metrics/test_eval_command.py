"""``skysense eval`` end to end with the classical baseline on tiny toy datasets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from skysense.cli import main
from skysense.datasets import open_dataset
from skysense.datasets.toy import make_toy_dataset

#: What DESIGN.md says ``eval --json`` writes, plus the box metrics the issue asks for.
REQUIRED = ("precision", "recall", "mAP50", "mAP50_95", "box_precision", "box_recall",
            "box_mAP50", "box_mAP50_95", "pixel_precision", "pixel_recall", "pixel_iou",
            "pixel_f1", "images", "instances", "ms_per_image")


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    return make_toy_dataset(tmp_path_factory.mktemp("eval") / "toy", 2, 5, size=(128, 96), seed=2)


def test_eval_classical_writes_json_and_table(toy, tmp_path, capsys) -> None:
    out = tmp_path / "res" / "val.json"
    rc = main(["eval", "--model", "classical", "--data", str(toy), "--json", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "mAP50-95" in printed and "pixel_iou" in printed and "ms per image" in printed
    res = json.loads(out.read_text())
    for key in REQUIRED:
        assert key in res, key
    val = open_dataset(toy, "val")
    assert res["images"] == len(val) == 5
    assert res["instances"] == sum(len(s.masks) for s in val)
    assert res["pixel_iou"] > 0.9 and res["mAP50"] > 0.9  # the toy blobs are easy for it
    assert res["ms_per_image"] > 0 and res["model"] == "classical" and res["split"] == "val"
    assert not list(out.parent.glob("*.tmp"))


def test_eval_train_split_and_grayscale(tmp_path) -> None:
    gray = make_toy_dataset(tmp_path / "gray", 3, 1, size=(96, 64), channels=1, seed=4)
    out = tmp_path / "g.json"
    assert main(["eval", "--model", "classical", "--data", str(gray), "--split", "train",
                 "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["images"] == 3 and res["pixel_iou"] > 0.85


def test_eval_detects_a_bad_segmenter(toy, tmp_path, monkeypatch) -> None:
    """The figures come from the predictions: a segmenter that returns nothing scores 0."""
    from skysense.commands import eval as eval_mod
    from skysense.formats.segmentation import Segmentation

    def nothing(*_a, **_k):
        return lambda image: Segmentation.empty(*image.shape[:2])

    monkeypatch.setattr(eval_mod, "build_predictor", nothing)
    out = tmp_path / "none.json"
    assert main(["eval", "--model", "classical", "--data", str(toy), "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["mAP50"] == 0.0 and res["pixel_recall"] == 0.0 and res["instances"] > 0


def test_bad_model_keeps_old_json(toy, tmp_path, capsys) -> None:
    out = tmp_path / "keep.json"
    out.write_text('{"old": true}\n')
    for model, words in ((str(tmp_path / "missing.onnx"), "not found"),
                         (str(tmp_path / "weights.h5"), "expected a .onnx")):
        rc = main(["eval", "--model", model, "--data", str(toy), "--json", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 1 and words in err[-1] and model in err[-1]
        assert out.read_text() == '{"old": true}\n'


def test_bad_dataset_and_options(tmp_path, capsys) -> None:
    assert main(["eval", "--model", "classical", "--data", str(tmp_path / "nope")]) == 1
    assert "nope" in capsys.readouterr().err
    toy = make_toy_dataset(tmp_path / "t", 1, 1, size=(64, 48), seed=0)
    assert main(["eval", "--model", "classical", "--data", str(toy), "--conf", "1.5"]) == 2


def test_help_has_examples(capsys) -> None:
    assert main(["eval", "--help"]) == 0
    text = capsys.readouterr().out
    assert "skysense eval --model classical" in text and "--pixel-conf" in text


def test_json_is_finite_numbers(toy, tmp_path) -> None:
    out = tmp_path / "f.json"
    main(["eval", "--model", "classical", "--data", str(toy), "--json", str(out)])
    res = json.loads(out.read_text())
    assert all(np.isfinite(res[k]) for k in REQUIRED)
    assert set(res["per_class"]) == {"cloud"}


def test_classical_eval_never_imports_torch(toy) -> None:
    """The runtime side (metrics, classical baseline, ONNX path) must run without torch."""
    import subprocess
    import sys

    code = ("import sys; from skysense.cli import main; "
            f"rc = main(['eval', '--model', 'classical', '--data', {str(toy)!r}]); "
            "sys.exit(10 if 'torch' in sys.modules else rc)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-500:]


def _fixed_box_model(path, **metadata):
    """An ONNX file whose head always outputs one box scoring 0.9 (centre 32, 24, size 40 x 30
    in its 64 x 64 input) with a mask filling it."""
    fixed = pytest.importorskip("skysense.export.fixed_model")
    o0 = np.zeros((37, 84), np.float32)
    o0[:4, 0] = (32, 24, 40, 30)
    o0[4, 0] = 0.9  # class score of anchor 0; every other anchor scores 0
    o0[5, 0] = 1.0  # mask coefficient 0 ...
    o1 = np.zeros((32, 16, 16), np.float32)
    o1[0] = 1.0  # ... times prototype 0 = logit 1 everywhere: the mask is the box
    return fixed.write_fixed_output_model(
        path, o0, o1, input_shape=(1, 3, 64, 64),
        metadata={"names": {0: "cloud"}, "imgsz": [64, 64], "stride": 32, "task": "segment",
                  **metadata})


def _rect_dataset(root):
    """Three 160 x 120 images whose only cloud is the rectangle _fixed_box_model finds: the
    letterbox scales by 0.4 and pads 8 px at the top, so its box maps to x 30..130,
    y 2.5..77.5."""
    from skysense.datasets.writers import write_dataset_yaml, write_sample

    rng = np.random.default_rng(0)
    for i in range(3):
        image = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
        mask = np.zeros((120, 160), bool)
        mask[3:78, 30:130] = True
        poly = np.array([[30, 3], [129, 3], [129, 77], [30, 77]], float)
        write_sample(root / "val", f"r{i}", image, [0], [poly], mask)
    write_dataset_yaml(root, ["cloud"])
    return root


def test_eval_onnx_model_end_to_end(tmp_path) -> None:
    """A dataset whose only cloud is the fixed model's rectangle must score mAP50 0.995 (one
    exact TP per image) through ``eval --model FILE.onnx``."""
    pytest.importorskip("onnx")
    pytest.importorskip("skysense.inference.segmenter")
    model = _fixed_box_model(tmp_path / "fixed.onnx")
    root = _rect_dataset(tmp_path / "rect")
    out = tmp_path / "onnx.json"
    assert main(["eval", "--model", str(model), "--data", str(root), "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["images"] == 3 and res["predictions"] == 3
    assert res["mAP50"] == pytest.approx(0.995) and res["pixel_iou"] > 0.95
    assert (res["operating_conf"], res["operating_conf_source"]) == (0.25, "default")
    assert res["operating_precision"] == res["operating_recall"] == pytest.approx(1.0)


def test_eval_keeps_mAP_at_the_low_conf_and_reports_the_operating_point(tmp_path,
                                                                        capsys) -> None:
    """A model whose own conf (0.95) is above its only score (0.9): mAP and Ultralytics'
    max-F1 precision / recall still see every prediction (validated down to --conf 0.001),
    while the figures at the operating point, and the pixel metrics of the runtime's union
    mask, see none; --operating-conf moves that point."""
    pytest.importorskip("onnx")
    model = _fixed_box_model(tmp_path / "strict.onnx", conf=0.95)
    root = _rect_dataset(tmp_path / "rect")
    out = tmp_path / "strict.json"
    assert main(["eval", "--model", str(model), "--data", str(root), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    res = json.loads(out.read_text())
    for key in REQUIRED:
        assert key in res, key
    assert res["mAP50"] == pytest.approx(0.995) and res["predictions"] == 3
    assert res["precision"] == pytest.approx(1.0) and res["recall"] == pytest.approx(1.0)
    assert (res["operating_conf"], res["operating_conf_source"]) == (0.95, "model")
    assert res["operating_recall"] == 0.0 and res["operating_f1"] == 0.0
    assert res["pixel_conf"] == 0.95 and res["pixel_recall"] == 0.0
    assert "at the operating conf 0.95 (the model's own)" in printed
    assert f"at conf {res['conf_at_max_f1']:.3g}, where the mask F1 peaks" in printed
    args = ["--operating-conf", "0.5", "--pixel-conf", "0.3", "--json", str(out)]
    assert main(["eval", "--model", str(model), "--data", str(root), *args]) == 0
    res = json.loads(out.read_text())
    assert (res["operating_conf"], res["operating_conf_source"]) == (0.5, "argument")
    assert res["operating_recall"] == pytest.approx(1.0) and res["pixel_conf"] == 0.3
    assert res["pixel_iou"] > 0.95


def test_eval_by_size_prints_and_writes_the_ranges(toy, tmp_path, capsys) -> None:
    out = tmp_path / "sizes.json"
    rc = main(["eval", "--model", "classical", "--data", str(toy), "--by-size",
               "--json", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "mask AP by size (COCO)" in printed and "small (< 32² px)" in printed
    res = json.loads(out.read_text())
    sizes = res["by_size"]
    assert set(sizes) == {"all", "small", "medium", "large"}
    assert sizes["all"]["instances"] == res["instances"]
    assert sum(sizes[k]["instances"] for k in ("small", "medium", "large")) == res["instances"]
    assert sizes["all"]["mAP50"] == pytest.approx(res["coco_mAP50"], abs=1e-6)
