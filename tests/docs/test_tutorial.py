"""The tutorial (docs/tutorial.py) runs, on tiny sizes, as a reader runs it: a fresh
``python docs/tutorial.py``. It renders, trains, exports, segments and flies the approach, so a
renamed function or argument fails here rather than on a reader's machine."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytest.importorskip("onnx")

SCRIPT = Path(__file__).resolve().parents[2] / "docs" / "tutorial.py"


def test_tutorial_runs_end_to_end(tmp_path: Path) -> None:
    work = tmp_path / "out"
    env = {**os.environ, "SKYSENSE_TUTORIAL_QUICK": "1", "SKYSENSE_TUTORIAL_DIR": str(work),
           "NO_ALBUMENTATIONS_UPDATE": "1", "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, str(SCRIPT)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    # each step left what the next one needs, and the last one the report
    assert (work / "synth" / "dataset.yaml").is_file()
    assert (work / "run" / "best.pt").is_file()
    assert (work / "model.onnx").stat().st_size > 100_000
    for name in ("yours", "shipped", "truth"):  # the same clip flown with each mask source
        run = work / f"run-250kt-{name}"
        metrics = json.loads((run / "metrics.json").read_text(encoding="utf-8"))
        assert metrics["sample_frames"] >= 1 and metrics["frames"] == 8
        assert (run / "report.html").is_file()
    out = done.stdout
    assert "2 val images" in out and "shipped: conf" in out and "truth: " in out
