"""The pipeline end to end on a synthetic clip: world-fixed textured clouds, a moving camera.

The scene here is deliberately not skysense's renderer (nothing in the pipeline may depend on
how that draws clouds): clouds are heaps of bright discs fixed in the world, inside known
truth boxes, drawn far to near over a sky gradient; masks are the discs' union.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from synthetic_clip import CLOUDS, make_clip

from skysense.core.errors import ConfigError
from skysense.formats import read_clip
from skysense.inference.config import load_pipeline_config
from skysense.inference.pipeline import Pipeline


@pytest.fixture(scope="module")
def clip_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_clip(tmp_path_factory.mktemp("synthclip"))


def test_pipeline_places_points_in_the_truth_boxes(clip_dir: Path) -> None:
    clip = read_clip(clip_dir)
    cfg = load_pipeline_config("paper", overrides={"sampling.baseline_m": 50.0})
    pipe = Pipeline(
        cfg, None, clip.info.camera, origin=clip.info.origin, rng=np.random.default_rng(0)
    )
    pts, samples = [], 0
    for row in clip.meta:
        f = int(row["frame"])
        if pipe.wants_frame(row):
            img = cv2.imread(str(clip.frame_path(f)))
            mask = cv2.imread(str(clip.mask_path(f)), cv2.IMREAD_GRAYSCALE) > 0
            up = pipe.step(img, row, mask)
            assert up.is_sample
            samples += 1
            # bounded: at most max_tracks tracks, none with more than max_frames_per_track views
            assert len(pipe.tracks) <= cfg.tracking.max_tracks
            assert all(t.n_views < cfg.tracking.max_frames_per_track for t in pipe.tracks)
            pts.append(up.points)
        else:
            assert not pipe.step(None, row).is_sample
    assert samples >= 10
    allp = np.concatenate(pts)
    assert len(allp) > 200
    lo = np.stack([c.lo for c in CLOUDS]) - 300.0
    hi = np.stack([c.hi for c in CLOUDS]) + 300.0
    inside = np.any(np.all((allp[:, None] >= lo) & (allp[:, None] <= hi), axis=2), axis=1)
    assert inside.mean() > 0.8, inside.mean()
    occ, _ = pipe.grid3d.occupied()
    assert len(occ) > 0
    assert math.isfinite(pipe.grid3d.p.sum())


# --- the run folder, the command and bad input --------------------------------------------

RUN_FILES = (
    "config.yaml",
    "iterations.csv",
    "metrics.json",
    "grid.npz",
    "grid.bt",
    "grid.ot",
    "views.npz",
    "report.html",
)


@pytest.fixture(scope="module")
def run_dir(clip_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from skysense.cli import main

    out = tmp_path_factory.mktemp("run") / "r"
    code = main(
        [
            "run",
            "--clip",
            str(clip_dir),
            "--mask-source",
            "truth",
            "--config",
            "default",
            "--baseline-m",
            "50",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    return out


def test_run_folder_has_every_file_column_and_key(run_dir: Path) -> None:
    import json

    from skysense.formats.run import ITERATION_COLUMNS, METRICS_KEYS, read_iterations_csv

    for name in RUN_FILES:
        assert (run_dir / name).is_file(), name
    rows = read_iterations_csv(run_dir / "iterations.csv")
    assert set(ITERATION_COLUMNS) <= set(rows[0])
    m = json.loads((run_dir / "metrics.json").read_text())
    assert set(METRICS_KEYS) <= set(m)
    assert m["frames"] == 60 and m["frames_skipped"] == 0 and m["sample_frames"] == len(rows) >= 10
    assert m["critical_distance_m"] == pytest.approx(5171.89, abs=5)  # 250 kt, 1.5 km legal
    assert m["critical_distance_no_legal_m"] == pytest.approx(3671.89, abs=5)
    assert m["first_inside_m"] is not None and m["first_inside_m"] > 8000
    # occupied cells appear inside the truth volumes, and mostly there
    inside = sum(r["inside_cells"] for r in rows)
    outside = sum(r["outside_cells"] for r in rows)
    assert inside > 0 and inside > 3 * outside
    assert all(r["iteration_ms"] > 0 for r in rows)
    pngs = sorted(p.name for p in (run_dir / "plots").glob("*.png"))
    # the paper's six figures and, as default.yaml estimates the wind, the wind's
    assert len(pngs) == 7 and any("wind" in name for name in pngs), pngs
    page = (run_dir / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 7 and "http" not in page
    # the frames where the snapshots were taken: mask, tracks and new points drawn over them
    views = sorted((run_dir / "views").glob("*.jpg"))
    assert views and page.count("data:image/jpeg;base64,") == len(views)
    assert views[-1].stem.endswith("end")


def test_report_rebuilds_from_the_files(run_dir: Path) -> None:
    from skysense.cli import main

    views = sorted(p.name for p in (run_dir / "views").glob("*.jpg"))
    (run_dir / "report.html").unlink()
    for p in [*(run_dir / "plots").glob("*.png"), *(run_dir / "views").glob("*.jpg")]:
        p.unlink()
    assert main(["report", str(run_dir)]) == 0
    assert (run_dir / "report.html").stat().st_size > 10000
    assert len(list((run_dir / "plots").glob("*.png"))) == 7  # six and the wind's
    assert views and sorted(p.name for p in (run_dir / "views").glob("*.jpg")) == views


def test_bad_rows_are_skipped_and_counted_bad_frames_refused(tmp_path: Path, capsys) -> None:
    """A row without a usable pose is skipped and counted; a missing or undecodable frame is
    refused before the run, naming the file, as data check does (one reader, one rule)."""
    import json

    from skysense.cli import main

    clip = make_clip(tmp_path / "c", frames=16, size=(320, 240))
    lines = (clip / "meta.csv").read_text().splitlines()
    cells = lines[12].split(",")
    cells[4] = "nan"  # frame 11's altitude
    lines[12] = ",".join(cells)
    (clip / "meta.csv").write_text("\n".join(lines) + "\n")
    out = tmp_path / "run"
    args = ["run", "--clip", str(clip), "--mask-source", "truth", "--config", "paper",
            "--baseline-m", "50", "--out", str(out), "--no-report"]
    assert main(args) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["frames"] == 16 and m["frames_skipped"] == 1 and m["frames_skipped_metadata"] == 1
    capsys.readouterr()
    args = [str(tmp_path / "run2") if a == str(out) else a for a in args]
    (clip / "frames" / "000009.png").write_bytes(b"not a png")  # unreadable
    assert main(args) == 1
    assert "000009.png: not a PNG or JPEG image" in capsys.readouterr().err
    (clip / "frames" / "000004.png").unlink()  # missing (a sample frame at 50 m baseline)
    assert main(args) == 1
    assert "frames/000004.png|jpg missing" in capsys.readouterr().err
    assert not (tmp_path / "run2").exists()


def test_clip_without_truth_or_masks_runs_and_one_without_clouds_gives_an_empty_grid(
    tmp_path: Path,
) -> None:
    import json

    from skysense.cli import main

    clip = make_clip(tmp_path / "c", frames=12, size=(320, 240), masks=False, truth=False)
    out = tmp_path / "run"
    assert (
        main(
            [
                "run",
                "--clip",
                str(clip),
                "--model",
                "classical",
                "--baseline-m",
                "50",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    assert m["first_inside_m"] is None and m["inside_share_lt7km"] is None and m["margin_m"] is None
    assert (out / "report.html").is_file()
    # --mask-source truth without masks/ is one clear error before the run
    assert (
        main(["run", "--clip", str(clip), "--mask-source", "truth", "--out", str(tmp_path / "r2")])
        == 1
    )
    assert not (tmp_path / "r2" / "metrics.json").exists()
    empty = make_clip(tmp_path / "e", frames=12, size=(320, 240), clouds=())
    out = tmp_path / "run_e"
    assert (
        main(
            [
                "run",
                "--clip",
                str(empty),
                "--mask-source",
                "truth",
                "--baseline-m",
                "50",
                "--out",
                str(out),
                "--no-report",
            ]
        )
        == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    g = np.load(out / "grid.npz")
    assert len(g["keys3d"]) == 0 and m["sample_frames"] > 0


def test_backward_time_and_missing_intrinsics_fail_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from skysense.cli import main

    clip = make_clip(tmp_path / "c", frames=6, size=(160, 120))
    lines = (clip / "meta.csv").read_text().splitlines()
    a, b = lines[3].split(","), lines[4].split(",")
    a[1], b[1] = b[1], a[1]
    lines[3], lines[4] = ",".join(a), ",".join(b)
    (clip / "meta.csv").write_text("\n".join(lines) + "\n")
    assert (
        main(["run", "--clip", str(clip), "--mask-source", "truth", "--out", str(tmp_path / "r")])
        == 1
    )
    err = capsys.readouterr().err
    assert "meta.csv" in err and "increase" in err and len(err.strip().splitlines()) == 1
    clip2 = make_clip(tmp_path / "c2", frames=3, size=(160, 120))
    text = (clip2 / "clip.yaml").read_text()
    (clip2 / "clip.yaml").write_text(text.replace("camera:", "camera_gone:"))
    assert (
        main(["run", "--clip", str(clip2), "--mask-source", "truth", "--out", str(tmp_path / "r2")])
        == 1
    )
    assert "intrinsics" in capsys.readouterr().err
    assert not (tmp_path / "r" / "metrics.json").exists()


def test_truth_drifts_with_the_clips_wind(tmp_path: Path) -> None:
    from skysense.metrics.truth import truth_drift

    clip_dir = make_clip(tmp_path / "c", frames=2, size=(160, 120))
    assert truth_drift(read_clip(clip_dir).info.extra)[0].tolist() == [0.0, 0.0, 0.0]
    text = (clip_dir / "clip.yaml").read_text()
    (clip_dir / "clip.yaml").write_text(
        text + "wind_ned: [5.0, -8.0, 0.0]\nsim: {truth_time_s: 2.0}\n"
    )
    w, t0 = truth_drift(read_clip(clip_dir).info.extra)
    assert w.tolist() == [5.0, -8.0, 0.0] and t0 == 2.0


def test_mask_dilation_gives_back_the_rim_a_shrunken_mask_lost(clip_dir: Path) -> None:
    """A segmenter that misses a 6 px rim (eroded true masks): grown again by 6 px, the first
    sample frame finds nearly the features of the true masks; ``segmented_px`` stays the
    segmenter's own count."""
    clip = read_clip(clip_dir)
    row = next(r for r in clip.meta if int(r["frame"]) == 0)
    img = cv2.imread(str(clip.frame_path(0)))
    truth = cv2.imread(str(clip.mask_path(0)), cv2.IMREAD_GRAYSCALE) > 0
    shrunk = cv2.erode(truth.astype(np.uint8), np.ones((13, 13), np.uint8)).astype(bool)

    def first(mask: np.ndarray, dilate: int) -> dict:
        cfg = load_pipeline_config("paper", overrides={"filters.mask_dilate_px": dilate})
        pipe = Pipeline(cfg, None, clip.info.camera, origin=clip.info.origin,
                        rng=np.random.default_rng(0))
        return pipe.step(img, row, mask).counts

    full, lost, back = first(truth, 0), first(shrunk, 0), first(shrunk, 6)
    assert lost["features_detected"] < 0.9 * full["features_detected"]  # 844 of 966
    assert back["features_detected"] >= 0.97 * full["features_detected"]  # 971
    assert back["segmented_px"] == lost["segmented_px"] == int(shrunk.sum())


