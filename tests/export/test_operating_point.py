"""Adding ``conf`` to an existing ONNX file from the metrics it carries (no torch needed)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

onnx = pytest.importorskip("onnx")

from skysense.core.errors import ModelFormatError  # noqa: E402
from skysense.core.paths import SHIPPED_MODEL  # noqa: E402
from skysense.export.fixed_model import write_fixed_output_model  # noqa: E402
from skysense.export.operating_point import main, set_model_conf  # noqa: E402
from skysense.inference import Segmenter  # noqa: E402

META = {"names": {0: "cloud"}, "task": "segment", "imgsz": [64, 64], "end2end": False}


def _model(path, metadata):
    rows = np.zeros((4 + 1 + 32, 84), np.float32)
    rows[:5, 0] = [20, 20, 16, 16, 0.5]  # one instance scoring 0.5
    rows[5, 0] = 1.0
    protos = np.zeros((32, 16, 16), np.float32)
    protos[0] = 1.0
    return write_fixed_output_model(path, rows, protos, metadata=metadata)


def _props(path):
    return {p.key: p.value for p in onnx.load(str(path)).metadata_props}


def test_conf_comes_from_the_stored_mask_max_f1_conf(tmp_path) -> None:
    metrics = {"f1": 0.5, "conf_at_max_f1": 0.62, "box_conf_at_max_f1": 0.2}
    path = _model(tmp_path / "m.onnx", dict(META, skysense_metrics=json.dumps(metrics)))
    img = np.zeros((64, 64, 3), np.uint8)
    assert len(Segmenter(path)(img)) == 1  # 0.5 > 0.25, the default
    assert set_model_conf(path) == 0.62
    keys = list(_props(path))
    assert keys.index("conf") == keys.index("end2end") + 1 and keys.count("conf") == 1
    seg = Segmenter(path)
    assert (seg.conf, seg.conf_source) == (0.62, "model") and len(seg(img)) == 0
    # a given conf replaces it, into a copy; the original keeps its own
    copy = tmp_path / "copy.onnx"
    assert set_model_conf(path, 0.3, out=copy) == 0.3
    assert float(_props(copy)["conf"]) == 0.3 and float(_props(path)["conf"]) == 0.62
    assert _props(copy).keys() == _props(path).keys()


def test_a_file_without_usable_metrics_needs_a_given_conf(tmp_path, capsys) -> None:
    bare = _model(tmp_path / "bare.onnx", META)
    zero = _model(tmp_path / "zero.onnx",
                  dict(META, skysense_metrics=json.dumps({"f1": 0.0, "conf_at_max_f1": 0.0})))
    for path in (bare, zero):
        before = path.read_bytes()
        with pytest.raises(ModelFormatError, match="no usable 'conf_at_max_f1'"):
            set_model_conf(path)
        assert path.read_bytes() == before
    assert main([str(bare)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bare.onnx" in err[0] and "give --conf" in err[0]
    assert main([str(bare), "--conf", "0.4"]) == 0
    assert "conf = 0.4" in capsys.readouterr().out
    assert Segmenter(bare).conf == 0.4
    junk = tmp_path / "junk.onnx"
    junk.write_text("not onnx")
    assert main([str(junk)]) == 1 and "junk.onnx" in capsys.readouterr().err


def test_the_shipped_model_can_carry_its_own_conf(tmp_path) -> None:
    """The shipped file carries its training-time metrics; the tool writes their mask max-F1
    confidence (an export by this version already carries it: the same value)."""
    metrics = json.loads(_props(SHIPPED_MODEL)["skysense_metrics"])
    copy = tmp_path / "shipped.onnx"
    shutil.copyfile(SHIPPED_MODEL, copy)
    assert set_model_conf(copy) == pytest.approx(metrics["conf_at_max_f1"])
    assert Segmenter(copy).conf == pytest.approx(metrics["conf_at_max_f1"])
