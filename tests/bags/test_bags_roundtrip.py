"""Clip -> bag -> clip: the same poses, the same frames, the same ``skysense run`` metrics;
and the run's own bag (Octomap, OccupancyGrid, PointCloud2) read back with rosbags."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from skysense.cli import main
from skysense.formats import read_clip
from skysense.formats.run import read_grid_npz, read_iterations_csv
from skysense.geometry.pose import Pose

#: metrics that measure this machine (time, memory), not the estimate
MACHINE_KEYS = {"iteration_ms_median", "iteration_ms_p95", "realtime_factor", "peak_rss_mb"}
MACHINE_COLUMNS = {"iteration_ms", "segment_ms", "rss_mb"}
RUN = ["--mask-source", "truth", "--config", "paper", "--baseline-m", "50", "--no-report"]


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)
    return a == b


def _read_bag(path: Path) -> dict[str, list]:
    from rosbags.highlevel import AnyReader

    out: dict[str, list] = {}
    with AnyReader([path]) as r:
        types = {name: info.msgtype for name, info in r.topics.items()}
        for conn, ns, raw in r.messages():
            out.setdefault(conn.topic, []).append((ns, r.deserialize(raw, conn.msgtype)))
    out["__types__"] = types
    return out


@pytest.fixture(scope="module")
def round_trip(sim_clip: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The sim clip exported, imported back, and both run (the imported one with --bag-out)."""
    d = tmp_path_factory.mktemp("roundtrip")
    assert main(["data", "export-bag", str(sim_clip), "--out", str(d / "bag")]) == 0
    assert main(["data", "import-bag", str(d / "bag"), "--out", str(d / "back")]) == 0
    assert main(["run", "--clip", str(sim_clip), *RUN, "--out", str(d / "run0")]) == 0
    args = ["--out", str(d / "run1"), "--bag-out", str(d / "run1-bag")]
    assert main(["run", "--clip", str(d / "back"), *RUN, *args]) == 0
    return {
        "clip": sim_clip,
        "bag": d / "bag",
        "back": d / "back",
        "run0": d / "run0",
        "run1": d / "run1",
        "runbag": d / "run1-bag",
    }


def test_round_trip_gives_identical_run_metrics(round_trip: dict[str, Path]) -> None:
    m0 = json.loads((round_trip["run0"] / "metrics.json").read_text())
    m1 = json.loads((round_trip["run1"] / "metrics.json").read_text())
    assert m0["sample_frames"] == 16 and m0["first_inside_m"] is not None  # a run with content
    assert set(m0) == set(m1)
    differ = {k: (m0[k], m1[k]) for k in m0 if k not in MACHINE_KEYS and not _same(m0[k], m1[k])}
    assert differ == {}
    rows0 = read_iterations_csv(round_trip["run0"] / "iterations.csv")
    rows1 = read_iterations_csv(round_trip["run1"] / "iterations.csv")
    assert len(rows0) == len(rows1) == 16
    for r0, r1 in zip(rows0, rows1, strict=True):
        for col in set(r0) - MACHINE_COLUMNS:
            assert _same(r0[col], r1[col]) or (math.isnan(r0[col]) and math.isnan(r1[col])), col


def test_round_trip_keeps_frames_masks_truth_and_header(round_trip: dict[str, Path]) -> None:
    a, b = read_clip(round_trip["clip"]), read_clip(round_trip["back"])
    assert b.info.camera == a.info.camera and b.info.origin == a.info.origin
    assert b.info.extra["wind_ned"] == a.info.extra["wind_ned"]
    assert b.info.extra["sim"] == a.info.extra["sim"] and b.info.fps == a.info.fps
    assert b.truth == a.truth
    for ra in a.meta:
        f = int(ra["frame"])
        fa = cv2.imread(str(a.frame_path(f)), cv2.IMREAD_UNCHANGED)
        fb = cv2.imread(str(b.frame_path(f)), cv2.IMREAD_UNCHANGED)
        assert np.array_equal(fa, fb)
        ma, mb = cv2.imread(str(a.mask_path(f)), 0), cv2.imread(str(b.mask_path(f)), 0)
        assert np.array_equal(ma > 0, mb > 0)


