"""End to end on a short clip rendered by ``skysense sim clip`` (the paper's approach, 250 kt):
occupied cells must appear inside the ground-truth volumes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from skysense.formats.run import read_iterations_csv


@pytest.fixture(scope="module")
def sim_clip(approach_clip) -> Path:
    # 2.5 fps at 250 kt: 51 m between frames, so a 50 m baseline samples every frame
    return approach_clip("400x300", 16)


def test_rendered_approach_puts_occupied_cells_inside_the_truth(
    sim_clip: Path, tmp_path: Path
) -> None:
    """paper.yaml: default.yaml's minimum triangulation angle (0.3°) rightly holds back every
    point while 16 frames span only 770 m at 15 km; default.yaml runs end to end in
    test_pipeline_synthetic.py, closer in."""
    from skysense.cli import main

    out = tmp_path / "run"
    args = ["--mask-source", "truth", "--config", "paper", "--baseline-m", "50", "--no-report"]
    assert main(["run", "--clip", str(sim_clip), *args, "--out", str(out)]) == 0
    rows = read_iterations_csv(out / "iterations.csv")
    m = json.loads((out / "metrics.json").read_text())
    assert m["sample_frames"] == 16 and m["frames_skipped"] == 0
    inside = sum(r["inside_cells"] for r in rows)
    outside = sum(r["outside_cells"] for r in rows)
    assert inside > 0, "no occupied cell inside a truth volume"
    assert inside > 3 * outside
    # the clouds are about 15 km ahead: the first inside cell appears far out
    assert m["first_inside_m"] is not None and m["first_inside_m"] > 13000
    assert (out / "grid.bt").stat().st_size > 0
