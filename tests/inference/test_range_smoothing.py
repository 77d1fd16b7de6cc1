"""Median range of image neighbours: hand-worked cases on a camera at the origin."""

from __future__ import annotations

import numpy as np
import pytest

from skysense.core.errors import ConfigError
from skysense.inference.config import load_pipeline_config
from skysense.inference.range_smoothing import median_range


def _on_rays(ranges: list[float], dirs: np.ndarray) -> np.ndarray:
    return np.asarray(ranges)[:, None] * dirs


def test_each_point_takes_its_neighbours_median_range_along_its_own_ray() -> None:
    # five points 1 px apart, ranges 9, 10, 11, 10.5, 30 km; the 30 km one is another cloud
    # behind (outside the 30 % gate of every other point)
    dirs = np.array([[1.0, 0, 0], [1, 0.01, 0], [1, 0, 0.01], [1, -0.01, 0], [1, 0, -0.01]])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    pts = _on_rays([9000, 10000, 11000, 10500, 30000], dirs)
    px = np.array([[0.0, 0], [1, 0], [2, 0], [3, 0], [4, 0]])
    out = median_range(pts, np.zeros((5, 3)), px, radius_px=10, min_points=3, gate=0.3)
    r = np.linalg.norm(out, axis=1)
    # the first four count each other (9000..11000 lie within 30 % of each): median of
    # {9000, 10000, 11000, 10500} = 10250; the far one counts only itself (1 < 3): unchanged
    assert r[:4] == pytest.approx([10250] * 4)
    assert r[4] == pytest.approx(30000)
    # every point stays on its own ray
    np.testing.assert_allclose(out / r[:, None], dirs, atol=1e-12)


def test_radius_and_min_points_bound_the_neighbourhood() -> None:
    dirs = np.tile([[0.0, 1.0, 0.0]], (4, 1))
    centres = np.array([[100.0, 0, 0]] * 4)  # the camera is not at the origin
    pts = centres + _on_rays([1000, 1100, 1200, 1000], dirs)
    px = np.array([[0.0, 0], [3, 0], [6, 0], [50, 0]])  # the last one is far in the image
    out = median_range(pts, centres, px, radius_px=4, min_points=2, gate=0.5)
    r = np.linalg.norm(out - centres, axis=1)
    # 0 sees {0, 3}: median(1000, 1100) = 1050; 3 sees {0, 3, 6}: 1100; 6 sees {3, 6}: 1150;
    # 50 sees itself only (1 < 2): unchanged
    assert r == pytest.approx([1050, 1100, 1150, 1000])
    # radius 0 turns it off
    np.testing.assert_array_equal(median_range(pts, centres, px, 0, 2, 0.5), pts)


def test_config_refuses_a_negative_radius_or_a_gate_outside_0_1() -> None:
    with pytest.raises(ConfigError, match="range_median_px"):
        load_pipeline_config("default", {"triangulation.range_median_px": -1.0})
    with pytest.raises(ConfigError, match="range_median_gate"):
        load_pipeline_config("default", {"triangulation.range_median_gate": 1.5})

