"""The per-frame cloud position estimation pipeline (paper section 2.3; DESIGN.md "The estimation
pipeline").

``Pipeline.step(image, meta)`` takes one frame and its meta.csv row, as a clip reader, a live
camera or a ROS 2 node delivers them, and returns an ``Update``: counts per stage, this
iteration's points, the grids and timings. It composes the pure stage functions of
``features``, ``tracks``, ``filters`` (the contour filter's mask from ``mask_memory``),
``triangulation``, ``plausibility`` and ``grid``, and does no I/O and no plotting. Between
sample frames a step only computes the pose; callers may ask ``wants_frame(meta)`` first and
skip decoding images the pipeline will not look at.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from skysense.core.errors import DataError
from skysense.formats.clip_types import NavAccuracy
from skysense.geometry.camera import Camera
from skysense.geometry.geodesy import GeoOrigin
from skysense.geometry.pose import POSE_COLUMNS, Pose
from skysense.inference.adjustment import adjust_window
from skysense.inference.config import PipelineConfig, WindConfig
from skysense.inference.features import detect_features, to_gray
from skysense.inference.filters import cluster_filter, contour_filter, homography_filter
from skysense.inference.grid import OccupancyGrid, grid2d_states
from skysense.inference.mask_memory import MaskMemory
from skysense.inference.plausibility import check_points
from skysense.inference.result import Segmentation
from skysense.inference.tracks import Track, duplicate_mask, lk_follow, prune_tracks, stack_last
from skysense.inference.triangulation import (
    air_mass_poses,
    refine_points,
    triangulate_dlt,
    triangulation_angles,
    view_matrices,
)
from skysense.inference.visibility import heading, visible_2d, visible_3d
from skysense.inference.wind_estimate import WindFilter, measure_wind, with_floor

#: the counters of one iteration, named as iterations.csv names them (DESIGN.md "Runs").
COUNT_KEYS = (
    "features_detected",
    "features_tracked",
    "features",
    "segmented_px",
    "lost_untrackable",
    "lost_contour",
    "held_mask_px",
    "kept_by_mask_hold",
    "lost_duplicate",
    "lost_ransac",
    "lost_reprojection",
    "lost_implausible",
    "held_angle",
    "lost_cluster",
    "points_triangulated",
    "tracks",
)
#: the flight-condition estimates of one iteration (NaN where the part is off).
ESTIMATE_KEYS = (
    "wind_n_ms",
    "wind_e_ms",
    "wind_d_ms",
    "wind_sigma_ms",
    "wind_updates",
    "wind_ms",
    "adjust_ms",
    "adjust_cost_ratio",
    "adjust_views",
    "time_offset_s",
)


@dataclass
class Update:
    """What one ``Pipeline.step`` produced.

    Attributes:
        frame: the meta row's frame number.
        t: its timestamp, seconds.
        is_sample: whether the frame was a sample frame (only then are counts and grids new).
        skipped: the frame could not be used (``skip_reason``: ``metadata`` or ``frame``).
        sample_index: running number of the sample frame (−1 if none).
        pose: the camera pose, or None when the metadata were unusable.
        baseline_m: camera travel since the previous sample frame (0 for the first).
        counts: ``COUNT_KEYS`` → int.
        estimates: ``ESTIMATE_KEYS`` → float: the wind removed (given or estimated) and the
            sliding-window adjustment's figures.
        points: (N, 3) NED points that entered the grids this iteration.
        grid2d, grid3d: the live grids (not copies).
        mask: the HxW bool cloud mask of a sample frame (the segmenter's or the given one).
        segment_ms, iteration_ms: timings of the sample frame.
    """

    frame: int
    t: float
    is_sample: bool = False
    skipped: bool = False
    skip_reason: str = ""
    sample_index: int = -1
    pose: Pose | None = None
    baseline_m: float = 0.0
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COUNT_KEYS, 0))
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    grid2d: OccupancyGrid | None = None
    grid3d: OccupancyGrid | None = None
    mask: np.ndarray | None = None
    segment_ms: float = 0.0
    iteration_ms: float = 0.0
    estimates: dict[str, float] = field(
        default_factory=lambda: dict.fromkeys(ESTIMATE_KEYS, math.nan)
    )

    @property
    def density(self) -> float:
        """Features per segmented pixel (the paper's figure 8)."""
        px = self.counts["segmented_px"]
        return self.counts["features"] / px if px else 0.0


def wind_filter(cfg: WindConfig) -> WindFilter | None:
    """The online wind filter of ``wind.estimate`` (None when off); a given ``ned_ms`` (with
    ``remove``) is its prior, otherwise calm air."""
    est = cfg.estimate
    if not est.enabled:
        return None
    prior = np.asarray(cfg.ned_ms if cfg.remove else (0.0, 0.0, 0.0), float)
    return WindFilter.from_config(est, prior)


class Pipeline:
    """Monocular cloud position estimation, one frame at a time.

    Args:
        config: the pipeline configuration (``load_pipeline_config``).
        segmenter: a callable image → ``Segmentation`` (e.g. ``skysense.inference.Segmenter``);
            may be None when every ``step`` passes its own ``mask``.
        camera: the intrinsics of the frames.
        origin: the local NED frame's origin (clip.yaml ``origin``).
        lever_arm: the camera centre from the INS point, body frame, metres.
        rng: seeds RANSAC so runs repeat.
        nav_accuracy: clip.yaml's ``nav_accuracy``: the metadata poses' stated 1-sigma (the
            adjustment's prior weights unless its config sets them) and the known clock offset.
    """

    def __init__(
        self,
        config: PipelineConfig,
        segmenter: Callable[[np.ndarray], Segmentation] | None,
        camera: Camera,
        origin: GeoOrigin | None = None,
        lever_arm: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
        nav_accuracy: NavAccuracy | None = None,
    ) -> None:
        self.config = config
        self.segmenter = segmenter
        self.camera = camera
        self.origin = origin if origin is not None else GeoOrigin(0.0, 0.0, 0.0)
        self.lever_arm = None if lever_arm is None else np.asarray(lever_arm, float)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.grid2d = OccupancyGrid(config.grid, 2)
        self.grid3d = OccupancyGrid(config.grid, 3)
        self.tracks: list[Track] = []
        self._prev_gray: np.ndarray | None = None
        self._last_sample_c: np.ndarray | None = None
        self._reference: Pose | None = None
        self._n_samples = 0
        self._next_track_id = 0
        self._pose_cache: tuple[tuple[float, float], Pose | None] | None = None
        self.mask_memory = MaskMemory(config.filters, camera.K)
        adj, nav = config.adjustment, nav_accuracy or NavAccuracy()
        self.prior_sigmas = (
            adj.position_sigma_m if adj.position_sigma_m is not None else nav.position_m,
            adj.attitude_sigma_deg if adj.attitude_sigma_deg is not None else nav.attitude_deg,
        )
        self.known_time_offset_s = nav.time_offset_s
        self._prev_row: tuple[Pose, float] | None = None
        #: the INS pose and time of every sample frame a live track still uses, and the
        #: adjusted poses where the sliding-window adjustment refined them
        self._ins: dict[int, tuple[Pose, float]] = {}
        self._adjusted: dict[int, Pose] = {}
        self._correction: tuple[np.ndarray, np.ndarray] | None = None
        self._last_adjust_t = -math.inf
        self._last_wind_t = -math.inf
        self._undistort_cache: dict[int, tuple[tuple, np.ndarray]] = {}
        self.wind_filter = wind_filter(config.wind)
        self.wind_prior = np.asarray(
            config.wind.ned_ms if config.wind.remove else (0.0, 0.0, 0.0), float
        )
        self.time_offset_s = 0.0

    # --- pose and sampling -------------------------------------------------------------

    def pose_of(self, meta: Mapping[str, float]) -> Pose | None:
        """The camera pose of a meta row, or None when a pose field is missing or not finite."""
        key = (float(meta.get("frame", -1)), float(meta.get("t", math.nan)))
        if self._pose_cache is not None and self._pose_cache[0] == key:
            return self._pose_cache[1]
        pose = None
        vals = [meta.get(c) for c in POSE_COLUMNS]
        if all(v is not None and math.isfinite(float(v)) for v in vals):
            pose = Pose.from_meta(meta, self.origin, self.lever_arm)
        self._pose_cache = (key, pose)
        return pose

    def wants_frame(self, meta: Mapping[str, float]) -> bool:
        """Whether ``step`` will use the image of this row (it is due as a sample frame)."""
        pose = self.pose_of(meta)
        if pose is None:
            return False
        if self._last_sample_c is None:
            return True
        return (
            float(np.linalg.norm(pose.C - self._last_sample_c)) >= self.config.sampling.baseline_m
        )

    # --- the step ------------------------------------------------------------------------

    def step(
        self, image: np.ndarray | None, meta: Mapping[str, float], mask: np.ndarray | None = None
    ) -> Update:
        """Feed one frame and its metadata.

        Args:
            image: HxW or HxWxC uint8 frame; None when it could not be read (the frame is then
                skipped if it was due as a sample frame).
            meta: the frame's meta.csv row (``frame``, ``t``, ``lat`` … ``gimbal_roll``).
            mask: optional HxW bool cloud mask used instead of the segmenter (``--mask-source
                truth``).

        Returns:
            The Update; ``is_sample`` is false between sample frames.
        """
        t_start = time.perf_counter()
        up = Update(
            frame=int(meta.get("frame", -1)),
            t=float(meta.get("t", math.nan)),
            grid2d=self.grid2d,
            grid3d=self.grid3d,
        )
        pose = self.pose_of(meta)
        if pose is None or not math.isfinite(up.t):
            up.skipped, up.skip_reason = True, "metadata"
            return up
        pose = self._clock_corrected(pose, up.t)
        up.pose = pose
        if not self.wants_frame(meta):
            return up
        if image is None:
            up.skipped, up.skip_reason = True, "frame"
            return up
        gray = to_gray(image)
        t_seg = time.perf_counter()
        if mask is None:
            if self.segmenter is None:
                raise DataError("no segmenter and no mask given to Pipeline.step")
            mask = self.segmenter(image).cloud_mask
        mask = np.asarray(mask, bool)
        if mask.shape != gray.shape:
            raise DataError(f"cloud mask {mask.shape} does not match the frame {gray.shape}")
        up.segment_ms = (time.perf_counter() - t_seg) * 1e3
        up.is_sample, up.sample_index, up.mask = True, self._n_samples, mask
        if self._last_sample_c is not None:
            up.baseline_m = float(np.linalg.norm(pose.C - self._last_sample_c))
        if self._reference is None:
            self._reference = pose
        self._ins[self._n_samples] = (pose, up.t)
        c = up.counts
        c["segmented_px"] = int(mask.sum())
        tracked = self._follow(gray, mask, pose, up.t, c)
        self._start_track(gray, mask, pose, up.t, tracked, c)
        self._adjust(up.t, up.estimates)
        self._estimate_wind(up.t, up.estimates)
        up.points = self._triangulate(pose, up.t, c)
        self._update_grids(up.points, pose)
        self.tracks = prune_tracks(self.tracks, self.config.tracking)
        while len(self.tracks) > self.config.tracking.max_tracks:
            self.tracks.pop(0)
        self._forget_unused_views()
        live = {tr.track_id for tr in self.tracks}
        self._undistort_cache = {k: v for k, v in self._undistort_cache.items() if k in live}
        c["tracks"] = len(self.tracks)
        c["features"] = c["features_detected"] + c["features_tracked"]
        self._prev_gray, self._last_sample_c = gray, pose.C.copy()
        self._n_samples += 1
        up.iteration_ms = (time.perf_counter() - t_start) * 1e3
        return up

    def _follow(
        self, gray: np.ndarray, mask: np.ndarray, pose: Pose, t: float, c: dict[str, int]
    ) -> np.ndarray:
        """Stage 3b–4: follow the tracks into this sample frame and apply the 2D filters."""
        cfg = self.config
        live = [tr for tr in self.tracks if tr.n_features > 0 and self._prev_gray is not None]
        prev, owner = stack_last(live)  # empty without tracks: the mask memory sees every frame
        new, ok = lk_follow(self._prev_gray if live else gray, gray, prev, cfg.tracking)
        c["lost_untrackable"] += int((~ok).sum())
        if cfg.filters.contour:
            held = self.mask_memory.contour_mask(
                mask, prev[ok], new[ok], pose.R_nc, self._n_samples
            )
            inside = contour_filter(new, held)
            c["lost_contour"] += int((ok & ~inside).sum())
            c["held_mask_px"] = int(np.count_nonzero(held & ~mask))
            c["kept_by_mask_hold"] += int((ok & inside & ~contour_filter(new, mask)).sum())
            ok &= inside
        if cfg.filters.merge_duplicates_px > 0 and ok.any():
            idx = np.flatnonzero(ok)
            dup = duplicate_mask(new[idx], owner[idx], cfg.filters.merge_duplicates_px)
            c["lost_duplicate"] += int(dup.sum())
            ok[idx[dup]] = False
        if cfg.filters.ransac and ok.sum() >= 4:
            idx = np.flatnonzero(ok)
            keep = homography_filter(
                self.camera.undistort_pixels(prev[idx]),
                self.camera.undistort_pixels(new[idx]),
                cfg.filters.ransac_px,
                self.rng,
            )
            c["lost_ransac"] += int((~keep).sum())
            ok[idx[~keep]] = False
        start = 0
        for tr in live:
            sl = slice(start, start + tr.n_features)
            start += tr.n_features
            k = ok[sl]
            tr.keep(k)
            if tr.n_features:
                tr.add_view(self._n_samples, pose, t, new[sl][k])
        c["features_tracked"] += int(ok.sum())
        return new[ok]

    def _start_track(
        self,
        gray: np.ndarray,
        mask: np.ndarray,
        pose: Pose,
        t: float,
        tracked: np.ndarray,
        c: dict[str, int],
    ) -> None:
        """Stage 3a: a new track from the detector ensemble inside the mask."""
        det = detect_features(gray, mask, self.config.features)
        px = self.config.filters.merge_duplicates_px
        if px > 0 and len(det) and len(tracked):
            from scipy.spatial import cKDTree  # scipy comes with scikit-learn

            d, _ = cKDTree(tracked).query(det, k=1)
            fresh = d > px
            c["lost_duplicate"] += int((~fresh).sum())
            det = det[fresh]
        c["features_detected"] += len(det)
        if len(det):
            self.tracks.append(Track.start(self._next_track_id, self._n_samples, pose, t, det))
            self._next_track_id += 1

    # --- flight conditions: the wind and the poses ---------------------------------------

    def _clock_corrected(self, pose: Pose, t: float) -> Pose:
        """The pose at the image's time when clip.yaml's ``nav_accuracy.time_offset_s`` states a
        known clock offset δ: a row's pose is that of its image's time + δ, so it is moved back
        by δ along the motion since the previous row (velocity and turn rate, first order)."""
        prev, self._prev_row = self._prev_row, (pose, t)
        d = self.known_time_offset_s
        if d == 0 or prev is None or not t > prev[1]:
            return pose
        dt = t - prev[1]
        rate = Rotation.from_matrix(pose.R_nc @ prev[0].R_nc.T).as_rotvec() / dt  # NED, rad/s
        R = Rotation.from_rotvec(-rate * d).as_matrix() @ pose.R_nc
        return Pose(R, pose.C - (pose.C - prev[0].C) / dt * d)

    def wind_ned(self) -> np.ndarray | None:
        """The wind removed from cloud motion now (NED m/s): estimated, given, or None."""
        wind = self.config.wind
        if self.wind_filter is not None:
            return self.wind_filter.wind_ned
        if wind.remove and any(wind.ned_ms):
            return np.asarray(wind.ned_ms, float)
        return None

    def _track_poses(self, tr: Track) -> list[Pose]:
        """The track's view poses: adjusted where the window adjustment refined them, and
        otherwise corrected as the latest adjustment corrected its newest view."""
        return [self._adjusted.get(s) or self._corrected(p) for s, p in
                zip(tr.samples, tr.poses, strict=True)]

    def _corrected(self, ins: Pose) -> Pose:
        """An INS pose with the latest adjustment's correction of its newest view applied."""
        if self._correction is None:
            return ins
        dR, dC = self._correction
        return Pose(dR @ ins.R_nc, ins.C + dC)

    def _view_poses(self, tr: Track, t_now: float) -> list[Pose]:
        """The track's poses, moved into the air mass's frame when a wind is removed."""
        poses = self._track_poses(tr)
        w = self.wind_ned()
        if w is None:
            return poses
        return air_mass_poses(poses, tr.times, t_now, w)

    def _undistorted(self, tr: Track) -> np.ndarray:
        """(V, N, 2) undistorted observations of a track, computed once per shape of its obs
        (the adjustment, the wind and the triangulation of one iteration all need them)."""
        key = (tr.track_id, tr.obs.shape)
        hit = self._undistort_cache.get(tr.track_id)
        if hit is not None and hit[0] == key:
            return hit[1]
        v, n = tr.obs.shape[:2]
        und = self.camera.undistort_pixels(tr.obs.reshape(-1, 2)).reshape(v, n, 2)
        self._undistort_cache[tr.track_id] = (key, und)
        return und

    def _estimate_wind(self, t: float, est: dict[str, float]) -> None:
        """Stage 5a (issue 12): measure the clouds' common drift from the tracks, filter it."""
        cfg = self.config.wind.estimate
        if self.wind_filter is not None and t - self._last_wind_t >= cfg.min_interval_s:
            self._last_wind_t = t
            t0 = time.perf_counter()
            views = []
            for tr in self.tracks:
                if tr.n_views >= cfg.min_views and tr.n_features:
                    poses = self._track_poses(tr) if cfg.adjusted_poses else tr.poses
                    views.append(
                        (
                            self._undistorted(tr),
                            np.stack([p.R_cn for p in poses]),
                            np.stack([p.C for p in poses]),
                            np.asarray(tr.times, float),
                        )
                    )
            meas = (
                measure_wind(
                    views,
                    self.camera.K,
                    t,
                    huber_px=cfg.huber_px,
                    iterations=cfg.iterations,
                    vertical_sigma_ms=cfg.vertical_sigma_ms,
                    min_points=cfg.min_points,
                    min_views=cfg.min_views,
                    along_track_sigma_ms=cfg.along_track_sigma_ms,
                    # the pilot's prior (or calm air) holds the along-track direction; it
                    # adds no information elsewhere (the filter holds its own)
                    prior=(self.wind_prior, np.eye(3) * 1e8),
                )
                if views
                else None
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

    def _adjust(self, t: float, est: dict[str, float]) -> None:
        """Stage 5b (issue 12): refine the window's poses and points together, INS as priors."""
        cfg = self.config.adjustment
        if not cfg.enabled or t - self._last_adjust_t < cfg.min_interval_s:
            return
        window = sorted({s for tr in self.tracks if tr.n_views >= 2 for s in tr.samples})
        window = window[-cfg.window :]
        if len(window) < 2:
            return
        slot = {s: i for i, s in enumerate(window)}
        tracks = []
        for tr in self.tracks:
            idx = [k for k, s in enumerate(tr.samples) if s in slot]
            if len(idx) >= 2 and tr.n_features:
                und = self._undistorted(tr)[idx]
                tracks.append((np.array([slot[tr.samples[k]] for k in idx]), und))
        if not tracks:
            return
        ins = [self._ins[s][0] for s in window]
        times = np.array([self._ins[s][1] for s in window])
        w = self.wind_ned()
        res = adjust_window(
            np.stack([p.R_nc for p in ins]),
            np.stack([p.C for p in ins]),
            times,
            tracks,
            self.camera.K,
            position_sigma_m=self.prior_sigmas[0],
            attitude_sigma_deg=self.prior_sigmas[1],
            loss_px=cfg.loss_px,
            wind_ned=w,
            t_now=t,
            estimate_time_offset=cfg.estimate_time_offset,
            time_offset_sigma_s=cfg.time_offset_sigma_s,
            max_points_per_track=cfg.max_points_per_track,
            max_iterations=cfg.max_iterations,
            rng=np.random.default_rng(self._n_samples),
        )
        for s, R, C in zip(window, res.R_nc, res.C, strict=True):
            self._adjusted[s] = Pose(R, C)
        newest = ins[-1]
        self._correction = (res.R_nc[-1] @ newest.R_nc.T, res.C[-1] - newest.C)
        self._last_adjust_t = t
        self.time_offset_s = res.time_offset_s
        est["adjust_ms"] = res.ms
        est["adjust_cost_ratio"] = (
            res.cost_final / res.cost_initial if res.cost_initial > 0 else math.nan
        )
        est["adjust_views"] = float(len(window))
        est["time_offset_s"] = res.time_offset_s if cfg.estimate_time_offset else math.nan

    def _forget_unused_views(self) -> None:
        """Drop the INS and adjusted poses no live track refers to (bounded memory)."""
        used = {s for tr in self.tracks for s in tr.samples}
        for d in (self._ins, self._adjusted):
            for s in [s for s in d if s not in used and s != self._n_samples]:
                del d[s]

    def _triangulate(self, pose: Pose, t: float, c: dict[str, int]) -> np.ndarray:
        """Stages 5–7: triangulate every track, test plausibility, cluster; returns NED points."""
        cfg = self.config
        ref = None if cfg.triangulation.absolute_poses else self._reference
        out_pts, out_src = [], []
        keeps: dict[int, np.ndarray] = {}
        for ti, tr in enumerate(self.tracks):
            if tr.n_views < 2 or tr.n_features == 0:
                continue
            poses = self._view_poses(tr, t)
            und = self._undistorted(tr)
            P, rot, off = view_matrices(poses, self.camera, ref)
            X = triangulate_dlt(P, und)
            if cfg.triangulation.refine:
                X = refine_points(P, und, X, cfg.triangulation.refine_iterations)
            X_ned = X @ rot.T + off
            res = check_points(P, und, X, X_ned, poses[-1], self.camera, cfg.plausibility)
            c["lost_reprojection"] += int(res.bad_reprojection.sum())
            c["lost_implausible"] += int(res.implausible.sum())
            keep = res.keep
            emit = keep.copy()
            if cfg.triangulation.min_angle_deg > 0 and keep.any():
                ang = triangulation_angles(
                    np.stack([p.C for p in poses]), np.where(keep[:, None], X_ned, 0.0)
                )
                held = keep & (ang < cfg.triangulation.min_angle_deg)
                c["held_angle"] += int(held.sum())
                emit &= ~held
            keeps[ti] = keep
            idx = np.flatnonzero(emit)
            out_pts.append(X_ned[idx])
            out_src.append(np.stack([np.full(len(idx), ti), idx], axis=1))
        pts = np.concatenate(out_pts) if out_pts else np.zeros((0, 3))
        src = np.concatenate(out_src) if out_src else np.zeros((0, 2), np.int64)
        if cfg.cluster.enabled and len(pts):
            ck = cluster_filter(pts, cfg.cluster.eps_m, cfg.cluster.min_samples)
            c["lost_cluster"] += int((~ck).sum())
            for ti, fi in src[~ck]:
                keeps[int(ti)][int(fi)] = False
            pts = pts[ck]
        for ti, keep in keeps.items():
            self.tracks[ti].keep(keep)
        c["points_triangulated"] = len(pts)
        return pts

    def _update_grids(self, points: np.ndarray, pose: Pose) -> None:
        """Stage 8: both grids, decaying everywhere or only where the camera could see."""
        g = self.config.grid
        d3 = d2 = None
        if g.decay_visible_only:
            rng = self.config.plausibility.max_range_m
            d3 = lambda cen: visible_3d(cen, pose, self.camera, rng)  # noqa: E731
            d2 = lambda cen: visible_2d(cen, pose, self.camera, rng)  # noqa: E731
        self.grid3d.update(points, d3, pose.C[:2])
        self.grid2d.update(points[:, :2], d2, pose.C[:2])

    # --- display ------------------------------------------------------------------------

    def radar(self, pose: Pose, half_extent_m: float = 20000.0) -> dict[str, np.ndarray]:
        """The 2D grid around the aircraft as the paper's figure 3a shows it.

        Returns:
            ``p2d`` (S, S) probabilities and ``state2d`` (S, S) codes (grid.UNKNOWN, FREE,
            OCCLUDED, OCCUPIED) with rows north and columns east, ``k0`` the [0, 0] cell's key,
            ``aircraft_ne`` and ``heading_rad``.
        """
        g = self.config.grid
        prob, k0 = self.grid2d.dense_window(pose.C[:2], half_extent_m)
        state = grid2d_states(
            prob,
            k0,
            g.cell_m,
            pose.C[:2],
            heading(pose),
            math.radians(self.camera.fov_deg[0]),
            self.config.plausibility.max_range_m,
            g.occupied,
            g.free_occluded_2d,
        )
        return {
            "p2d": prob,
            "state2d": state,
            "k0": k0,
            "aircraft_ne": pose.C[:2].copy(),
            "heading_rad": np.array(heading(pose)),
        }
