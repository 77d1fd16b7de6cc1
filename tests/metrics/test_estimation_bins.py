"""Per-km inside shares and the wind error at 8 km, on hand-made iteration rows."""

from __future__ import annotations

import math

import pytest

from skysense.metrics.estimation import (
    estimation_summary,
    inside_share_by_km,
    wind_error_at,
    wind_error_rms,
)


def _row(d_m: float, inside: int, outside: int, **extra: float) -> dict:
    row = {"dist_nearest_cloud_m": d_m, "inside_cells": inside, "outside_cells": outside}
    row.update({k: 0 for k in ("outlier_1001_2000", "outlier_2001_5000", "outlier_gt_5000")})
    row.update(extra)
    return row


def test_bins_pool_cells_within_each_kilometre() -> None:
    rows = [
        _row(9500, 3, 1),  # bin 9: 3 + 1 inside of 4 + 4 cells
        _row(9100, 1, 3),
        _row(8400, 9, 1),  # bin 8: 9 / 10
        _row(5000, 0, 0),  # bin 5: no occupied cells, left out
        _row(12000, 0, 5),  # beyond 10 km: not binned
    ]
    bins = inside_share_by_km(rows, 10.0)
    assert bins == {9: pytest.approx(0.5), 8: pytest.approx(0.9)}
    summary = estimation_summary(rows, None)
    assert summary["inside_share_worst_bin_lt10km"] == pytest.approx(0.5)
    assert summary["inside_share_by_km"] == {"9": pytest.approx(0.5), "8": pytest.approx(0.9)}


def test_far_outliers_are_also_counted_against_every_occupied_cell() -> None:
    # 2 outside cells, one of them over 1 km away, among 10 occupied: 50 % of the outside
    # cells but 10 % of the occupied ones
    rows = [_row(9000, 4, 1), _row(8000, 4, 1, outlier_2001_5000=1)]
    summary = estimation_summary(rows, None)
    assert summary["outliers_gt1km_share"] == pytest.approx(0.5)
    assert summary["outliers_gt1km_of_occupied"] == pytest.approx(0.1)


def test_wind_error_is_read_on_the_first_frame_inside_8_km() -> None:
    rows = [
        _row(9000, 1, 0, wind_n_ms=0.0, wind_e_ms=0.0, true_wind_n=0.0, true_wind_e=3.0),
        # first frame at <= 8 km: estimate (0, 2) against truth (0, 3) plus a 0.75 north error
        _row(7900, 1, 0, wind_n_ms=0.75, wind_e_ms=2.0, true_wind_n=0.0, true_wind_e=3.0),
        _row(7000, 1, 0, wind_n_ms=0.0, wind_e_ms=3.0, true_wind_n=0.0, true_wind_e=3.0),
    ]
    assert wind_error_at(rows, 8000.0) == pytest.approx(1.25)  # hypot(0.75, 1.0)
    # over 5-11 km: errors 3, 1.25 and 0 -> sqrt((9 + 1.5625 + 0) / 3) = 1.8764
    assert wind_error_rms(rows) == pytest.approx(1.8764, abs=1e-4)
    assert wind_error_rms(rows, 7500.0, 8500.0) == pytest.approx(1.25)
    assert wind_error_rms(rows, 100.0, 200.0) is None


def test_wind_error_is_undefined_without_an_estimate_or_truth() -> None:
    rows = [_row(7000, 1, 0, wind_n_ms=math.nan, wind_e_ms=math.nan, true_wind_n=0.0,
                 true_wind_e=3.0)]
    assert wind_error_at(rows) is None
    assert wind_error_at([_row(7000, 1, 0)]) is None
    assert estimation_summary([], None)["wind_error_at_8km_ms"] is None
