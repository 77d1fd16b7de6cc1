"""The skyphoto style: sky-only views, exact optical-depth masks, the sky and cloud light models."""

from __future__ import annotations

import numpy as np
import pytest

from skysense.geometry import Camera
from skysense.sim import CLOUD_ALPHA, sample_still
from skysense.sim.skyphoto import (
    MASK_TAU,
    MIN_ELEVATION_DEG,
    SkyView,
    cloud_radiance,
    fbm_texture,
    hg_phase,
    perez,
    render_sky_photo,
    sample_view,
    view_rays,
)
from skysense.sim.styles import Recipe


def test_mask_threshold_is_the_optical_depth_where_half_the_light_is_taken():
    # 1 - exp(-ln 2) = 0.5 = CLOUD_ALPHA
    assert MASK_TAU == pytest.approx(np.log(2.0))
    assert 1.0 - np.exp(-MASK_TAU) == pytest.approx(CLOUD_ALPHA)


def test_view_rays_follow_the_axis_and_image_up_is_sky_up():
    cam = Camera.from_fov(40, 30, 60.0)  # pixel (20, 15) is on the optical axis
    rays = view_rays(cam, SkyView(elevation_deg=30.0, azimuth_deg=90.0, roll_deg=0.0))
    # the centre pixel looks east at 30 degrees: (cos 30, 0, sin 30) in east-north-up
    assert rays[15, 20] == pytest.approx([0.8660254, 0.0, 0.5], abs=1e-6)
    # looking east, the image's right is south and its top is higher in the sky
    assert rays[15, 39, 1] < -0.3 and rays[15, 0, 1] > 0.3
    assert rays[0, 20, 2] > rays[15, 20, 2] > rays[29, 20, 2]
    # a roll of 180 degrees turns the picture upside down about the axis
    flipped = view_rays(cam, SkyView(30.0, 90.0, 180.0))
    assert flipped[5, 20] == pytest.approx(rays[25, 20], abs=1e-5)


@pytest.mark.parametrize("hfov", [30.0, 60.0, 90.0])
def test_sampled_views_never_see_the_horizon(hfov):
    cam = Camera.from_fov(64, 48, hfov)
    rng = np.random.default_rng(3)
    lowest = min(
        float(np.degrees(np.arcsin(view_rays(cam, sample_view(rng, cam))[..., 2].min())))
        for _ in range(30)
    )
    assert lowest >= MIN_ELEVATION_DEG - 0.01


def test_fbm_texture_tiles_seamlessly_and_is_normalised():
    tex = fbm_texture(np.random.default_rng(0), 0.6, size=128)
    assert tex.mean() == pytest.approx(0.0, abs=1e-5) and tex.std() == pytest.approx(1.0, abs=1e-4)
    inner = np.abs(np.diff(tex, axis=1)).mean()
    seam = np.abs(tex[:, 0] - tex[:, -1]).mean()  # across the wrap, like any neighbour pair
    assert seam < 2.0 * inner
    rough = fbm_texture(np.random.default_rng(0), 0.8, size=128)
    assert np.abs(np.diff(rough, axis=1)).mean() > inner  # more persistence: rougher


def test_perez_luminance_hand_worked():
    # turbidity 2: a = -1.1056, b = -0.2833, c = 5.2797, d = -2.3359, e = 0.2363
    # zenith, sun at the zenith (gamma 0): (1 + a e^b)(1 + c + e) = 0.16716 * 6.5160 = 1.08922
    assert float(perez(np.array(1.0), np.array(0.0), 2.0)) == pytest.approx(1.08922, rel=1e-4)
    # horizon-ward and 90 degrees from the sun: (1 + a e^(b/0.5))(1 + c e^(d pi/2) + 0)
    ct, g = 0.5, np.pi / 2
    want = (1 - 1.1056 * np.exp(-0.2833 / ct)) * (1 + 5.2797 * np.exp(-2.3359 * g))
    assert float(perez(np.array(ct), np.array(g), 2.0)) == pytest.approx(want, rel=1e-3)


def test_hg_phase_is_normalised_and_forward_peaked():
    mu = np.linspace(-1.0, 1.0, 200001)
    # the mean over the sphere is the mean over cos(angle), uniform on [-1, 1]
    assert np.trapezoid(hg_phase(mu), mu) / 2.0 == pytest.approx(1.0, rel=1e-3)
    assert hg_phase(np.array(1.0)) > 10 * hg_phase(np.array(0.0))
    assert hg_phase(np.array([0.3, -0.9]), g=0.0) == pytest.approx([1.0, 1.0])


def test_cloud_light_thin_is_bright_thick_is_grey_none_is_nothing():
    tau = np.array([0.0, 2.0, 10.0, 60.0], np.float32)
    z = np.zeros_like(tau)
    lum = cloud_radiance(tau, z, np.full_like(tau, -0.5), 1.0, np.zeros(3, np.float32))[:, 1]
    assert lum[0] == 0.0
    assert lum[1] > lum[2] > lum[3] > 0.0  # diffuse transmission falls with depth
    lit = cloud_radiance(tau, z + 1.0, np.full_like(tau, -0.5), 1.0, np.zeros(3, np.float32))
    assert np.all(lit[1:, 1] > lum[1:])  # the sunward side is brighter
    near_sun = cloud_radiance(tau, z, np.full_like(tau, 0.99), 1.0, np.zeros(3, np.float32))
    assert near_sun[1, 1] > 1.5 * lum[1]  # thin cloud by the sun: a silver lining


def test_render_masks_are_the_optical_depth_rule_and_instances_their_regions():
    cam = Camera.from_fov(80, 60, 60.0)
    for i in range(6):
        r, info = render_sky_photo(np.random.default_rng([1, i]), cam)
        assert r.image.shape == (60, 80, 3) and r.image.dtype == np.uint8
        assert np.array_equal(r.mask, r.alpha >= CLOUD_ALPHA)
        assert np.array_equal(r.mask, r.instances > 0)
        assert info["layers"]
    grey, _ = render_sky_photo(np.random.default_rng([1, 0]), cam, channels=1)
    assert grey.image.shape == (60, 80)


def test_skyphoto_stills_record_no_ground_and_take_sensor_effects():
    plain, info = sample_still(2, 5, (96, 72), recipe=Recipe("skyphoto"))
    assert info["ground"] == "none" and info["style"] == "skyphoto"
    noisy, info_n = sample_still(2, 5, (96, 72), recipe=Recipe("skyphoto", effects=("noise",)))
    assert np.array_equal(plain.mask, noisy.mask)
    assert ("noise" in info_n["effects"]) == (not np.array_equal(plain.image, noisy.image))
