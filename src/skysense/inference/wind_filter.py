"""The wind over time: a Kalman filter fusing the per-sample-frame measurements (issue 12).

One :func:`~skysense.inference.wind_estimate.measure_wind` call sees only the tracks of the
moment: in straight flight it leaves the along-track wind unobserved, and each measurement is
noisy. The wind changes slowly, so :class:`WindFilter` holds it as a random walk (NED, m/s, with
its 3×3 covariance) and adds up what each measurement adds, gating outliers by their
innovation. :class:`WindEstimateConfig` holds the ``wind.estimate`` knobs of both the
measurement and the filter; :func:`with_floor` widens a measurement's covariance by the errors
its pixel noise does not see before the filter takes it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Annotated

import numpy as np

from skysense.core.checks import Ge, Gt, Interval, check_range, check_shape, checked

if TYPE_CHECKING:  # annotations only: wind_estimate re-exports this module (no import cycle)
    from skysense.inference.wind_estimate import WindMeasurement

#: 99.9 % quantile of χ² with 3 degrees of freedom: the default innovation gate
CHI2_3DOF_999 = 16.27
#: a measurement direction with a larger variance is unobserved ((m/s)²; the square of
#: ``wind_estimate.OBSERVED_MAX_SIGMA_MS``, which cannot be imported here: no import cycle)
_OBSERVED_MAX_VAR = 100.0**2


@dataclass(frozen=True)
@checked("wind.estimate")
class WindEstimateConfig:
    """Estimating the wind from the tracks (the ``wind`` section's estimation knobs).

    Attributes:
        enabled: estimate the wind and remove it before triangulation.
        huber_px: reprojection error (px) beyond which an observation's weight falls as 1/error.
        iterations: reweighted joint solves per measurement.
        vertical_sigma_ms: the pseudo-observation holding the vertical wind near 0 (m/s).
        prior_sigma_ms: the filter's initial standard deviation per axis around the prior
            (the pilot's ``--wind-ned`` guess, or 0), m/s.
        process_sigma_ms_per_sqrt_s: random-walk noise of the wind (gusts), m/s per √s.
        min_points: fewest points with ``min_views`` views for a measurement.
        min_views: fewest views a point needs to count.
        gate_chi2: Mahalanobis² of the innovation beyond which a measurement is rejected
            (16.27 = χ²(3) at 99.9 %).
        along_track_sigma_ms: > 0 holds the wind along the flight path at the prior with this
            standard deviation (m/s), as the vertical is held; None frees it. In straight
            flight it is unobservable (``wind_estimate``'s module notes) and noisy tracks
            otherwise walk it far off; it only scales depths (2 m/s at 250 kt: 1.6 %).
        floor_sigma_m: an apparent cloud displacement (m) over a track that the measurement's
            covariance does not see: it counts pixel noise only, not the attitude errors
            shared by all features of a view (on the flight-like clips it was 10-30x too
            confident). Divided by the tracks' mean time span, it is added in quadrature to
            each axis's standard deviation before the filter takes the measurement: short
            baselines give short tracks and weaker measurements.
        min_interval_s: measure at most this often (s; 0: every sample frame). The wind
            changes slowly; at short baselines and high speed the time is better spent
            elsewhere.
        adjusted_poses: measure with the sliding-window adjustment's poses (True) or the INS
            poses (False). The adjustment, run with the wind of the moment, can explain a
            cloud drift it does not know as a slow yaw of the cameras; the INS poses cannot.
        innovation_samples: > 0 lets the recent innovations, averaged over about this many
            measurements, widen each measurement's covariance and the filter's reported
            error (:class:`WindFilter`, ``error_cov``). 0: off. Successive measurements share
            tracks and the INS attitude walk, so their errors are correlated and scatter far
            beyond their covariance; the filter then follows them and its sigma says nothing.
    """

    enabled: bool = False
    huber_px: Annotated[float, Gt(0)] = 1.0
    iterations: Annotated[int, Interval(ge=1, le=20)] = 3
    vertical_sigma_ms: Annotated[float, Gt(0)] = 0.05
    prior_sigma_ms: Annotated[float, Gt(0)] = 5.0
    process_sigma_ms_per_sqrt_s: Annotated[float, Ge(0)] = 0.05
    min_points: Annotated[int, Interval(ge=2, le=1_000_000)] = 20
    min_views: Annotated[int, Interval(ge=3, le=10_000)] = 3
    gate_chi2: Annotated[float, Gt(0)] = CHI2_3DOF_999
    along_track_sigma_ms: Annotated[float, Gt(0)] | None = None
    floor_sigma_m: Annotated[float, Ge(0)] = 0.0
    min_interval_s: Annotated[float, Ge(0)] = 0.0
    adjusted_poses: bool = False
    innovation_samples: Annotated[float, Ge(0)] = 0.0


def with_floor(measurement: WindMeasurement, floor_sigma_ms: float) -> WindMeasurement:
    """The measurement with ``floor_sigma_ms²`` added to each axis's variance (errors its
    pixel-noise covariance does not see, e.g. the attitude errors shared by a view)."""
    if floor_sigma_ms <= 0:
        return measurement
    return replace(measurement, cov=measurement.cov + np.eye(3) * floor_sigma_ms**2)


class WindFilter:
    """Kalman filter of the wind over time: a random walk measured by :func:`measure_wind`.

    Args:
        prior_wind_ned: (3,) initial wind, NED m/s (the pilot's guess, or 0).
        prior_sigma_ms: initial standard deviation per axis, m/s.
        process_sigma_ms_per_sqrt_s: random-walk noise, m/s per √s (gusts).
        gate_chi2: measurements whose squared Mahalanobis innovation exceeds this are rejected.
        t0: time of the prior, s; None takes the first update's time.
        innovation_samples: n > 0 adapts to the innovations ``y`` (measurement − state)
            of the horizontal wind (the vertical is a held pseudo-observation), each averaged
            exponentially with weight ``1 / n`` per measurement, before the scaling and the
            gate. (1) ``innovation_scale``, the squared Mahalanobis innovation per observed
            horizontal direction (``2 − n_unobserved``), from 1: a consistent filter averages
            1; above it, the measurement's covariance is scaled by it, so measurements that
            scatter beyond their covariance weigh less. (2) the excess of ``y yᵀ`` over its
            predicted covariance ``P + R`` in the directions the measurement observes, from 0:
            its positive part is added to ``P`` in :attr:`error_cov`, what the state may be
            off by (innovation-based covariance matching: R. K. Mehra, "Approaches to
            adaptive filtering", IEEE Trans. Automatic Control 17(5), 1972). Random-walk
            filters keep ``P`` near ``√(Q R)`` whatever the measurements do, so ``P`` alone
            stays small while biased measurements pull the state away. 0: off.
    """

    def __init__(
        self,
        prior_wind_ned: np.ndarray | Sequence[float] = (0.0, 0.0, 0.0),
        prior_sigma_ms: float = 5.0,
        process_sigma_ms_per_sqrt_s: float = 0.05,
        gate_chi2: float = CHI2_3DOF_999,
        t0: float | None = None,
        innovation_samples: float = 0.0,
    ) -> None:
        self._x = check_shape(np.array(prior_wind_ned, np.float64), [3], "prior_wind_ned")
        self._P = (
            np.eye(3) * check_range(prior_sigma_ms, "prior_sigma_ms", low=0, low_open=True) ** 2
        )
        self._q = check_range(process_sigma_ms_per_sqrt_s, "process_sigma_ms_per_sqrt_s", low=0)
        self._gate = check_range(gate_chi2, "gate_chi2", low=0, low_open=True)
        self._t = t0
        self._innov_n = check_range(innovation_samples, "innovation_samples", low=0)
        #: the running average of the squared innovation per observed direction (1 at start)
        self.innovation_scale = 1.0
        #: (2, 2) the running average of ``y yᵀ − (P + R)``, horizontal, observed directions
        self._excess = np.zeros((2, 2))
        self.n_updates = 0
        self.n_rejected = 0

    @classmethod
    def from_config(
        cls, config: WindEstimateConfig, prior_wind_ned: Sequence[float] = (0.0, 0.0, 0.0)
    ) -> WindFilter:
        """A filter with the configuration's prior sigma, process noise and gate."""
        return cls(
            prior_wind_ned,
            config.prior_sigma_ms,
            config.process_sigma_ms_per_sqrt_s,
            config.gate_chi2,
            innovation_samples=config.innovation_samples,
        )

    @property
    def wind_ned(self) -> np.ndarray:
        """(3,) current wind estimate, NED m/s (a copy)."""
        return self._x.copy()

    @property
    def cov(self) -> np.ndarray:
        """(3, 3) its covariance, (m/s)² (a copy)."""
        return self._P.copy()

    @property
    def sigma_ms(self) -> np.ndarray:
        """(3,) standard deviation per NED axis, m/s."""
        return np.sqrt(np.diag(self._P))

    @property
    def error_cov(self) -> np.ndarray:
        """(3, 3) what the state may be off by, (m/s)²: ``P`` plus the positive part of the
        innovations' excess over their predicted covariance (``innovation_samples``; equal
        to :attr:`cov` when that is off)."""
        lam, vec = np.linalg.eigh(0.5 * (self._excess + self._excess.T))
        out = self._P.copy()
        out[:2, :2] += (vec * np.maximum(lam, 0.0)) @ vec.T
        return out

    def predict(self, t: float) -> None:
        """Advance to time t: the covariance grows by ``q² Δt`` per axis (never backwards)."""
        if self._t is not None and t > self._t:
            self._P = self._P + np.eye(3) * self._q**2 * (t - self._t)
        self._t = t if self._t is None else max(self._t, t)

    def update(self, measurement: WindMeasurement | None, t: float) -> bool:
        """Fuse one measurement taken at time t; True when it passed the gate.

        A None measurement only advances the time. A rejected one increments ``n_rejected``.
        """
        self.predict(t)
        if measurement is None:
            return False
        y = np.asarray(measurement.wind_ned, float) - self._x
        r = np.asarray(measurement.cov, float)
        s = self._P + r
        d2 = float(y @ np.linalg.solve(s, y))
        if self._innov_n > 0:
            alpha = min(1.0, 1.0 / self._innov_n)
            yh, sh = y[:2], s[:2, :2]
            dof = max(2 - int(measurement.n_unobserved), 1)
            self.innovation_scale += alpha * (
                float(yh @ np.linalg.solve(sh, yh)) / dof - self.innovation_scale
            )
            lam, vec = np.linalg.eigh(r[:2, :2])
            seen = vec[:, lam < _OBSERVED_MAX_VAR]  # the directions the measurement observes
            proj = seen @ seen.T
            self._excess += alpha * (proj @ (np.outer(yh, yh) - sh) @ proj - self._excess)
            r = r * max(1.0, self.innovation_scale)
            s = self._P + r
            d2 = float(y @ np.linalg.solve(s, y))
        if d2 > self._gate:
            self.n_rejected += 1
            return False
        gain = np.linalg.solve(s, self._P).T  # P S⁻¹ (S and P symmetric)
        i_k = np.eye(3) - gain
        # Joseph form keeps P symmetric positive definite whatever the rounding.
        self._P = i_k @ self._P @ i_k.T + gain @ r @ gain.T
        self._P = 0.5 * (self._P + self._P.T)
        self._x = self._x + gain @ y
        self.n_updates += 1
        return True
