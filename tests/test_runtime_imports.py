"""The runtime runs without torch: importing it must not pull torch in, even indirectly.

Each check runs in a fresh interpreter, since this test process may already hold torch.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("torch", "torchvision", "segmentation_models_pytorch", "kornia", "albumentations",
         "ultralytics")

RUNTIME = ("skysense.inference", "skysense.formats", "skysense.geometry", "skysense.metrics",
           "skysense.report", "skysense.core", "skysense.commands.segment")


@pytest.mark.parametrize("module", RUNTIME)
def test_runtime_module_does_not_import_torch(module: str) -> None:
    code = (
        "import importlib, json, sys\n"
        f"importlib.import_module({module!r})\n"
        f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout.strip().splitlines()[-1]) == []


def test_segmenter_runs_without_torch_importable(tmp_path) -> None:
    """With torch made unimportable, the Segmenter still loads a model and segments."""
    pytest.importorskip("onnx")
    import numpy as np

    from skysense.export.fixed_model import write_fixed_output_model

    rows = np.zeros((4 + 1 + 32, 84), np.float32)
    rows[:5, 0] = [20, 20, 16, 16, 0.9]
    rows[5, 0] = 1.0
    protos = np.ones((32, 16, 16), np.float32)
    path = write_fixed_output_model(tmp_path / "m.onnx", rows, protos, metadata={"names": {0: "c"}})
    code = (
        "import sys\n"
        "for m in ('torch', 'torchvision', 'segmentation_models_pytorch', 'kornia'):\n"
        "    sys.modules[m] = None  # any import of it now raises ImportError\n"
        "import numpy as np\n"
        "from skysense.inference import Segmenter\n"
        f"out = Segmenter({str(path)!r})(np.zeros((64, 64, 3), np.uint8))\n"
        "print(len(out), int(out.cloud_mask.sum()))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["1", "256"]
