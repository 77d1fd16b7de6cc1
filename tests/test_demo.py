"""``skysense demo`` and the model shipped in the package.

The shipped model must exist, fit the 10 MB budget, carry its training-time metrics, and really
segment clouds (scored against a rendered frame's exact mask). The demo itself runs here on a
short, small clip with that model: the run folder, the report and the headline must appear,
and a second call must reuse the cached clip.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from skysense.cli import main
from skysense.commands.demo import SHIPPED_MODEL


def test_shipped_model_is_small_and_documented() -> None:
    from skysense.inference import Segmenter

    assert SHIPPED_MODEL.is_file(), f"{SHIPPED_MODEL} is missing (see README: The shipped model)"
    assert SHIPPED_MODEL.stat().st_size <= 10 * 1024 * 1024
    seg = Segmenter(SHIPPED_MODEL)
    meta = seg._session.get_modelmeta().custom_metadata_map
    metrics = json.loads(meta["skysense_metrics"])
    assert metrics, "the shipped model's metadata must carry its training-time metrics"
    assert any("mAP50" in k for k in metrics)


def test_shipped_model_segments_rendered_clouds() -> None:
    """Pixel IoU of the union cloud mask on rendered stills the model never saw (seed 99)."""
    from skysense.inference import Segmenter
    from skysense.sim.dataset import labels_from_instances, sample_still

    seg = Segmenter(SHIPPED_MODEL, conf=0.25)
    inter = union = 0
    for i in range(6):
        still, _ = sample_still(seed=99, index=i, size=(640, 480))
        truth = labels_from_instances(still.instances)[1] > 0
        pred = seg(still.image).cloud_mask
        inter += int(np.logical_and(pred, truth).sum())
        union += int(np.logical_or(pred, truth).sum())
    assert union > 0
    assert inter / union > 0.5


@pytest.mark.parametrize("speed", ["250"])
def test_demo_writes_run_and_report_and_caches_clip(
    tmp_path: Path, capsys: pytest.CaptureFixture, speed: str
) -> None:
    args = [
        "demo",
        "--out",
        str(tmp_path),
        "--size",
        "320x240",
        "--max-frames",
        "24",
        "--speed-kt",
        speed,
    ]
    assert main(args) == 0
    out = capsys.readouterr()
    run = tmp_path / f"run-{speed}kt"
    for name in ("report.html", "metrics.json", "iterations.csv", "grid.npz"):
        assert (run / name).is_file(), name
    assert f"report: {run / 'report.html'}" in out.out
    assert "real-time factor" in out.out
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["frames"] == 24
    own = tmp_path / "my-model.onnx"  # --model: any ONNX file in the contract
    own.write_bytes(SHIPPED_MODEL.read_bytes())
    assert main([*args, "--model", str(own)]) == 0
    again = capsys.readouterr()
    assert "using the cached clip" in again.err
    assert f"model: {own}" in again.out


def test_demo_train_trains_exports_and_runs(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """The long way on a small dataset rendered into --out beforehand, which the demo reuses
    (rendering its own 20 images at 640x480 would triple the test's time)."""
    pytest.importorskip("torch")
    from skysense.sim import render_dataset

    render_dataset(tmp_path / "dataset", 8, size=(160, 120), seed=5, workers=1)
    args = [
        "demo",
        "--out",
        str(tmp_path),
        "--train",
        "--train-minutes",
        "0.1",
        "--train-images",
        "20",
        "--size",
        "320x240",
        "--max-frames",
        "12",
    ]
    assert main(args) == 0
    out, err = capsys.readouterr()
    assert f"using the rendered dataset {tmp_path / 'dataset'}" in err
    assert (tmp_path / "train" / "last.pt").is_file()
    assert f"model: {tmp_path / 'model.onnx'}" in out
    assert (tmp_path / "run-250kt" / "report.html").is_file()


def test_demo_refuses_a_missing_model(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    missing = tmp_path / "nope.onnx"
    assert main(["demo", "--out", str(tmp_path / "d"), "--model", str(missing)]) == 1
    err = capsys.readouterr().err
    assert str(missing) in err and len(err.strip().splitlines()) == 1


def test_demo_conf_reaches_the_segmenter(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A threshold above every score segments nothing; without --conf the shipped model runs at
    its own threshold (0.25 while the file carries none) and finds the clouds of frame 0."""
    from skysense.formats.run import read_iterations_csv
    from skysense.inference import Segmenter

    args = ["demo", "--out", str(tmp_path), "--size", "320x240", "--max-frames", "2"]
    px = {}
    for name, extra in (("strict", ["--conf", "0.99"]), ("own", [])):
        assert main([*args, *extra]) == 0
        px[name] = read_iterations_csv(tmp_path / "run-250kt" / "iterations.csv")[0]
        px[name] = (px[name]["segmented_px"], capsys.readouterr().out)
    assert px["strict"][0] == 0 and "conf 0.99 (given)" in px["strict"][1]
    own = Segmenter(SHIPPED_MODEL)
    assert px["own"][0] > 0 and own.conf_note in px["own"][1]
    assert main([*args, "--conf", "1.5"]) == 2
