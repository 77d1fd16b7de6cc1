"""The renderer: purity and determinism, the mask's definition, world-fixed texture."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from skysense.geometry import Camera
from skysense.sim import (
    CLOUD_ALPHA,
    View,
    WorldConfig,
    load_scenario,
    render,
    sample_still,
    sample_world,
)
from skysense.sim.sampling import random_view_pose, scenario_world


def _world(seed: int):
    rng = np.random.default_rng(seed)
    cam = Camera.from_fov(120, 90, 60.0)
    pose, agl, _ = random_view_pose(rng, cam)
    return sample_world(rng, WorldConfig(n_cumulus_range=(3, 5)), View(cam, pose, agl)), cam, pose


def test_world_and_render_are_deterministic():
    w1, cam, pose = _world(5)
    w2, _, _ = _world(5)
    a = render(w1, cam, pose)
    b = render(w2, cam, pose)
    assert np.array_equal(a.image, b.image) and np.array_equal(a.instances, b.instances)
    w3, _, _ = _world(6)
    assert not np.array_equal(render(w3, cam, pose).image, a.image)


def test_mask_is_the_opacity_threshold_and_instances_are_inside_it():
    for i in range(4):
        r, _ = sample_still(3, i, (160, 120))
        assert np.array_equal(r.mask, r.alpha >= CLOUD_ALPHA)
        assert np.all(r.mask[r.instances > 0])
        # nearly every cloud pixel has an instance id
        assert (r.instances[r.mask] > 0).mean() > 0.98 if r.mask.any() else True


def test_stills_contain_clouds_and_vary():
    fractions = [sample_still(11, i, (96, 72))[0].mask.mean() for i in range(10)]
    assert sum(f > 0.002 for f in fractions) >= 7
    assert len({round(f, 4) for f in fractions}) >= 8


def test_single_channel_is_the_luminance_of_colour():
    w, cam, pose = _world(2)
    col = render(w, cam, pose).image
    gray = render(w, cam, pose, channels=1).image
    assert gray.shape == col.shape[:2] and gray.dtype == np.uint8
    ref = cv2.cvtColor(col, cv2.COLOR_BGR2GRAY).astype(int)
    assert np.abs(gray.astype(int) - ref).max() <= 2


def test_depth_of_cloud_pixels_lies_on_the_cloud():
    s = load_scenario("paper-approach", size=[200, 150])
    world = scenario_world(s)
    pose = s.pose(150.0)
    r = render(world, s.camera(), pose, 150.0, with_depth=True)
    v, u = np.nonzero(r.mask)
    rays = pose.rays_ned(s.camera(), np.stack([u, v], 1).astype(float))
    pts = pose.C + r.depth[v, u, None] * rays
    lo = np.min([o.box_lo for o in world.objects], axis=0)
    hi = np.max([o.box_hi for o in world.objects], axis=0)
    assert np.all((pts >= lo - 1.0) & (pts <= hi + 1.0))


@pytest.mark.parametrize("t0", [50.0, 75.0])
def test_texture_is_fixed_in_the_world(t0):
    """Lucas–Kanade on two frames 2 s apart recovers the motion geometry predicts.

    Points on the cloud are back-projected from frame 1 with the rendered depth and
    projected into frame 2; a texture fixed to the screen (or sliding on the cloud) would
    give tracks far from these predictions.
    """
    s = load_scenario("paper-approach", speed_kt=250, size=[400, 300])
    world, cam = scenario_world(s), s.camera()
    p1, p2 = s.pose(t0), s.pose(t0 + 2.0)
    r1 = render(world, cam, p1, t0, with_depth=True)
    r2 = render(world, cam, p2, t0 + 2.0)
    g1 = cv2.cvtColor(r1.image, cv2.COLOR_BGR2GRAY)
    g2 = cv2.cvtColor(r2.image, cv2.COLOR_BGR2GRAY)
    inner = cv2.erode(r1.mask.astype(np.uint8), np.ones((9, 9), np.uint8))
    pts = cv2.goodFeaturesToTrack(g1, 300, 0.01, 4, mask=inner)
    assert pts is not None and len(pts) >= 40
    tracked, status, _ = cv2.calcOpticalFlowPyrLK(g1, g2, pts, None, winSize=(21, 21), maxLevel=3)
    ok = status.ravel() == 1
    assert ok.mean() > 0.8
    uv = pts.reshape(-1, 2)[ok]
    ui, vi = np.round(uv).astype(int).T
    depth = r1.depth[vi, ui]
    # stay away from depth discontinuities (silhouettes of blobs in front of others)
    dz = cv2.morphologyEx(np.nan_to_num(r1.depth, posinf=1e6), cv2.MORPH_GRADIENT, np.ones((5, 5)))
    smooth = dz[vi, ui] < 0.01 * depth
    X = p1.C + depth[:, None] * p1.rays_ned(cam, uv)
    pred, _ = p2.project(cam, X)
    err = np.linalg.norm(tracked.reshape(-1, 2)[ok] - pred, axis=1)[smooth]
    motion = np.linalg.norm(pred - uv, axis=1)[smooth]
    assert len(err) >= 15
    assert np.median(motion) > 2.0  # the test has teeth: the clouds really move in the image
    assert np.median(err) < 0.35
    assert np.mean(err < 1.0) > 0.8


def test_evolution_changes_clouds_over_time_and_static_clouds_do_not():
    static = load_scenario("paper-approach", size=[160, 120])
    evolving = load_scenario("paper-approach", size=[160, 120], evolution=1.0)
    pose = static.pose(100.0)  # one camera pose, two instants
    for s, changes in ((static, False), (evolving, True)):
        world = scenario_world(s)
        a = render(world, s.camera(), pose, 100.0)
        b = render(world, s.camera(), pose, 130.0)
        assert (a.mask != b.mask).any() == changes
        assert (np.abs(a.image.astype(int) - b.image.astype(int)).max() > 10) == changes
