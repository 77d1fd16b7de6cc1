"""Export + parity on a small model from the training config (random weights, no download)."""

from __future__ import annotations

import ast

import numpy as np
import pytest

torch = pytest.importorskip("torch")
onnx = pytest.importorskip("onnx")

from skysense.cli import main  # noqa: E402
from skysense.core.paths import REPO_CONFIGS  # noqa: E402
from skysense.inference import Segmenter  # noqa: E402
from skysense.training.checkpoint import model_config_dict, save_checkpoint  # noqa: E402
from skysense.training.config import load_train_config, resolve_model_config  # noqa: E402
from skysense.training.model import create_model  # noqa: E402

IMGSZ = 64


def _smallest_model_config():
    """The CI recipe's model (configs/train/ci.yaml: the smallest shipped one), one class."""
    recipe = load_train_config(REPO_CONFIGS / "train" / "ci.yaml")
    return resolve_model_config(recipe.model).for_data(nc=1, in_channels=3)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory):
    cfg = _smallest_model_config()
    with torch.random.fork_rng():
        torch.manual_seed(0)
        model = create_model(cfg).eval()
        # Calibrate BatchNorm on random images so activations (and so parity) are not ~0.
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.reset_running_stats()
                m.momentum = None
        model.train()
        with torch.no_grad():
            model(torch.rand(4, 3, IMGSZ, IMGSZ))
        model.eval()
    path = tmp_path_factory.mktemp("ckpt") / "best.pt"
    save_checkpoint(path, {"model_config": model_config_dict(cfg), "model": model.state_dict(),
                           "names": ["cloud"], "imgsz": IMGSZ, "channels": 3,
                           "train_config": {"imgsz": IMGSZ, "model": "n"},
                           "metrics": {"metrics/mAP50(M)": 0.5}})
    return path


def test_export_writes_ultralytics_layout_and_passes_parity(checkpoint, tmp_path, capsys) -> None:
    out = tmp_path / "model.onnx"
    rc = main(["export", "--weights", str(checkpoint), "--out", str(out), "--dynamic"])
    text = capsys.readouterr().out
    assert rc == 0, text
    for part in ("boxes", "scores", "coefficients", "prototypes"):
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(part))
        diff = float(line.split("=")[1].split()[0])
        bound = float(line.split("bound")[1].strip(" )"))
        assert diff <= bound and (part != "scores" or diff <= 1e-3)
    model = onnx.load(str(out))
    assert [i.name for i in model.graph.input] == ["images"]
    assert [o.name for o in model.graph.output] == ["output0", "output1"]
    assert model.opset_import[0].version == 17
    props = {p.key: p.value for p in model.metadata_props}
    assert ast.literal_eval(props["names"]) == {0: "cloud"}
    assert ast.literal_eval(props["imgsz"]) == [IMGSZ, IMGSZ]
    assert (props["task"], props["stride"], props["channels"], props["end2end"]) == \
        ("segment", "32", "3", "False")
    assert ast.literal_eval(props["args"])["dynamic"] is True
    assert '"mAP50(M)"' in props["skysense_metrics"] or "mAP50" in props["skysense_metrics"]
    assert "tu-mobilenetv4" in props["skysense_model_config"]
    # The fixture's metrics have no max-F1 conf: none is written, the runtime falls back to 0.25.
    assert "conf" not in props and "conf: none written" in text
    assert (Segmenter(out).conf, Segmenter(out).conf_source) == (0.25, "default")
    # The runtime reads it through the same path as an Ultralytics file, at two input sizes.
    for size in (IMGSZ, IMGSZ + 32):
        seg = Segmenter(out, conf=0.001, imgsz=size)
        assert seg.input_shape == (size, size) and seg.nc == 1 and not seg.end2end
        res = seg(np.full((50, 90, 3), 128, np.uint8))
        assert res.masks.shape[1:] == (50, 90)


