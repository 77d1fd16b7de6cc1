"""The pipeline's flight-condition state (issue 12): the poses and the wind of a real flight.

A real INS drifts, its clock is offset from the camera's, and nobody knows the wind to 1 m/s.
``FlightConditions`` holds what the pipeline needs to live with that, one run at a time: the
INS pose of every sample frame a track still uses and the poses the sliding-window adjustment
refined (``adjustment``), the latest adjustment's correction (applied to views it has not yet
refined), the online wind filter (``wind_estimate``, ``wind_filter``) and the known clock
offset of clip.yaml's ``nav_accuracy``. ``Pipeline.step`` calls it once per sample frame; every
decision it takes is switched by the ``wind`` and ``adjustment`` sections of the config.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from skysense.formats.clip_types import NavAccuracy
from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose
from skysense.inference.adjustment import adjust_window
from skysense.inference.config import PipelineConfig, WindConfig
from skysense.inference.tracks import Track
from skysense.inference.triangulation import air_mass_poses
from skysense.inference.wind_estimate import measure_wind
from skysense.inference.wind_filter import WindFilter, with_floor

#: (V, N, 2) undistorted observations of a track (the pipeline computes them once per iteration)
Undistort = Callable[[Track], np.ndarray]


def wind_filter(cfg: WindConfig) -> WindFilter | None:
    """The online wind filter of ``wind.estimate`` (None when off); a given ``ned_ms`` (with
    ``remove``) is its prior, otherwise calm air."""
    est = cfg.estimate
    if not est.enabled:
        return None
    return WindFilter.from_config(est, wind_prior(cfg))


def wind_prior(cfg: WindConfig) -> np.ndarray:
    """(3,) the pilot's wind (``ned_ms`` when ``remove`` is on), or calm air."""
    return np.asarray(cfg.ned_ms if cfg.remove else (0.0, 0.0, 0.0), float)


def clock_corrected(pose: Pose, prev: tuple[Pose, float] | None, t: float, d: float) -> Pose:
    """The pose at its image's time when a row's pose is that of image time + ``d`` (s): moved
    back by ``d`` along the motion since the previous row ``prev`` = (pose, t), velocity and
    turn rate to first order. Unchanged for ``d`` = 0 or without an earlier row."""
    if d == 0 or prev is None or not t > prev[1]:
        return pose
    dt = t - prev[1]
    rate = Rotation.from_matrix(pose.R_nc @ prev[0].R_nc.T).as_rotvec() / dt  # NED, rad/s
    R = Rotation.from_rotvec(-rate * d).as_matrix() @ pose.R_nc
    return Pose(R, pose.C - (pose.C - prev[0].C) / dt * d)