def test_run_bag_holds_the_three_topics_per_sample_frame(round_trip: dict[str, Path]) -> None:
    bag = _read_bag(round_trip["runbag"])
    assert bag["__types__"] == {
        "/skysense/octomap": "octomap_msgs/msg/Octomap",
        "/skysense/grid2d": "nav_msgs/msg/OccupancyGrid",
        "/skysense/points": "sensor_msgs/msg/PointCloud2",
    }
    rows = read_iterations_csv(round_trip["run1"] / "iterations.csv")
    for topic in ("/skysense/octomap", "/skysense/grid2d", "/skysense/points"):
        stamps = [ns for ns, _ in bag[topic]]
        assert stamps == [round(r["t"] * 1e9) for r in rows], topic  # the sample frames' times
    # the last Octomap is grid.bt's tree, byte for byte after the file's header
    bt = (round_trip["run1"] / "grid.bt").read_bytes()
    last = bag["/skysense/octomap"][-1][1]
    assert last.binary and last.id == "OcTree" and last.resolution == 300.0
    assert last.data.tobytes() == bt[bt.index(b"\ndata\n") + 6 :] and len(last.data) > 0
    # the last OccupancyGrid is grid.npz's 2D grid: cell (north i, east j) at row i, column j
    grid = read_grid_npz(round_trip["run1"] / "grid.npz")
    occ = bag["/skysense/grid2d"][-1][1]
    cells = occ.data.reshape(occ.info.height, occ.info.width)
    e0 = round(occ.info.origin.position.x / 300.0)
    n0 = round(occ.info.origin.position.y / 300.0)
    want = {
        (int(n), int(e)): round(100 * p)
        for (n, e), p in zip(grid["keys2d"], grid["p2d"], strict=True)
    }
    got = {
        (int(i + n0), int(j + e0)): int(cells[i, j])
        for i, j in zip(*np.nonzero(cells), strict=True)
    }
    assert got == {k: v for k, v in want.items() if v > 0} and len(got) > 0
    # the points: ENU float32, as many as entered the grids, and some of them at all
    widths = [msg.width for _, msg in bag["/skysense/points"]]
    assert sum(widths) > 0
    pc = bag["/skysense/points"][int(np.argmax(widths))][1]
    xyz = np.frombuffer(pc.data.tobytes(), "<f4").reshape(-1, 3)
    assert [f.name for f in pc.fields] == ["x", "y", "z"] and pc.point_step == 12
    assert np.all(xyz[:, 1] > 5000) and np.all(xyz[:, 2] > 0)  # north of the aircraft, up


def test_report_writes_the_same_run_bag_again(round_trip: dict[str, Path], tmp_path) -> None:
    out = tmp_path / "again"
    assert main(["report", str(round_trip["run1"]), "--bag", str(out)]) == 0
    a, b = _read_bag(round_trip["runbag"]), _read_bag(out)
    assert a["__types__"] == b["__types__"]
    for topic in a["__types__"]:
        assert [ns for ns, _ in a[topic]] == [ns for ns, _ in b[topic]]
    # and a second time over an earlier bag replaces it (the API: no plots again)
    from skysense.bags import write_run_bag

    assert write_run_bag(round_trip["run1"], out).messages["/skysense/points"] == 16
    assert sorted(p.name for p in out.iterdir()) == ["again.db3", "metadata.yaml"]


@pytest.mark.parametrize(
    ("world", "body", "storage", "compressed"),
    [("ned", "frd", "sqlite3", False), ("enu", "flu", "mcap", True)],
    ids=["ned-frd-sqlite3", "enu-flu-mcap-compressed"],
)
def test_poses_round_trip_to_1e6(tmp_path, make_clip, world, body, storage, compressed) -> None:
    """Random attitudes, gimbal angles, a lever arm and a real clock come back to 1e-6."""
    rng = np.random.default_rng(3)
    rows = [
        {
            "frame": i,
            "t": 0.1 * i,
            "lat": 47.9 + 1e-4 * i,
            "lon": 11.6 - 2e-4 * i,
            "alt": 1500.0 + i,
            "roll": rng.uniform(-60, 60),
            "pitch": rng.uniform(-80, 80),
            "yaw": rng.uniform(-179, 179),
            "pan": rng.uniform(-170, 170),
            "tilt": rng.uniform(-80, 80),
            "gimbal_roll": rng.uniform(-30, 30),
        }
        for i in range(12)
    ]
    clip = make_clip(
        tmp_path / "clip",
        rows,
        extra={"time_origin_ns": 1_700_000_000_123_456_789},
        lever=(1.5, -0.2, 0.4),
    )
    bag, back = tmp_path / "bag", tmp_path / "back"
    args = ["--world", world, "--body", body, "--storage", storage]
    assert (
        main(
            [
                "data",
                "export-bag",
                str(clip),
                "--out",
                str(bag),
                *args,
                *(["--compressed"] if compressed else []),
            ]
        )
        == 0
    )
    assert main(["data", "import-bag", str(bag), "--out", str(back)]) == 0
    a, b = read_clip(clip), read_clip(back)
    assert b.info.extra["time_origin_ns"] == 1_700_000_000_123_456_789
    assert b.info.lever_arm_body == (1.5, -0.2, 0.4)
    assert b.info.extra["bag"]["conventions"] == f"{world}/{body}"
    assert len(b.meta) == len(a.meta)
    for ra, rb in zip(a.meta, b.meta, strict=True):
        assert ra["frame"] == rb["frame"] and abs(ra["t"] - rb["t"]) < 1e-9
        pa = Pose.from_meta(ra, a.info.origin, np.asarray(a.info.lever_arm_body))
        pb = Pose.from_meta(rb, b.info.origin, np.asarray(b.info.lever_arm_body))
        np.testing.assert_allclose(pb.C, pa.C, atol=1e-6)
        np.testing.assert_allclose(pb.R_nc, pa.R_nc, atol=1e-9)
        for k in ("roll", "pitch", "yaw", "pan", "tilt", "gimbal_roll"):
            assert abs((rb[k] - ra[k] + 180) % 360 - 180) < 1e-6, k
        f = int(ra["frame"])
        assert np.array_equal(cv2.imread(str(a.frame_path(f))), cv2.imread(str(b.frame_path(f))))