def test_a_rectangular_training_size_exports_and_segments_like_torch(checkpoint, tmp_path) -> None:
    """A checkpoint trained at imgsz [h, w] exports at (h, w); the ONNX runtime and the torch
    segmenter give the same masks on a 4:3 image, which fills that input without padding."""
    from skysense.training.predict import TorchSegmenter

    ckpt = torch.load(checkpoint, weights_only=False)
    ckpt["imgsz"], ckpt["train_config"]["imgsz"] = [IMGSZ, IMGSZ + 32], [IMGSZ, IMGSZ + 32]
    rect = tmp_path / "rect.pt"
    save_checkpoint(rect, ckpt)
    out = tmp_path / "rect.onnx"
    assert main(["export", "--weights", str(rect), "--out", str(out)]) == 0
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert ast.literal_eval(props["imgsz"]) == [IMGSZ, IMGSZ + 32]
    seg = Segmenter(out, conf=0.01)
    ref = TorchSegmenter(rect, conf=0.01)
    assert seg.input_shape == (IMGSZ, IMGSZ + 32) == ref.imgsz
    image = (np.random.default_rng(0).random((48, 72, 3)) * 255).astype(np.uint8)
    a, b = seg(image), ref(image)
    assert a.masks.shape[1:] == (48, 72) and len(a.scores) == len(b.scores) > 0
    np.testing.assert_allclose(np.sort(a.scores), np.sort(b.scores), atol=2e-3)


