"""The carried-forward mask (``mask_memory``) on hand-worked masks and motions.

The masks are 60 x 80 (rows x columns) with a 10 x 10 square at rows 30–39, columns 20–29
(100 px); every expected region below is written out from that by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from skysense.core.errors import ConfigError
from skysense.inference.config import FiltersConfig, load_pipeline_config
from skysense.inference.mask_memory import (
    NO_CLOUD,
    HeldMask,
    MaskMemory,
    carry_mask,
    lost_regions,
    motion_homography,
    rotation_homography,
    warp_age,
)

SHAPE = (60, 80)
EYE = np.eye(3)
SHIFT = np.array([5.0, -3.0])  #: x + 5, y − 3 px


def box(r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
    """(60, 80) bool, true on rows r0..r1 and columns c0..c1 (inclusive)."""
    m = np.zeros(SHAPE, bool)
    m[r0 : r1 + 1, c0 : c1 + 1] = True
    return m


SQUARE = box(30, 39, 20, 29)
EMPTY = np.zeros(SHAPE, bool)


def test_a_translation_moves_the_square_by_its_pixels() -> None:
    """H = [[1, 0, 5], [0, 1, -3], [0, 0, 1]] moves x by +5 and y by −3: rows 27–36, columns
    25–34. Nearest-neighbour on integer shifts is exact, and the ages travel unchanged."""
    age = np.where(SQUARE, 1, NO_CLOUD).astype(np.uint8)
    age[30:40, 20:25] = 0  # left half fresh, right half carried once
    H = np.array([[1.0, 0.0, 5.0], [0.0, 1.0, -3.0], [0.0, 0.0, 1.0]])
    out = warp_age(age, H)
    assert np.array_equal(out != NO_CLOUD, box(27, 36, 25, 34))
    assert np.array_equal(out == 0, box(27, 36, 25, 29))
    assert np.array_equal(out == 1, box(27, 36, 30, 34))
    # what enters from outside the old image is no cloud
    far = warp_age(age, np.array([[1.0, 0, 200], [0, 1, 0], [0, 0, 1]]))
    assert (far == NO_CLOUD).all()


def test_a_vanished_mask_is_held_for_hold_frames_then_expires() -> None:
    """hold 2, identity motion, the segmenter sees nothing from frame 1 on: the square is
    carried at age 1, then 2, and is gone at the third empty frame."""
    state = HeldMask.fresh_only(SQUARE)
    ages = []
    for _ in range(3):
        state = carry_mask(state, EMPTY, EYE, hold_frames=2, min_loss=0.3)
        ages.append(sorted(set(state.age[SQUARE].tolist())))
    assert ages == [[1], [2], [NO_CLOUD]]
    assert not state.mask.any()


def test_a_returning_mask_resets_the_hold() -> None:
    """Empty, back, empty, empty: the hold restarts at 1 after the mask came back, so the
    second gap of two frames is bridged whole with hold 2."""
    state = HeldMask.fresh_only(SQUARE)
    seen = []
    for fresh in (EMPTY, SQUARE, EMPTY, EMPTY):
        state = carry_mask(state, fresh, EYE, hold_frames=2, min_loss=0.3)
        seen.append(int(state.age[35, 25]))
    assert seen == [1, 0, 1, 2]
    assert np.array_equal(state.mask, SQUARE)


def test_new_track_region_excludes_the_carried_part() -> None:
    """The new mask keeps the left half (columns 20–24): the region lost 50 % >= 30 %, so the
    right half (columns 25–29, 50 px) is carried; new tracks may start only in the left."""
    left = box(30, 39, 20, 24)
    state = carry_mask(HeldMask.fresh_only(SQUARE), left, EYE, hold_frames=2, min_loss=0.3)
    assert np.array_equal(state.fresh, left)
    assert np.array_equal(state.carried, box(30, 39, 25, 29))
    assert int(state.carried.sum()) == 50
    assert np.array_equal(state.mask, SQUARE)


def test_a_small_loss_is_not_carried() -> None:
    """Columns 20–27 kept: 20 of 100 px lost, 20 % < 30 %: the edge jitter of a well-segmented
    cloud is not carried, the mask stays the fresh one."""
    kept = box(30, 39, 20, 27)
    state = carry_mask(HeldMask.fresh_only(SQUARE), kept, EYE, hold_frames=2, min_loss=0.3)
    assert not state.carried.any()
    assert np.array_equal(state.mask, kept)


def test_each_region_is_judged_on_its_own() -> None:
    """Square A vanishes, square B (rows 5–14, columns 50–59) loses one column (10 %): A is
    carried whole, B's lost column is not."""
    b = box(5, 14, 50, 59)
    b_now = box(5, 14, 50, 58)
    lost = lost_regions(SQUARE | b, b_now, 0.3)
    assert np.array_equal(lost, SQUARE)
    state = carry_mask(HeldMask.fresh_only(SQUARE | b), b_now, EYE, hold_frames=1, min_loss=0.3)
    assert np.array_equal(state.mask, SQUARE | b_now)
    assert np.array_equal(state.fresh, b_now)


