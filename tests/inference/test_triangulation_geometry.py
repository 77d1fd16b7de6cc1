"""Triangulation and homography against known scenes, OpenCV and kornia."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from skysense.geometry import Camera, Pose
from skysense.inference.filters import fit_homography
from skysense.inference.triangulation import (
    air_mass_poses,
    cross_speeds,
    project_points,
    refine_points,
    reprojection_errors,
    slide_range_errors,
    triangulate_dlt,
    triangulation_angles,
    view_matrices,
)

CAM = Camera.from_fov(800, 600, 60.0, 45.0)


def _scene(
    rng: np.random.Generator,
    n: int = 200,
    views: int = 5,
    baseline: float = 200.0,
    dist: float = 10000.0,
) -> tuple[list[Pose], np.ndarray]:
    """Cameras flying north at 1500 m, looking ahead; points about ``dist`` ahead."""
    poses = [
        Pose.from_attitude(np.array([i * baseline, 0.0, -1500.0]), 0.0, 0.0, 0.0, tilt=2.0)
        for i in range(views)
    ]
    pts = np.stack(
        [
            rng.uniform(dist - 1000, dist + 1000, n),
            rng.uniform(-3000, 3000, n),
            rng.uniform(-2500, -1000, n),
        ],
        axis=1,
    )
    return poses, pts


def _observe(poses: list[Pose], pts: np.ndarray) -> np.ndarray:
    return np.stack([p.project(CAM, pts)[0] for p in poses])


@pytest.mark.parametrize("absolute", [True, False], ids=["absolute", "relative"])
def test_exact_projections_recover_points_at_10km(absolute: bool) -> None:
    rng = np.random.default_rng(1)
    poses, pts = _scene(rng)
    obs = _observe(poses, pts)
    P, rot, off = view_matrices(poses, CAM, None if absolute else poses[0])
    X = triangulate_dlt(P, obs) @ rot.T + off
    err = np.linalg.norm(X - pts, axis=1)
    assert err.max() < 1.0, err.max()


def test_refinement_lowers_reprojection_error_on_noisy_views() -> None:
    rng = np.random.default_rng(2)
    poses, pts = _scene(rng, views=6, dist=4000.0)
    obs = _observe(poses, pts) + rng.normal(0, 0.5, (6, len(pts), 2))
    P, rot, off = view_matrices(poses, CAM, None)
    x0 = triangulate_dlt(P, obs)
    x1 = refine_points(P, obs, x0, iterations=10)
    e0 = (reprojection_errors(P, obs, x0) ** 2).sum(axis=0)
    e1 = (reprojection_errors(P, obs, x1) ** 2).sum(axis=0)
    assert np.all(e1 <= e0 + 1e-9)
    assert e1.mean() < e0.mean()
    # and the refined points are no farther from the truth on average
    d0 = np.median(np.linalg.norm(x0 @ rot.T + off - pts, axis=1))
    d1 = np.median(np.linalg.norm(x1 @ rot.T + off - pts, axis=1))
    assert d1 <= d0 * 1.05


def test_two_view_dlt_matches_cv2_triangulate_points() -> None:
    rng = np.random.default_rng(3)
    poses, pts = _scene(rng, views=2, baseline=300.0, dist=5000.0)
    obs = _observe(poses, pts) + rng.normal(0, 0.5, (2, len(pts), 2))
    P, _, off = view_matrices(poses, CAM, None)
    xh = cv2.triangulatePoints(P[0], P[1], obs[0].T.copy(), obs[1].T.copy())
    theirs = (xh[:3] / xh[3]).T
    # OpenCV weights the equations as they come: the same linear solution, to float precision.
    ours = triangulate_dlt(P, obs)
    rel = np.linalg.norm(ours - theirs, axis=1) / np.linalg.norm(theirs, axis=1)
    assert rel.max() < 1e-6
    # and both sit where the noise allows: 0.5 px over 300 m at 5 km is a few hundred metres
    assert np.median(np.linalg.norm(ours + off - pts, axis=1)) < 400.0


def test_two_view_dlt_matches_kornia() -> None:
    torch = pytest.importorskip("torch")
    kg = pytest.importorskip("kornia.geometry.epipolar")
    rng = np.random.default_rng(4)
    poses, pts = _scene(rng, views=2, baseline=300.0, dist=5000.0)
    obs = _observe(poses, pts)
    P, _, _ = view_matrices(poses, CAM, None)
    ours = triangulate_dlt(P, obs)
    theirs = kg.triangulate_points(
        torch.from_numpy(P[0]),
        torch.from_numpy(P[1]),
        torch.from_numpy(obs[0]),
        torch.from_numpy(obs[1]),
    ).numpy()
    assert np.linalg.norm(ours - theirs, axis=1).max() < 1.0


def test_points_behind_and_angles() -> None:
    rng = np.random.default_rng(5)
    poses, pts = _scene(rng, n=20)
    P, rot, off = view_matrices(poses, CAM, None)
    local = (pts - off) @ rot
    _, depth = project_points(P, local)
    assert np.all(depth > 0)
    ang = triangulation_angles(np.stack([p.C for p in poses]), pts)
    # 800 m of baseline seen from about 10 km: a few degrees at most, never zero
    assert np.all(ang > 0) and np.all(ang < 6)
    # a point straight ahead on the flight line (the focus of expansion) has no angle at all
    foe = np.array([[20000.0, 0.0, -1500.0]])
    assert triangulation_angles(np.stack([p.C for p in poses]), foe)[0] < 1e-3


def test_cross_speeds_hand_worked() -> None:
    # 36 m/s (70 kt) north for 10 s: 360 m of baseline, the last camera at x = 360 m
    C = np.array([[0.0, 0.0, -1500.0], [180.0, 0.0, -1500.0], [360.0, 0.0, -1500.0]])
    t = np.array([0.0, 5.0, 10.0])
    s30, c30 = np.sin(np.radians(30)), np.cos(np.radians(30))
    X = C[-1] + np.array([
        [8000.0, 0.0, 0.0],  # straight ahead: the baseline never grows across the ray
        [8000.0 * c30, 8000.0 * s30, 0.0],  # 30° off: 360 m · sin 30° in 10 s
        [0.0, 8000.0, 0.0],  # abeam: all of it
    ])
    np.testing.assert_allclose(cross_speeds(C, t, X), [0.0, 18.0, 36.0], atol=1e-9)
    # views that span no time give no speed to divide by
    assert np.isinf(cross_speeds(C, np.zeros(3), X)).all()


def _slid(direction: np.ndarray, u: float = 1.0) -> tuple[list[Pose], np.ndarray, np.ndarray]:
    """70 kt north for 10 s, looking 30° right, a feature 8 km along that ray sliding ``u`` m/s
    in ``direction``: the poses, the observations (V, 1, 2) and the times."""
    times = np.linspace(0.0, 10.0, 11)
    poses = [Pose.from_attitude(np.array([36.0 * tk, 0.0, -1500.0]), 0.0, 0.0, 30.0)
             for tk in times]
    th = np.radians(30.0)
    x_now = poses[-1].C + 8000.0 * np.array([np.cos(th), np.sin(th), 0.0])
    pts = [x_now + u * (tk - times[-1]) * direction for tk in times]
    obs = np.stack([p.project(CAM, x[None])[0] for p, x in zip(poses, pts, strict=True)])
    return poses, obs, times


def test_a_sliding_point_looks_nearer_by_slide_over_cross_speed() -> None:
    """The relation the drift gate rests on: a feature sliding ``u`` = 1 m/s across its ray,
    away from the focus of expansion, triangulates about ``u / (cross + u)`` of its range too
    near."""
    th = np.radians(30.0)
    poses, obs, times = _slid(np.array([-np.sin(th), np.cos(th), 0.0]))  # away from the track
    P, rot, off = view_matrices(poses, CAM, None)
    X = triangulate_dlt(P, obs) @ rot.T + off
    cross = cross_speeds(np.stack([p.C for p in poses]), times, X)[0]
    assert cross == pytest.approx(36.0 * np.sin(th), rel=0.02)  # 18 m/s
    short = 1.0 - np.linalg.norm(X[0] - poses[-1].C) / 8000.0
    assert short == pytest.approx(1.0 / (cross + 1.0), rel=0.1)  # about 5 %, not 0


def _slide_error(poses: list[Pose], obs: np.ndarray, times: np.ndarray) -> tuple[float, float]:
    """(slide_range_errors, the true share of the range lost) for the one feature."""
    P, rot, off = view_matrices(poses, CAM, None)
    X = refine_points(P, obs, triangulate_dlt(P, obs))
    C = np.stack([p.C for p in poses])
    ang = triangulation_angles(C, X @ rot.T + off)
    err = slide_range_errors(P, obs, X, times, ang, CAM.K[0, 0])[0]
    return err, 1.0 - np.linalg.norm(X[0] @ rot.T + off - C[-1]) / 8000.0


def test_a_slide_across_the_epipolar_plane_is_measured_as_slide_over_cross_speed() -> None:
    """The baseline (north) and the ray (30° east, level) span a level epipolar plane: a slide
    of 1 m/s straight down cannot be parallax, stays in the residuals and reads as the range
    error the same slide along the plane would cost, u / cross = 1 / (36 sin 30°) = 1/18,
    while the range itself stays right (to 10 %: 0.059 here, the feature 8.3 km away at the
    first view and 8 km at the last)."""
    down, short = _slide_error(*_slid(np.array([0.0, 0.0, 1.0])))
    assert down == pytest.approx(1.0 / 18.0, rel=0.1)
    assert abs(short) < 0.005
    # the same slide along the plane (away from the flight line) moves the range by 5 %, and
    # the residuals cannot show it: what the gate relies on is that real slides have both parts
    th = np.radians(30.0)
    err, short = _slide_error(*_slid(np.array([-np.sin(th), np.cos(th), 0.0])))
    assert short == pytest.approx(1.0 / 19.0, rel=0.1)
    assert err < 0.002
    # a still feature: nothing to measure
    err, short = _slide_error(*_slid(np.zeros(3)))
    assert err < 1e-6 and abs(short) < 1e-6
    # twice the slide, twice the error; views that span no time measure nothing
    assert _slide_error(*_slid(np.array([0.0, 0.0, 1.0]), 2.0))[0] == pytest.approx(
        2.0 * down, rel=0.01)
    poses, obs, _ = _slid(np.array([0.0, 0.0, 1.0]))
    P, _, _ = view_matrices(poses, CAM, None)
    assert slide_range_errors(P, obs, np.zeros((1, 3)), np.zeros(11), np.ones(1), 500.0)[0] == 0
    # rays that never part (no parallax) leave no range to trust, slide or not
    X = refine_points(P, obs, triangulate_dlt(P, obs))
    assert np.isinf(slide_range_errors(P, obs, X, np.linspace(0, 10, 11), np.zeros(1), 500.0))


def test_homography_matches_kornia_dlt_on_inliers() -> None:
    torch = pytest.importorskip("torch")
    kh = pytest.importorskip("kornia.geometry.homography")
    rng = np.random.default_rng(6)
    h_true = np.array([[1.02, 0.01, 5.0], [-0.01, 0.99, -3.0], [1e-5, -2e-5, 1.0]])
    a = rng.uniform(0, 800, (300, 2))
    ah = np.concatenate([a, np.ones((300, 1))], axis=1) @ h_true.T
    b = ah[:, :2] / ah[:, 2:] + rng.normal(0, 0.3, (300, 2))
    b[:30] += rng.uniform(40, 80, (30, 2))  # planted mismatches
    h, inl = fit_homography(a, b, 3.0, np.random.default_rng(0))
    assert not inl[:30].any() and inl[30:].mean() > 0.97
    hk = kh.find_homography_dlt(
        torch.from_numpy(a[inl][None]), torch.from_numpy(b[inl][None])
    ).numpy()[0]
    hk = hk / hk[2, 2]
    grid = rng.uniform(0, 800, (50, 2))
    g = np.concatenate([grid, np.ones((50, 1))], axis=1)
    ours = g @ (h / h[2, 2]).T
    kor = g @ hk.T
    assert np.abs(ours[:, :2] / ours[:, 2:] - kor[:, :2] / kor[:, 2:]).max() < 0.5


def test_known_wind_removed_recovers_drifting_points() -> None:
    rng = np.random.default_rng(7)
    poses, pts = _scene(rng, n=50, views=6, dist=6000.0)
    times = [i * 5.0 for i in range(6)]  # 200 m every 5 s: 70-kt-like
    wind = np.array([5.0, -8.0, 0.0])
    obs = np.stack([p.project(CAM, pts + wind * t)[0] for p, t in zip(poses, times, strict=True)])
    now = times[-1]
    P, rot, off = view_matrices(air_mass_poses(poses, times, now, wind), CAM, None)
    fixed = triangulate_dlt(P, obs) @ rot.T + off
    assert np.linalg.norm(fixed - (pts + wind * now), axis=1).max() < 1.0
    P, rot, off = view_matrices(poses, CAM, None)
    naive = triangulate_dlt(P, obs) @ rot.T + off
    assert np.median(np.linalg.norm(naive - (pts + wind * now), axis=1)) > 100.0
