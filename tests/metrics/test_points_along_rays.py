"""Where points lie along their rays against truth boxes: too near, too far, inside, beside."""

from __future__ import annotations

import numpy as np

from skysense.metrics.estimation import BESIDE, FAR, INSIDE, NEAR, points_along_rays

# two boxes straight ahead (north) of a camera at the origin: 8-9 km and 12-13 km, 1 km wide
LO = np.array([[8000.0, -500.0, -1500.0], [12000.0, -500.0, -1500.0]])
HI = np.array([[9000.0, 500.0, -500.0], [13000.0, 500.0, -500.0]])
C = np.array([0.0, 0.0, -1000.0])


def test_hand_worked_points_straight_ahead_and_beside() -> None:
    pts = np.array([
        [8500.0, 0.0, -1000.0],  # inside the first box
        [7600.0, 0.0, -1000.0],  # 400 m short of its entry at 8000: 5 %
        [9900.0, 0.0, -1000.0],  # past the first box's exit at 9000: 10 % long
        [14300.0, 0.0, -1000.0],  # past both: 10 % beyond the last exit at 13000
        [0.0, 5000.0, -1000.0],  # due east: the ray meets neither box
    ])
    codes, err = points_along_rays(pts, C, LO, HI)
    np.testing.assert_array_equal(codes, [INSIDE, NEAR, FAR, FAR, BESIDE])
    np.testing.assert_allclose(err[:4], [0.0, 0.05, 0.1, 0.1])
    assert np.isnan(err[4])


def test_an_oblique_ray_enters_where_the_slabs_say() -> None:
    # a ray climbing 45° (down -1000 - x at north x) is above the boxes' tops (down -1500)
    # from north 500 m on, long before either box begins: it meets neither
    codes, _ = points_along_rays(np.array([[4000.0, 0.0, -5000.0]]), C, LO, HI)
    assert codes[0] == BESIDE
    # a gentle one (down -1000 - x/40) is at down -1200 at north 8000 and enters there:
    # range to entry 8000 * sqrt(1 + 1/1600); a point at 6000 north on it is 25 % short
    p = np.array([[6000.0, 0.0, -1000.0 - 6000.0 / 40.0]])
    codes, err = points_along_rays(p, C, LO, HI)
    assert codes[0] == NEAR
    np.testing.assert_allclose(err[0], 1.0 - 6000.0 / 8000.0)