def _sideways_speeds(clip_dir: Path, overrides: dict) -> tuple[np.ndarray, int]:
    """Run ``paper`` on the synthetic clip: each emitted point's ``v sin θ`` (m/s, θ its
    bearing off the flight line from the camera that emitted it) and the points held back."""
    clip = read_clip(clip_dir)
    cfg = load_pipeline_config("paper", overrides={"sampling.baseline_m": 50.0, **overrides})
    pipe = Pipeline(cfg, None, clip.info.camera, origin=clip.info.origin,
                    rng=np.random.default_rng(0))
    speeds, held, prev = [], 0, None
    for row in clip.meta[: len(clip.meta) // 2]:  # the first half: tracks and points enough
        f = int(row["frame"])
        if not pipe.wants_frame(row):
            pipe.step(None, row)
            continue
        img = cv2.imread(str(clip.frame_path(f)))
        up = pipe.step(img, row, cv2.imread(str(clip.mask_path(f)), cv2.IMREAD_GRAYSCALE) > 0)
        held += up.counts["held_drift"]
        if prev is not None and len(up.points):
            vel = (up.pose.C - prev[0]) / (up.t - prev[1])
            ray = up.points - up.pose.C
            ray /= np.linalg.norm(ray, axis=1, keepdims=True)
            speeds.append(np.linalg.norm(np.cross(ray, vel), axis=1))
        prev = (up.pose.C, up.t)
    return np.concatenate(speeds), held


def test_drift_gate_holds_back_the_points_near_the_focus_of_expansion(clip_dir: Path) -> None:
    free, held = _sideways_speeds(clip_dir, {})
    assert held == 0  # off by default
    cut = float(np.median(free))  # m/s: half the points' baseline grows across them slower
    # a 0.1·cut m/s slide may cost 10 % of the range: points whose v sin θ < cut are held back
    gated, held = _sideways_speeds(
        clip_dir, {"triangulation.surface_drift_ms": 0.1 * cut,
                   "triangulation.max_drift_range_error": 0.1}
    )
    assert held > 0
    assert 0 < len(gated) < 0.8 * len(free)
    assert gated.min() >= 0.95 * cut, (gated.min(), cut)


def test_slide_gate_on_rigid_clouds_holds_back_only_points_near_the_focus_of_expansion(
    clip_dir: Path,
) -> None:
    """The synthetic clip's clouds are rigid: what the slide gate measures there is pixel noise
    over parallax, large only where the parallax is small (near the focus of expansion; the
    paper config has no angle gate). At 10 % it holds back about a tenth of the points, the
    slowest-crossing ones; at 0.01 % nearly all of them."""
    free, _ = _sideways_speeds(clip_dir, {})
    loose, held = _sideways_speeds(clip_dir, {"triangulation.max_slide_range_error": 0.1})
    assert 0 < held < 0.2 * len(free), (held, len(free))
    assert np.percentile(loose, 10) > 1.2 * np.percentile(free, 10), (
        np.percentile(loose, 10), np.percentile(free, 10))
    tight, held_tight = _sideways_speeds(clip_dir,
                                         {"triangulation.max_slide_range_error": 1e-4})
    assert len(tight) < 0.1 * len(free) and held_tight > 5 * held, (len(tight), held_tight)
    with pytest.raises(ConfigError, match="max_slide_range_error"):
        load_pipeline_config("default", {"triangulation.max_slide_range_error": 0.0})


def test_config_refuses_a_negative_drift_or_an_error_share_outside_0_1() -> None:
    with pytest.raises(ConfigError, match="surface_drift_ms"):
        load_pipeline_config("default", {"triangulation.surface_drift_ms": -0.5})
    with pytest.raises(ConfigError, match="max_drift_range_error"):
        load_pipeline_config("default", {"triangulation.max_drift_range_error": 0.0})
