"""Sensor effects: hand-worked values, determinism, and masks that never change."""

from __future__ import annotations

import numpy as np
import pytest

from skysense.sim import sample_still
from skysense.sim.dataset import labels_from_instances
from skysense.sim.sensor import (
    SensorParams,
    apply_sensor,
    is_neutral,
    motion_kernel,
    sample_sensor,
)
from skysense.sim.styles import SENSOR_EFFECTS, Recipe


def _flat(value: int, shape=(5, 5, 3)) -> np.ndarray:
    return np.full(shape, value, np.uint8)


def test_exposure_is_a_gain_on_linear_intensity():
    """Gamma 2.2: 100 -> 255 ((100/255)^2.2 * 2)^(1/2.2) = 100 * 2^(1/2.2) = 137.03 -> 137."""
    out = apply_sensor(_flat(100), SensorParams(exposure=2.0))
    assert np.all(out == 137)
    assert np.all(apply_sensor(_flat(250), SensorParams(exposure=2.0)) == 255)  # clipped


def test_white_balance_scales_channels_in_bgr_order():
    """A red gain of 0.5 on grey 200: 200 * 0.5^(1/2.2) = 145.9 -> 146; blue, green stay."""
    out = apply_sensor(_flat(200), SensorParams(wb=(1.0, 1.0, 0.5)))
    assert np.all(out[..., :2] == 200) and np.all(out[..., 2] == 146)
    grey = apply_sensor(_flat(200, (5, 5)), SensorParams(wb=(1.0, 1.0, 0.5)))
    assert grey.shape == (5, 5) and np.all(grey == 200)  # one channel: no white balance


def test_vignette_spares_the_centre_and_darkens_the_corners():
    """5x5: a corner is at r² = (2² + 2²) / (2.5² + 2.5²) = 0.64, so with v = 0.5 the
    intensity falls to 0.68 and 200 becomes 200 * 0.68^(1/2.2) = 167.8 -> 168."""
    out = apply_sensor(_flat(200), SensorParams(vignette=0.5))
    assert np.all(out[2, 2] == 200) and np.all(out[0, 0] == 168) and np.all(out[4, 4] == 168)


def test_blur_keeps_flat_images_flat_and_motion_kernel_is_a_line():
    assert np.all(apply_sensor(_flat(90, (9, 9, 3)), SensorParams(blur_sigma=1.5)) == 90)
    k = motion_kernel(5.0, 0.0)
    assert k.shape == (5, 5) and np.isclose(k.sum(), 1.0)
    assert np.count_nonzero(k) == 5 and np.count_nonzero(k[2]) == 5
    v = motion_kernel(5.0, 90.0)
    assert np.count_nonzero(v[:, 2]) == 5


def test_neutral_params_return_the_input_and_effects_are_deterministic():
    img = np.random.default_rng(0).integers(0, 256, (24, 32, 3), dtype=np.uint8)
    assert apply_sensor(img, SensorParams()) is img and is_neutral(SensorParams(noise_seed=5))
    noisy = SensorParams(shot=0.002, read=0.005, noise_seed=3, jpeg_quality=40)
    a, b = apply_sensor(img, noisy), apply_sensor(img, noisy)
    assert np.array_equal(a, b) and a.shape == img.shape and a.dtype == np.uint8
    assert not np.array_equal(a, img)
    other = apply_sensor(img, SensorParams(shot=0.002, read=0.005, noise_seed=4, jpeg_quality=40))
    assert not np.array_equal(a, other)


def test_sampling_one_effect_never_changes_another():
    p1, on1 = sample_sensor(np.random.default_rng(7), ("noise",))
    p2, on2 = sample_sensor(np.random.default_rng(7), ("noise", "jpeg", "blur"))
    assert set(on1) <= {"noise"} and set(on2) <= {"noise", "jpeg", "blur"}
    assert ("noise" in on1) == ("noise" in on2)
    assert (p1.shot, p1.read, p1.noise_seed) == (p2.shot, p2.read, p2.noise_seed)
    none, applied = sample_sensor(np.random.default_rng(7), ())
    assert is_neutral(none) and applied == ()


def test_each_effect_is_applied_to_about_a_third_of_the_images():
    counts = {e: 0 for e in SENSOR_EFFECTS}
    for i in range(400):
        _, applied = sample_sensor(np.random.default_rng([1, i]), SENSOR_EFFECTS)
        for e in applied:
            counts[e] += 1
    assert all(100 < c < 180 for c in counts.values()), counts  # 0.35 * 400 = 140


@pytest.mark.parametrize("style", ["cumulus", "stratocumulus"])
def test_photometric_effects_never_change_masks_or_labels(style):
    changed = 0
    for i in range(3):
        clean, _ = sample_still(2, i, (96, 72), recipe=Recipe(style))
        rough, info = sample_still(2, i, (96, 72), recipe=Recipe(style, effects=SENSOR_EFFECTS))
        assert np.array_equal(clean.mask, rough.mask)
        assert np.array_equal(clean.instances, rough.instances)
        assert np.array_equal(clean.alpha, rough.alpha)
        pa, ma = labels_from_instances(clean.instances)
        pb, mb = labels_from_instances(rough.instances)
        assert np.array_equal(ma, mb) and len(pa) == len(pb)
        assert all(np.array_equal(x, y) for x, y in zip(pa, pb, strict=True))
        if info["effects"]:
            changed += not np.array_equal(clean.image, rough.image)
    assert changed >= 1
