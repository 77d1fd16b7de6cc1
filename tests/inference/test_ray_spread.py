"""The inverse sensor model (inference/ray_spread.py), with hand-worked values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skysense.inference.config import GridConfig
from skysense.inference.grid import OccupancyGrid
from skysense.inference.ray_spread import range_sigma, spread_along_rays


def test_range_sigma_is_the_slide_over_the_cross_speed_capped() -> None:
    speed = np.array([10.0, 2.0, 1.0, np.inf, 0.0])
    # 1 m/s over 10 m/s: 0.1; over 2 m/s: 0.5 -> the cap 0.3; no cross speed: the cap
    assert range_sigma(speed, 1.0, 0.3) == pytest.approx([0.1, 0.3, 0.3, 0.0, 0.3])
    assert not range_sigma(speed, 0.0, 0.3).any()  # off


def test_a_point_becomes_a_gaussian_along_its_ray() -> None:
    # 1000 m north of its camera, sigma 0.15 (150 m), samples every 150 m out to 2 sigma:
    # ranges 700, 850, 1000, 1150, 1300 with weights exp(-k^2 / 2), k = -2..2, over their sum
    # 1 + 2 e^-0.5 + 2 e^-2 = 2.48373
    pts, w = spread_along_rays(np.array([[1000.0, 0.0, -50.0]]), np.array([0.0, 0.0, -50.0]),
                               np.array([0.15]), step_m=150.0)
    assert pts[:, 0] == pytest.approx([700, 850, 1000, 1150, 1300])
    assert pts[:, 1:] == pytest.approx(np.tile([0.0, -50.0], (5, 1)))
    total = 1 + 2 * math.exp(-0.5) + 2 * math.exp(-2)
    assert total == pytest.approx(2.48373, abs=1e-5)
    assert w == pytest.approx(np.array([math.exp(-2), math.exp(-0.5), 1, math.exp(-0.5),
                                        math.exp(-2)]) / total)
    assert w[2] == pytest.approx(0.40262, abs=1e-5)


def test_a_sharp_point_stays_one_sample_of_weight_one() -> None:
    # 2 x 0.02 x 1000 m = 40 m each side, under half the 150 m step: the paper's rule
    p = np.array([[600.0, 800.0, 0.0], [0.0, 3000.0, 0.0]])
    pts, w = spread_along_rays(p, np.zeros(3), np.array([0.02, 0.0]), step_m=150.0)
    assert pts == pytest.approx(p) and w == pytest.approx([1.0, 1.0])


def test_samples_follow_the_ray_and_are_capped_in_number() -> None:
    # 10 km along (0.6, 0.8, 0) at sigma 0.4: 8 km each side would be 53 steps of 150 m; the
    # cap of 41 samples makes it 20 steps of 400 m, from 2 km to 18 km
    p = np.array([[6000.0, 8000.0, 0.0], [300.0, 0.0, 0.0]])
    pts, w = spread_along_rays(p, np.zeros(3), np.array([0.4, 0.0]), step_m=150.0)
    assert len(pts) == 41 + 1
    rng = np.linalg.norm(pts[:41], axis=1)
    assert rng[0] == pytest.approx(2000.0) and rng[-1] == pytest.approx(18000.0)
    assert np.diff(rng) == pytest.approx(np.full(40, 400.0))
    assert pts[:41] / rng[:, None] == pytest.approx(np.tile([0.6, 0.8, 0.0], (41, 1)))
    assert w[:41].sum() == pytest.approx(1.0) and w[41] == 1.0


def test_the_grid_counts_weighted_samples_as_parts_of_a_point() -> None:
    # gain 1, full evidence at 1 point: a cell's probability is its summed weight
    g = OccupancyGrid(GridConfig(cell_m=300.0, full_evidence_points=1, gain=1.0), 3)
    pts = np.array([[100.0, 0, 0], [200.0, 0, 0], [400.0, 0, 0]])
    g.update(pts, weights=np.array([0.3, 0.2, 0.5]))
    order = np.argsort(g.keys[:, 0])
    assert g.keys[order, 0].tolist() == [0, 1]
    assert g.p[order] == pytest.approx([0.5, 0.5])
    # without weights the same points count whole: 2 points in cell 0, 1 in cell 1
    h = OccupancyGrid(GridConfig(cell_m=300.0, full_evidence_points=2, gain=1.0), 3)
    h.update(pts)
    assert h.p[np.argsort(h.keys[:, 0])] == pytest.approx([1.0, 0.5])


def test_a_spread_point_that_many_agree_on_outweighs_a_stray_one() -> None:
    """Twenty points on one cloud at 3.15 km and one stray at 1.65 km, all sigma 0.1 from the
    same camera, 5 points of full evidence, gain 1.

    The cloud's points (sigma 315 m) become 9 samples 157.5 m apart at 2520 ... 3780 m
    (k = -4..4, weights exp(-k^2 / 8) over their sum 4.89803). Cell 10 (3000-3300 m) holds
    k = 0: 20 x 0.20416 / 5 = 0.817; cells 9 and 11 hold k = -2, -1 and 1, 2: 20 x 0.30418 / 5,
    over 1, so 1; cells 8 and 12 hold k = -4, -3 and 3, 4: 20 x 0.09391 / 5 = 0.376. The
    stray (sigma 165 m) becomes 5 samples 165 m apart (exp(-k^2 / 2) over 2.48373): at most
    0.40262 / 5 = 0.081 in a cell, where unspread it would have 1 / 5 = 0.2.
    """
    cfg = GridConfig(cell_m=300.0, full_evidence_points=5, gain=1.0)
    pts = np.vstack([np.tile([3150.0, 150.0, 150.0], (20, 1)), [[1650.0, 150.0, 150.0]]])
    samples, w = spread_along_rays(pts, np.array([0.0, 150.0, 150.0]), np.full(21, 0.1),
                                   step_m=150.0)
    assert len(samples) == 20 * 9 + 5
    g = OccupancyGrid(cfg, 3)
    g.update(samples, weights=w)
    got = dict(zip(g.keys[:, 0].tolist(), g.p.tolist(), strict=True))
    cloud = {k: got[k] for k in range(8, 13)}
    assert cloud == pytest.approx({8: 0.37565, 9: 1.0, 10: 0.81665, 11: 1.0, 12: 0.37565},
                                  abs=1e-5)
    assert g.occupied()[0][:, 0].tolist() == [9, 10, 11]
    stray = np.isin(g.keys[:, 0], [4, 5, 6, 7])
    assert g.p[stray].max() == pytest.approx(0.40262 / 5, abs=1e-5)
    plain = OccupancyGrid(cfg, 3)
    plain.update(pts)
    assert plain.p[plain.keys[:, 0] == 5] == pytest.approx([0.2])


def test_in_cell_weight_is_the_chance_the_range_lies_in_the_cell() -> None:
    from skysense.inference.ray_spread import in_cell_weights

    # sigma 0.1 at 1 km: 100 m, erf(300 / (2 sqrt 2 x 100)) = erf(1.06066) = 0.86639;
    # at 10 km: 1000 m, erf(0.106066) = 0.11924; sigma 0: whole
    pts = np.array([[1000.0, 0.0, 0.0], [0.0, 10000.0, 0.0], [500.0, 0.0, 0.0]])
    w = in_cell_weights(pts, np.zeros(3), np.array([0.1, 0.1, 0.0]), 300.0)
    assert w == pytest.approx([0.86639, 0.11924, 1.0], abs=1e-5)
