"""Runtime edges: NaN model outputs are refused, and onnxruntime phones nobody.

A model whose weights went NaN scores NaN everywhere, which fails every threshold: before
the fix, segment and run reported "no clouds" with exit 0. onnxruntime's official builds
create a telemetry event store under ``~/.cache/Microsoft/DeveloperTools/.onnxruntime`` at
import; skysense switches that off before onnxruntime is imported.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from skysense.cli import main
from skysense.core.paths import SHIPPED_MODEL

EVENT_STORE = Path(".cache") / "Microsoft" / "DeveloperTools" / ".onnxruntime"


def _nan_model(path: Path) -> Path:
    pytest.importorskip("onnx")
    from skysense.export.fixed_model import write_fixed_output_model

    out0 = np.full((4 + 1 + 32, 84), np.nan, np.float32)
    meta = {"names": {0: "cloud"}, "task": "segment", "stride": 32, "imgsz": [64, 64]}
    return write_fixed_output_model(path, out0, np.zeros((32, 16, 16), np.float32),
                                    metadata=meta)


def test_nan_outputs_are_refused_by_segment_and_run(tmp_path, tiny_clip, capsys) -> None:
    model = _nan_model(tmp_path / "nan.onnx")
    img = tmp_path / "a.png"
    cv2.imwrite(str(img), np.full((48, 64, 3), 120, np.uint8))
    assert main(["segment", "--model", str(model), str(img), "--out", str(tmp_path / "seg")]) == 1
    err = capsys.readouterr().err
    assert "nan.onnx" in err and "NaN or infinite values in output0" in err, err
    assert not (tmp_path / "seg").exists()  # a failed segment leaves no folder
    clip = tiny_clip(tmp_path / "clip")
    assert main(["run", "--clip", str(clip), "--model", str(model), "--out",
                 str(tmp_path / "run")]) == 1
    assert "NaN or infinite values" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def _skysense(args: list[str], home: Path, trace: Path | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "ORT_DISABLE_TELEMETRY"}
    env.update(HOME=str(home), SKYSENSE_PROGRESS="0")
    env.pop("XDG_CACHE_HOME", None)
    cmd = [sys.executable, "-m", "skysense", *args]
    if trace is not None:
        cmd = ["strace", "-f", "-qq", "-e", "trace=connect,sendto,sendmsg", "-o", str(trace),
               *cmd]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)


def test_no_telemetry_store_and_no_network(tmp_path, tiny_clip) -> None:
    home = tmp_path / "home"
    home.mkdir()
    img = tmp_path / "a.png"
    cv2.imwrite(str(img), np.full((48, 64, 3), 120, np.uint8))
    clip = tiny_clip(tmp_path / "clip")
    strace = shutil.which("strace")
    traces = []
    for name, args in (("segment", ["segment", "--model", str(SHIPPED_MODEL), str(img), "--out",
                                    str(tmp_path / "seg")]),
                       ("run", ["run", "--clip", str(clip), "--out", str(tmp_path / "run"),
                                "--baseline-m", "10", "--no-report"])):
        trace = tmp_path / f"{name}.strace" if strace else None
        res = _skysense(args, home, trace)
        assert res.returncode == 0, res.stderr
        assert not (home / EVENT_STORE).exists(), f"{name} created onnxruntime's event store"
        if trace is not None:
            traces.append(trace.read_text())
    for text in traces:  # no DNS query, no connection outside the machine
        inet = [ln for ln in text.splitlines() if re.search(r"AF_INET6?\b", ln)]
        assert not inet, inet[:5]
        assert "htons(53)" not in text