def test_a_wrong_export_fails_parity_and_keeps_the_old_file(checkpoint, tmp_path, monkeypatch,
                                                            capsys) -> None:
    import skysense.export.onnx_export as ox

    out = tmp_path / "model.onnx"
    out.write_bytes(b"previous good file")
    real = ox._torch_export

    def perturbed(model, path, *args, **kwargs):
        import copy

        bad = copy.deepcopy(model)
        with torch.no_grad():
            bad.head.cv3[0][-1].bias.add_(2.0)  # stride-8 class logits: scores x ~7
        real(bad, path, *args, **kwargs)

    monkeypatch.setattr(ox, "_torch_export", perturbed)
    rc = main(["export", "--weights", str(checkpoint), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 1
    assert "parity" in err and "scores" in err and len(err.strip().splitlines()) == 1
    assert out.read_bytes() == b"previous good file"
    assert not list(tmp_path.glob(".*.tmp"))


def test_bad_checkpoint_is_one_line_and_exit_1(tmp_path, capsys) -> None:
    bad = tmp_path / "best.pt"
    bad.write_bytes(b"not a checkpoint")
    rc = main(["export", "--weights", str(bad), "--out", str(tmp_path / "m.onnx")])
    err = capsys.readouterr().err
    assert rc == 1 and "best.pt" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "m.onnx").exists()


def test_half_weights_halve_the_file_and_keep_the_outputs(checkpoint, tmp_path) -> None:
    """Float16-stored weights: half the file, float32 in and out, outputs near the full file's.

    A random network with BatchNorm calibrated on four random images amplifies weight rounding
    far more than a trained one (boxes of a 64 px input move by up to 11 px here, the
    shipped model's by 2 px at 320 px), so the export's own parity bound is widened for it
    (``--tolerance``) and the test bounds the typical deviation instead.
    """
    import onnxruntime as ort

    full, half = tmp_path / "full.onnx", tmp_path / "half.onnx"
    assert main(["export", "--weights", str(checkpoint), "--out", str(full)]) == 0
    args = ["--half-weights", "--tolerance", "50"]
    assert main(["export", "--weights", str(checkpoint), "--out", str(half), *args]) == 0
    assert half.stat().st_size < 0.6 * full.stat().st_size
    model = onnx.load(str(half))
    assert model.graph.input[0].type.tensor_type.elem_type == onnx.TensorProto.FLOAT
    assert any(i.data_type == onnx.TensorProto.FLOAT16 for i in model.graph.initializer)
    assert ast.literal_eval({p.key: p.value for p in model.metadata_props}["args"])["half_weights"]
    x = np.random.default_rng(1).random((1, 3, IMGSZ, IMGSZ), dtype=np.float32)
    want = ort.InferenceSession(str(full)).run(None, {"images": x})
    got = ort.InferenceSession(str(half)).run(None, {"images": x})
    for w, g in zip(want, got, strict=True):
        assert g.dtype == np.float32
        dev = np.abs(g - w) / np.abs(w).max()
        assert 0 < np.median(dev) < 1e-3 and dev.max() < 0.03


def _with_metrics(checkpoint, tmp_path, metrics):
    ckpt = torch.load(checkpoint, weights_only=False)
    ckpt["metrics"] = metrics
    path = tmp_path / "calibrated.pt"
    save_checkpoint(path, ckpt)
    return path


#: What the trainer stores after a validation (skysense.metrics' keys): the mask and the box
#: max-F1 confidences differ, so a test can tell which one the export took.
VAL_METRICS = {"precision": 0.8, "recall": 0.4, "f1": 0.53, "mAP50": 0.43,
               "conf_at_max_f1": 0.4321, "box_conf_at_max_f1": 0.1234}


def test_export_writes_the_checkpoints_max_f1_conf_and_the_runtime_uses_it(
        checkpoint, tmp_path, capsys) -> None:
    from skysense.core.errors import ConfigError
    from skysense.export.onnx_export import export_onnx

    weights = _with_metrics(checkpoint, tmp_path, VAL_METRICS)
    out = tmp_path / "calibrated.onnx"
    assert main(["export", "--weights", str(weights), "--out", str(out)]) == 0
    assert "conf: 0.4321 (the validation confidence of maximum mask F1)" in capsys.readouterr().out
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert float(props["conf"]) == VAL_METRICS["conf_at_max_f1"]
    seg = Segmenter(out)
    assert (seg.conf, seg.conf_source) == (0.4321, "model")
    assert Segmenter(out, conf=0.05).conf == 0.05
    # --conf overrides the checkpoint's; a bad one stops before any export (file kept).
    given = tmp_path / "given.onnx"
    assert main(["export", "--weights", str(weights), "--out", str(given), "--conf", "0.6"]) == 0
    assert "conf: 0.6 (given)" in capsys.readouterr().out
    assert Segmenter(given).conf == 0.6
    given.write_bytes(b"previous")
    assert main(["export", "--weights", str(weights), "--out", str(given), "--conf", "1.5"]) == 1
    err = capsys.readouterr().err
    assert "--conf must be a number in (0, 1)" in err and len(err.strip().splitlines()) == 1
    assert given.read_bytes() == b"previous"
    with pytest.raises(ConfigError):
        export_onnx(weights, given, conf=0.0)


def test_a_degenerate_max_f1_conf_is_not_written() -> None:
    """A validation without a true positive has F1 0 everywhere; its argmax is conf 0."""
    from skysense.export.operating_point import export_conf

    assert export_conf({"metrics": VAL_METRICS}) == (0.4321, "checkpoint")
    assert export_conf({"metrics": {"f1": 0.0, "conf_at_max_f1": 0.0}}) == (None, "none")
    assert export_conf({"metrics": {"f1": 0.0, "conf_at_max_f1": 0.3}}) == (None, "none")
    assert export_conf({"metrics": {}}) == (None, "none")
    assert export_conf({}, conf=0.3) == (0.3, "argument")


def test_eval_takes_a_checkpoints_operating_conf_from_the_same_metric(checkpoint,
                                                                      tmp_path) -> None:
    """``eval --model best.pt`` reports the operating point its export would carry."""
    from skysense.commands.eval import operating_conf_of

    weights = _with_metrics(checkpoint, tmp_path, VAL_METRICS)
    assert operating_conf_of(str(weights), object()) == (0.4321, "checkpoint")
    assert operating_conf_of(str(checkpoint), object()) == (0.25, "default")