class FlightConditions:
    """Poses and wind of one run under flight conditions.

    Args:
        config: the pipeline configuration (its ``wind`` and ``adjustment`` sections).
        camera: the intrinsics (the adjustment and the wind work on undistorted pixels).
        nav_accuracy: clip.yaml's ``nav_accuracy``: the adjustment's prior sigmas unless the
            config sets them, and the known clock offset.
    """

    def __init__(
        self, config: PipelineConfig, camera: Camera, nav_accuracy: NavAccuracy | None = None
    ) -> None:
        self.config = config
        self.camera = camera
        adj, nav = config.adjustment, nav_accuracy or NavAccuracy()
        self.prior_sigmas = (
            adj.position_sigma_m if adj.position_sigma_m is not None else nav.position_m,
            adj.attitude_sigma_deg if adj.attitude_sigma_deg is not None else nav.attitude_deg,
        )
        self.known_time_offset_s = nav.time_offset_s
        #: the INS pose and time of every sample frame a live track still uses, and the
        #: adjusted poses where the sliding-window adjustment refined them
        self.ins: dict[int, tuple[Pose, float]] = {}
        self.adjusted: dict[int, Pose] = {}
        #: the latest adjustment's (dR, dC) of its newest view: R = dR R_ins, C = C_ins + dC
        self.correction: tuple[np.ndarray, np.ndarray] | None = None
        self.wind_filter = wind_filter(config.wind)
        self.wind_prior = wind_prior(config.wind)
        self._prev_row: tuple[Pose, float] | None = None
        self._last_adjust_t = -math.inf
        self._last_wind_t = -math.inf

    # --- poses -----------------------------------------------------------------------------

    def clock_corrected(self, pose: Pose, t: float) -> Pose:
        """Every meta row's pose passes here: the known clock offset applied."""
        prev, self._prev_row = self._prev_row, (pose, t)
        return clock_corrected(pose, prev, t, self.known_time_offset_s)

    def record(self, sample: int, pose: Pose, t: float) -> None:
        """Keep a sample frame's INS pose and time (the adjustment's prior)."""
        self.ins[sample] = (pose, t)

    def corrected(self, ins: Pose) -> Pose:
        """An INS pose with the latest adjustment's correction of its newest view applied."""
        if self.correction is None:
            return ins
        dR, dC = self.correction
        return Pose(dR @ ins.R_nc, ins.C + dC)

    def track_poses(self, tr: Track) -> list[Pose]:
        """The track's view poses: adjusted where the window adjustment refined them, and
        otherwise corrected as the latest adjustment corrected its newest view."""
        return [
            self.adjusted.get(s) or self.corrected(p)
            for s, p in zip(tr.samples, tr.poses, strict=True)
        ]

    def view_poses(self, tr: Track, t_now: float) -> list[Pose]:
        """The track's poses for triangulation, in the air mass's frame when a wind is removed."""
        poses = self.track_poses(tr)
        w = self.wind_ned()
        return poses if w is None else air_mass_poses(poses, tr.times, t_now, w)

    def forget(self, tracks: Sequence[Track], current: int) -> None:
        """Drop the INS and adjusted poses no live track refers to (bounded memory)."""
        used = {s for tr in tracks for s in tr.samples}
        for d in (self.ins, self.adjusted):
            for s in [s for s in d if s not in used and s != current]:
                del d[s]

    # --- the wind --------------------------------------------------------------------------

    def wind_ned(self) -> np.ndarray | None:
        """The wind removed from cloud motion now (NED m/s): estimated, given, or None."""
        wind = self.config.wind
        if self.wind_filter is not None:
            return self.wind_filter.wind_ned
        if wind.remove and any(wind.ned_ms):
            return np.asarray(wind.ned_ms, float)
        return None

    def wind_cross_sigma_ms(self) -> float:
        """Standard deviation (m/s) of the removed wind across the flight path: horizontal and
        perpendicular to the ground velocity of the two latest sample frames (the larger
        horizontal sigma without them). The along-track wind only scales every depth alike,
        so this is the part that spoils the ranges near the focus of expansion. From the
        filter's ``error_cov`` (its covariance widened by the innovations); 0 without an
        estimate (a given wind is taken as exact)."""
        if self.wind_filter is None:
            return 0.0
        P = self.wind_filter.error_cov[:2, :2]
        rows = sorted(self.ins.values(), key=lambda pt: pt[1])[-2:]
        v = rows[-1][0].C[:2] - rows[0][0].C[:2] if len(rows) == 2 else np.zeros(2)
        speed = float(np.linalg.norm(v))
        if speed <= 1e-9:
            return float(np.sqrt(np.max(np.diag(P))))
        c = np.array([-v[1], v[0]]) / speed
        return float(np.sqrt(max(float(c @ P @ c), 0.0)))

    def estimate_wind(
        self, tracks: Sequence[Track], undistort: Undistort, t: float, est: dict[str, float]
    ) -> None:
        """Measure the clouds' common drift from the tracks (at most every ``min_interval_s``),
        filter it, and report the wind removed now into ``est``."""
        cfg = self.config.wind.estimate
        if self.wind_filter is not None and t - self._last_wind_t >= cfg.min_interval_s:
            self._last_wind_t = t
            t0 = time.perf_counter()
            views = []
            for tr in tracks:
                if tr.n_views >= cfg.min_views and tr.n_features:
                    poses = self.track_poses(tr) if cfg.adjusted_poses else tr.poses
                    views.append(
                        (
                            undistort(tr),
                            np.stack([p.R_cn for p in poses]),
                            np.stack([p.C for p in poses]),
                            np.asarray(tr.times, float),
                        )
                    )
            meas = None
            if views:
                meas = measure_wind(
                    views,
                    self.camera.K,
                    t,
                    huber_px=cfg.huber_px,
                    iterations=cfg.iterations,
                    vertical_sigma_ms=cfg.vertical_sigma_ms,
                    min_points=cfg.min_points,
                    min_views=cfg.min_views,
                    along_track_sigma_ms=cfg.along_track_sigma_ms,
                    # the pilot's wind (or calm air) is the held along-track value only: the
                    # filter holds the prior's information
                    prior=(self.wind_prior, None),
                )
            if meas is not None and cfg.floor_sigma_m > 0:
                span = float(np.mean([np.ptp(v[3]) for v in views]))
                meas = with_floor(meas, cfg.floor_sigma_m / max(span, 1e-3))
            self.wind_filter.update(meas, t)
            est["wind_ms"] = (time.perf_counter() - t0) * 1e3
        if self.wind_filter is not None:
            est["wind_sigma_ms"] = float(np.max(self.wind_filter.sigma_ms[:2]))
            est["wind_updates"] = float(self.wind_filter.n_updates)
        w = self.wind_ned()
        if w is not None:
            est["wind_n_ms"], est["wind_e_ms"], est["wind_d_ms"] = (float(v) for v in w)

    # --- the sliding-window adjustment -----------------------------------------------------

    def adjust(
        self,
        tracks: Sequence[Track],
        undistort: Undistort,
        t: float,
        est: dict[str, float],
        seed: int,
    ) -> None:
        """Refine the last ``window`` sample frames' poses and the tracks' points together,
        the INS poses as priors (at most every ``min_interval_s``); report into ``est``."""
        cfg = self.config.adjustment
        if not cfg.enabled or t - self._last_adjust_t < cfg.min_interval_s:
            return
        window = sorted({s for tr in tracks if tr.n_views >= 2 for s in tr.samples})
        window = window[-cfg.window :]
        if len(window) < 2:
            return
        slot = {s: i for i, s in enumerate(window)}
        obs = []
        for tr in tracks:
            idx = [k for k, s in enumerate(tr.samples) if s in slot]
            if len(idx) >= 2 and tr.n_features:
                obs.append((np.array([slot[tr.samples[k]] for k in idx]), undistort(tr)[idx]))
        if not obs:
            return
        ins = [self.ins[s][0] for s in window]
        res = adjust_window(
            np.stack([p.R_nc for p in ins]),
            np.stack([p.C for p in ins]),
            np.array([self.ins[s][1] for s in window]),
            obs,
            self.camera.K,
            position_sigma_m=self.prior_sigmas[0],
            attitude_sigma_deg=self.prior_sigmas[1],
            loss_px=cfg.loss_px,
            wind_ned=self.wind_ned(),
            t_now=t,
            estimate_time_offset=cfg.estimate_time_offset,
            time_offset_sigma_s=cfg.time_offset_sigma_s,
            max_points_per_track=cfg.max_points_per_track,
            max_iterations=cfg.max_iterations,
            rng=np.random.default_rng(seed),
        )
        for s, R, C in zip(window, res.R_nc, res.C, strict=True):
            self.adjusted[s] = Pose(R, C)
        self.correction = (res.R_nc[-1] @ ins[-1].R_nc.T, res.C[-1] - ins[-1].C)
        self._last_adjust_t = t
        est["adjust_ms"] = res.ms
        ratio = res.cost_final / res.cost_initial if res.cost_initial > 0 else math.nan
        est["adjust_cost_ratio"] = ratio
        est["adjust_views"] = float(len(window))
        est["time_offset_s"] = res.time_offset_s if cfg.estimate_time_offset else math.nan
