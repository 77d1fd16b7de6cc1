"""Cloud styles, grounds and scene effects: determinism, exact masks, roll geometry, sun."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from skysense.geometry import Camera, Pose
from skysense.sim import CLOUD_ALPHA, render, sample_still
from skysense.sim.grounds import make_ground
from skysense.sim.looks import LOOKS, MIN_TAU_SCALE
from skysense.sim.sampling import View, WorldConfig
from skysense.sim.styles import CLOUD_STYLES, GROUNDS, Recipe
from skysense.sim.stylesample import style_world, whole_sky_sun
from skysense.sim.world import make_lighting

SIZE = (96, 72)


@pytest.mark.parametrize("style", CLOUD_STYLES)
def test_each_style_is_deterministic_with_exact_masks(style):
    recipe = Recipe(style)
    a, info = sample_still(5, 1, SIZE, recipe=recipe)
    b, _ = sample_still(5, 1, SIZE, recipe=recipe)
    assert np.array_equal(a.image, b.image) and np.array_equal(a.instances, b.instances)
    assert info["style"] == style
    other, _ = sample_still(5, 2, SIZE, recipe=recipe)
    assert not np.array_equal(other.image, a.image)
    cloudy = 0
    for i in range(4):
        r, _ = sample_still(6, i, SIZE, recipe=recipe)
        assert np.array_equal(r.mask, r.alpha >= CLOUD_ALPHA)
        assert np.all(r.mask[r.instances > 0])
        if r.mask.any():
            assert (r.instances[r.mask] > 0).mean() > 0.98
        cloudy += r.mask.mean() > 0.002
    assert cloudy >= 3, f"{style}: clouds should be in view in most stills"


@pytest.mark.parametrize("style", [s for s in CLOUD_STYLES if s != "cumulus"])
def test_styles_draw_their_own_clouds(style):
    """The same seed and index in another style gives other clouds (not a recolouring)."""
    base = sample_still(3, 0, SIZE, recipe=Recipe("cumulus"))[0]
    r = sample_still(3, 0, SIZE, recipe=Recipe(style))[0]
    assert (r.mask != base.mask).mean() > 0.01


@pytest.mark.parametrize("ground", [g for g in GROUNDS if g != "farmland"])
def test_grounds_change_the_picture_never_the_mask(ground):
    plain, _ = sample_still(4, 3, SIZE, recipe=Recipe("puffy"))
    r, info = sample_still(4, 3, SIZE, recipe=Recipe("puffy", ground))
    again, _ = sample_still(4, 3, SIZE, recipe=Recipe("puffy", ground))
    assert info["ground"] == ground and np.array_equal(r.image, again.image)
    assert np.array_equal(r.mask, plain.mask) and np.array_equal(r.instances, plain.instances)
    diff = np.abs(r.image.astype(int) - plain.image.astype(int)).max(axis=2)
    assert diff.max() > 10  # the ground shows somewhere...
    assert diff[plain.alpha > 0.999].max(initial=0) <= 1  # ...but not through opaque cloud


@pytest.mark.parametrize("ground", [g for g in GROUNDS if g != "farmland"])
def test_ground_shaders_are_finite_and_bounded_looking_down(ground):
    cam = Camera.from_fov(64, 48, 60.0)
    pose = Pose.from_attitude(np.zeros(3), 0.0, 0.0, 0.0, 0.0, -60.0)  # steeply down
    world = style_world("puffy", np.random.default_rng(0), WorldConfig(), View(cam, pose, 900.0))
    world = dataclasses.replace(
        world,
        blobs=world.blobs.empty(),
        cirrus=(),
        terrain=make_ground(np.random.default_rng(1), ground, 900.0),
    )
    img = render(world, cam, pose).image
    assert img.std() > 1.0  # a texture, not a flat colour
    assert 5 < img.mean() < 250


def test_sun_effect_relights_but_keeps_the_mask():
    plain, i0 = sample_still(9, 2, SIZE, recipe=Recipe("towering"))
    lit, i1 = sample_still(9, 2, SIZE, recipe=Recipe("towering", effects=("sun",)))
    assert np.array_equal(plain.mask, lit.mask)
    assert i0["sun_elevation_deg"] != i1["sun_elevation_deg"]
    # backlit is defined by its light: the sun effect leaves it alone
    a, ia = sample_still(9, 2, SIZE, recipe=Recipe("backlit"))
    b, ib = sample_still(9, 2, SIZE, recipe=Recipe("backlit", effects=("sun",)))
    assert np.array_equal(a.image, b.image) and ia["sun_elevation_deg"] == ib["sun_elevation_deg"]


def test_whole_sky_sun_covers_the_sky_by_solid_angle():
    """70 % of suns are uniform in sin(elevation) over [sin(-4°), 1]: the share above 60° is
    0.7 (1 - sin 60°) / (1 + sin 4°) = 0.0877; the other 30 % lie at or below 30°."""
    pose = Pose.from_attitude(np.zeros(3), 0.0, 0.0, 0.0)
    rng = np.random.default_rng(0)
    el = np.array([whole_sky_sun(rng, pose).sun_elevation_deg for _ in range(3000)])
    assert el.min() < -3.0 and el.max() > 85.0
    assert 0.07 < np.mean(el > 60.0) < 0.105


def test_roll_of_180_degrees_turns_the_mask_upside_down():
    """Rolling the camera 180° about its line of sight maps pixel (u, v) to (w - u, h - v)
    (the principal point is (w/2, h/2) and pixel centres are integers), so the rolled mask
    from row/column 1 on is the unrolled mask flipped both ways, less its last row/column."""
    cam = Camera.from_fov(80, 60, 60.0)
    pose = Pose.from_attitude(np.zeros(3), 0.0, 3.0, 20.0, 0.0, 5.0)
    rolled = Pose.from_attitude(np.zeros(3), 0.0, 3.0, 20.0, 0.0, 5.0, gimbal_roll=180.0)
    world = style_world("puffy", np.random.default_rng(2), WorldConfig(), View(cam, pose, 1200.0))
    a = render(world, cam, pose)
    b = render(world, cam, rolled)
    assert 0.05 < a.mask.mean() < 0.95
    flipped = a.alpha[::-1, ::-1][:-1, :-1]
    assert np.allclose(b.alpha[1:, 1:], flipped, atol=2e-3)
    assert (b.mask[1:, 1:] != a.mask[::-1, ::-1][:-1, :-1]).mean() < 0.002


def test_roll_effect_is_drawn_and_masks_stay_exact():
    r, info = sample_still(1, 4, SIZE, recipe=Recipe("cumulus", effects=("roll",)))
    assert 0 < abs(info["gimbal_roll"]) <= 45.0
    assert np.array_equal(r.mask, r.alpha >= CLOUD_ALPHA)


@pytest.mark.parametrize("look", sorted(LOOKS))
def test_looks_never_thin_tau_beyond_the_renderer_bound(look):
    """The renderer skips the background where tau * MIN_TAU_SCALE > 9, so no look may
    make such a pixel transparent; colours are finite and non-negative."""
    rng = np.random.default_rng(0)
    n = 500
    tau = rng.uniform(0.0, 30.0, n)
    nrm = rng.normal(size=(n, 3)).astype(np.float32)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    u = rng.normal(size=(n, 3)).astype(np.float32)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    light = make_lighting(10.0, 40.0)
    for tex in (np.full(n, -9.0, np.float32), rng.normal(size=n).astype(np.float32)):
        a, col = LOOKS[look](tau, nrm, rng.uniform(0, 1, n).astype(np.float32), tex, u, light)
        assert a.shape == (n,) and col.shape == (n, 3)
        assert np.all(a >= -np.expm1(-tau * MIN_TAU_SCALE) - 1e-6)
        assert np.all(np.isfinite(col)) and np.all(col >= 0)
