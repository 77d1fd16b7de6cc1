"""Each filter stage on planted outliers: contour, homography RANSAC, plausibility, DBSCAN,
duplicates, LK following, and the detector ensemble staying inside the mask."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from skysense.core.errors import ConfigError
from skysense.geometry import Camera, Pose
from skysense.geometry.geodesy import GeoOrigin
from skysense.inference.config import (
    FeaturesConfig,
    PlausibilityConfig,
    TrackingConfig,
    load_pipeline_config,
)
from skysense.inference.features import detect_features, ensemble_images
from skysense.inference.filters import (
    cluster_filter,
    contour_filter,
    grow_mask,
    homography_filter,
)
from skysense.inference.pipeline import Pipeline
from skysense.inference.plausibility import check_points
from skysense.inference.tracks import duplicate_mask, lk_follow
from skysense.inference.triangulation import triangulate_dlt, view_matrices

CAM = Camera.from_fov(800, 600, 60.0, 45.0)


def test_contour_filter_drops_features_off_the_mask() -> None:
    mask = np.zeros((600, 800), bool)
    mask[100:300, 200:500] = True
    pts = np.array([[250, 150], [499, 299], [100, 100], [600, 400], [-5, 10], [900, 200]], float)
    assert contour_filter(pts, mask).tolist() == [True, True, False, False, False, False]


def test_homography_ransac_drops_planted_mismatches() -> None:
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 800, (200, 2))
    # a slow zoom about the focus of expansion, as ahead-looking flight gives
    b = (a - [400, 300]) * 1.01 + [400, 300] + rng.normal(0, 0.3, (200, 2))
    bad = rng.choice(200, 20, replace=False)
    b[bad] += rng.uniform(25, 60, (20, 2)) * rng.choice([-1, 1], (20, 2))
    keep = homography_filter(a, b, 10.0, np.random.default_rng(1))
    assert not keep[bad].any()
    good = np.setdiff1d(np.arange(200), bad)
    assert keep[good].mean() > 0.98
    # too few pairs to test: all kept
    assert homography_filter(a[:3], b[:3], 10.0).all()


def _views(n_views: int = 4) -> list[Pose]:
    return [
        Pose.from_attitude(np.array([i * 200.0, 0.0, -1500.0]), 0.0, 0.0, 0.0)
        for i in range(n_views)
    ]


def test_plausibility_flags_each_planted_fault() -> None:
    poses = _views()
    rng = np.random.default_rng(2)
    pts = np.stack(
        [rng.uniform(6000, 9000, 10), rng.uniform(-1500, 1500, 10), rng.uniform(-2200, -1700, 10)],
        axis=1,
    )
    obs = np.stack([p.project(CAM, pts)[0] for p in poses])
    obs[:, 0] += np.array([[0, 0], [0, 0], [0, 0], [40, -30]])  # point 0: one bad view
    P, rot, off = view_matrices(poses, CAM, None)
    X = triangulate_dlt(P, obs)
    X_ned = X @ rot.T + off
    # plant: point 1 far beyond 20 km, point 2 behind the cameras, point 3 outside the image
    X_ned[1] = poses[-1].C + np.array([25000.0, 0.0, 0.0])
    X_ned[2] = poses[-1].C + np.array([-3000.0, 0.0, 0.0])
    X_ned[3] = poses[-1].C + np.array([3000.0, 4000.0, 0.0])
    X_ned[4] = np.nan
    X = (X_ned - off) @ rot
    # the reprojection test would flag 1–3 too (they no longer match their pixels):
    # give them pixels of their own
    obs2 = obs.copy()
    for k in (1, 2, 3):
        obs2[:, k] = np.stack([p.project(CAM, X_ned[k : k + 1])[0][0] for p in poses])
    res = check_points(
        P, obs2, X, X_ned, poses[-1], CAM, PlausibilityConfig(max_reprojection_px=10.0)
    )
    assert res.bad_reprojection[0] and res.keep[5:].all()
    assert res.too_far[1] and res.behind[2] and res.outside_image[3] and res.not_finite[4]
    assert res.implausible[1:5].all() and not res.implausible[0]
    assert res.keep.tolist() == [False] * 5 + [True] * 5


def test_points_too_close_above_the_terrain_go_and_the_earth_curves() -> None:
    """Cameras at 1500 m flying north, the terrain at 500 m, 150 m of margin: the floor is at
    650 m. Heights by hand (R = 6371 km, h = 1500 - D + N^2 / 2R): 8 km ahead 700 m down,
    805.0 m (kept); 900 m down, 605.0 m (dropped); 15 km ahead 860 m down, 657.7 m (kept;
    a flat Earth would put it at 640 m, under the floor)."""
    origin = GeoOrigin(47.95, 11.6, 1500.0)
    poses = [Pose.from_attitude(np.array([i * 200.0, 0.0, 0.0]), 0.0, 0.0, 0.0) for i in range(4)]
    X_ned = np.array([[8000.0, 0.0, 700.0], [8000.0, 0.0, 900.0], [15000.0, 0.0, 860.0]])
    obs = np.stack([p.project(CAM, X_ned)[0] for p in poses])
    P, rot, off = view_matrices(poses, CAM, None)
    X = (X_ned - off) @ rot
    cfg = PlausibilityConfig(min_height_above_terrain_m=150.0)
    res = check_points(P, obs, X, X_ned, poses[-1], CAM, cfg, 650.0, origin)
    assert res.too_low.tolist() == [False, True, False]
    assert res.keep.tolist() == [True, False, True] and res.implausible.tolist()[1]
    assert check_points(P, obs, X, X_ned, poses[-1], CAM, cfg).keep.all()  # no terrain
    # the pipeline's floor: terrain + margin, and off without either
    assert Pipeline(load_pipeline_config("paper"), None, CAM, origin, terrain_alt_m=500.0
                    ).floor_alt_m is None  # the paper has no such test
    flight = load_pipeline_config("paper", {"plausibility.min_height_above_terrain_m": 150.0})
    assert Pipeline(flight, None, CAM, origin, terrain_alt_m=500.0).floor_alt_m == 650.0
    assert Pipeline(flight, None, CAM, origin).floor_alt_m is None
    with pytest.raises(ConfigError, match="min_height_above_terrain_m"):
        PlausibilityConfig(min_height_above_terrain_m=-1.0)


def test_dbscan_removes_isolated_points_only() -> None:
    rng = np.random.default_rng(3)
    cloud = rng.normal([8000, 0, -2000], 150, (400, 3))
    lonely = np.array(
        [[2000.0, 5000.0, -1000.0], [15000.0, -6000.0, -3000.0], [8000.0, 4000.0, -2000.0]]
    )
    keep = cluster_filter(np.concatenate([cloud, lonely]), eps_m=300.0, min_samples=5)
    assert keep[:400].mean() > 0.99
    assert not keep[400:].any()
    exact = cluster_filter(np.concatenate([cloud, lonely]), eps_m=300.0, min_samples=5, quantum_m=0)
    assert (exact == keep).mean() > 0.99


def test_duplicates_across_tracks_keep_the_oldest() -> None:
    pts = np.array([[10.0, 10.0], [10.5, 10.2], [50.0, 50.0], [50.3, 50.0], [90.0, 90.0]])
    owner = np.array([0, 1, 2, 2, 1])
    drop = duplicate_mask(pts, owner, 2.0)
    # feature 1 copies track 0's feature; 2 and 3 are one track's own neighbours, kept
    assert drop.tolist() == [False, True, False, False, False]


def _textured(rng: np.random.Generator) -> np.ndarray:
    img = np.full((300, 400), 90, np.uint8)
    for _ in range(250):
        c = (int(rng.integers(0, 400)), int(rng.integers(0, 300)))
        cv2.circle(img, c, int(rng.integers(3, 12)), int(rng.integers(140, 255)), -1, cv2.LINE_AA)
    return cv2.GaussianBlur(img, (3, 3), 0)


def test_lk_follows_a_shift_and_flags_points_that_leave() -> None:
    rng = np.random.default_rng(4)
    a = _textured(rng)
    m = np.float32([[1, 0, 6.0], [0, 1, -4.0]])
    b = cv2.warpAffine(a, m, (400, 300), borderValue=90)
    pts = cv2.goodFeaturesToTrack(a, 200, 0.01, 7).reshape(-1, 2)
    pts = pts[(pts[:, 0] > 30) & (pts[:, 0] < 370) & (pts[:, 1] > 30) & (pts[:, 1] < 270)]
    pts = np.concatenate([pts, [[398.0, 150.0]]]).astype(np.float32)  # this one leaves the image
    new, ok = lk_follow(a, b, pts, TrackingConfig(forward_backward_px=1.0))
    err = np.linalg.norm(new[ok] - (pts[ok] + [6.0, -4.0]), axis=1)
    assert ok[:-1].mean() > 0.9 and np.median(err) < 0.3
    assert not ok[-1]


@pytest.mark.parametrize("images", [("raw",), ("raw", "clahe", "blur")], ids=["raw", "ensemble"])
def test_ensemble_detects_inside_the_mask_only(images: tuple[str, ...]) -> None:
    rng = np.random.default_rng(5)
    img = _textured(rng)
    mask = np.zeros(img.shape, bool)
    mask[50:250, 100:300] = True
    pts = detect_features(img, mask, FeaturesConfig(images=images))
    assert len(pts) > 20
    assert contour_filter(pts, mask).all()
    if len(images) == 3:
        assert len(pts) >= len(detect_features(img, mask, FeaturesConfig(images=("raw",))))
    assert len(detect_features(img, np.zeros_like(mask), FeaturesConfig())) == 0


def test_shi_tomasi_on_the_masks_bounding_box_finds_the_whole_frames_corners() -> None:
    """detect_features runs Shi–Tomasi on the mask's bounding box only: the corners must be
    exactly OpenCV's on the whole frame, for masks in a corner, at an edge and in two parts."""
    rng = np.random.default_rng(6)
    img = _textured(rng)
    cfg = FeaturesConfig(images=("raw", "clahe", "blur"), detectors=("shi_tomasi",))
    for box in ([(0, 40, 0, 60)], [(100, 300, 350, 400)], [(20, 60, 30, 90), (200, 260, 300, 390)]):
        mask = np.zeros(img.shape, bool)
        for y0, y1, x0, x1 in box:
            mask[y0:y1, x0:x1] = True
        m8 = mask.astype(np.uint8) * 255
        ref = np.concatenate([
            cv2.goodFeaturesToTrack(im, cfg.shi_tomasi_max_corners, cfg.shi_tomasi_quality,
                                    cfg.shi_tomasi_min_distance_px, mask=m8,
                                    blockSize=cfg.shi_tomasi_block_size).reshape(-1, 2)
            for im in ensemble_images(img, cfg)
        ])
        _, first = np.unique(np.floor(ref * 2.0).astype(np.int64), axis=0, return_index=True)
        ref = ref[np.sort(first)]
        np.testing.assert_array_equal(detect_features(img, mask, cfg), ref[: cfg.max_per_frame])


def test_grow_mask_grows_by_the_given_pixels_and_the_config_refuses_negative() -> None:
    m = np.zeros((7, 7), bool)
    m[3, 3] = True
    g = grow_mask(m, 2)
    # a 5x5 square around the pixel: rows and columns 1..5
    assert g.sum() == 25 and g[1:6, 1:6].all() and not g[0].any() and not g[:, 6].any()
    np.testing.assert_array_equal(grow_mask(m, 0), m)
    with pytest.raises(ConfigError, match="mask_dilate_px"):
        load_pipeline_config("default", {"filters.mask_dilate_px": -1})
