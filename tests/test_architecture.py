"""The layer order of DESIGN.md, held by import-linter's contracts in ``.importlinter``.

lint-imports builds the import graph (every import, also those inside functions) and checks
the layers, the torch-free runtime and the export/inference independence; ``make lint`` runs
the same command. A second test keeps the contracts complete: every subpackage and top-level
module of skysense must sit in a layer, so a new one cannot slip past them.
"""

from __future__ import annotations

import configparser
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / ".importlinter"


@pytest.mark.skipif(importlib.util.find_spec("importlinter") is None,
                    reason="import-linter not installed (pip install -e .[dev])")
def test_import_contracts_are_kept() -> None:
    lint = Path(sys.executable).with_name("lint-imports")
    cmd = [str(lint)] if lint.exists() else [sys.executable, "-m", "importlinter.cli"]
    res = subprocess.run([*cmd, "--no-cache", "--no-logo", str(CONFIG)], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
    assert "0 broken" in res.stdout


def test_every_part_of_the_package_is_in_a_layer() -> None:
    cfg = configparser.ConfigParser()
    cfg.read(CONFIG)
    layers = cfg["importlinter:contract:layers"]["layers"]
    named = {name.strip() for line in layers.splitlines() for name in line.split("|")}
    pkg = ROOT / "src" / "skysense"
    parts = {p.name for p in pkg.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    parts |= {p.stem for p in pkg.glob("*.py") if p.stem != "__init__"}
    assert parts <= named, f"not in any layer of .importlinter: {sorted(parts - named)}"


def test_the_estimator_never_reads_what_only_the_scoring_may() -> None:
    """clip.yaml's ``sim`` block, ``wind_ned`` and ``truth_motion`` are the renderer's truth
    (DESIGN.md, Clips): metrics.truth reads them for the scoring; no skysense.inference module
    does."""
    import re

    pattern = re.compile(r"""["'](sim|wind_ned|truth_time_s|truth_motion)["']""")
    hits = [f"{p.name}:{i}" for p in sorted((ROOT / "src" / "skysense" / "inference").rglob("*.py"))
            for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
            if pattern.search(line)]
    assert not hits, hits


#: OpenCV's drawing calls (and the blend the frame pictures tint the mask with)
CV2_DRAWING = re.compile(
    r"\bcv2\.(line|circle|putText|polylines|drawContours|drawMarker|rectangle|ellipse"
    r"|arrowedLine|fillPoly|fillConvexPoly|addWeighted)\b"
)


def test_the_runtime_draws_no_pictures() -> None:
    """The runtime computes, the report draws (DESIGN.md): no skysense.inference module calls
    OpenCV's drawing functions; the frame pictures are drawn by skysense.report from views.npz."""
    files = sorted((ROOT / "src" / "skysense" / "inference").rglob("*.py"))
    hits = [
        f"{p.name}:{i}"
        for p in files
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if CV2_DRAWING.search(line)
    ]
    assert not hits, hits