def test_hold_zero_is_the_fresh_mask() -> None:
    state = carry_mask(HeldMask.fresh_only(SQUARE), EMPTY, EYE, hold_frames=0, min_loss=0.3)
    assert not state.mask.any()


def test_rotation_homography_of_a_yaw() -> None:
    """fx = fy = 500, principal point (400, 300). The camera looks north (R_nc columns: x east,
    y down, z north), then yaws right by atan(0.1): the northward direction, first at the
    principal point, is now at x = 400 − 500 · 0.1 = 350, y = 300."""
    K = np.array([[500.0, 0, 400], [0, 500, 300], [0, 0, 1]])
    r_gc = np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]])
    a = math.atan(0.1)
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    H = rotation_homography(K, r_gc, rz @ r_gc)
    x = H @ np.array([400.0, 300.0, 1.0])
    assert x[:2] / x[2] == pytest.approx([350.0, 300.0], abs=1e-9)
    assert rotation_homography(K, r_gc, r_gc) == pytest.approx(np.eye(3), abs=1e-12)


def test_motion_homography_recovers_a_shift_and_refuses_too_little() -> None:
    """A 6 x 6 grid of points shifted by (+5, −3) gives H = [[1, 0, 5], [0, 1, −3], [0, 0, 1]];
    7 pairs (fewer than 8) and a mirror image (x → 800 − x, negative determinant) give None."""
    g = np.stack(np.meshgrid(np.arange(6) * 40.0 + 100, np.arange(6) * 30.0 + 100), -1)
    p = g.reshape(-1, 2)
    H = motion_homography(p, p + SHIFT, 2.0, np.random.default_rng(0))
    assert H == pytest.approx(np.array([[1.0, 0, 5], [0, 1, -3], [0, 0, 1]]), abs=1e-6)
    assert motion_homography(p[:7], p[:7] + 5.0, 2.0) is None
    mirror = np.stack([800.0 - p[:, 0], p[:, 1]], axis=1)
    assert motion_homography(p, mirror, 2.0) is None


def _memory(hold: int = 2) -> MaskMemory:
    cfg = FiltersConfig(mask_hold_frames=hold)
    return MaskMemory(cfg, np.array([[500.0, 0, 40], [0, 500, 30], [0, 0, 1]]))


def test_memory_carries_by_the_tracked_motion_or_the_rotation() -> None:
    """The second frame's mask is empty. With 36 tracked pairs moving (+5, −3) the square is
    carried to rows 27–36, columns 25–34; with 3 pairs the rotation fallback (same attitude:
    identity) carries it where it was."""
    g = np.stack(np.meshgrid(np.arange(6) * 2.0 + 20, np.arange(6) * 2.0 + 30), -1).reshape(-1, 2)
    R = np.eye(3)
    mem = _memory()
    assert np.array_equal(mem.update(SQUARE, g[:0], g[:0], R).mask, SQUARE)  # first frame
    held = mem.update(EMPTY, g, g + SHIFT, R)
    assert np.array_equal(held.carried, box(27, 36, 25, 34)) and not held.fresh.any()
    mem = _memory()
    mem.update(SQUARE, g[:0], g[:0], R)
    assert np.array_equal(mem.update(EMPTY, g[:3], g[:3] + 5.0, R).carried, SQUARE)


def test_memory_switched_off_is_the_fresh_mask() -> None:
    mem = _memory(hold=0)
    p = np.zeros((0, 2))
    mem.contour_mask(SQUARE, p, p, np.eye(3))
    assert not mem.contour_mask(EMPTY, p, p, np.eye(3)).any()


def test_config_switch_paper_off_default_on_and_checked() -> None:
    assert load_pipeline_config("paper").filters.mask_hold_frames == 0
    assert load_pipeline_config("default").filters.mask_hold_frames == 2
    assert FiltersConfig().mask_hold_frames == 0  # the dataclass default is the paper
    with pytest.raises(ConfigError, match="mask_hold"):
        FiltersConfig(mask_hold_frames=-1)
    with pytest.raises(ConfigError, match="mask_hold"):
        FiltersConfig(mask_hold_min_loss=0.0)
