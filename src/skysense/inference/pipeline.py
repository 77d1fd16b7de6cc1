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

import numpy as np

from skysense.core.errors import DataError
from skysense.formats.clip_types import NavAccuracy
from skysense.geometry.camera import Camera
from skysense.geometry.geodesy import GeoOrigin
from skysense.geometry.pose import POSE_COLUMNS, Pose
from skysense.inference.config import PipelineConfig
from skysense.inference.features import detect_features, to_gray
from skysense.inference.filters import (
    cluster_filter,
    contour_filter,
    grow_mask,
    homography_filter,
)
from skysense.inference.flight import FlightConditions
from skysense.inference.grid import (
    RADAR_HALF_EXTENT_M,
    OccupancyGrid,
    check_grid_budget,
    grid2d_states,
)
from skysense.inference.mask_memory import MaskMemory
from skysense.inference.plausibility import check_points
from skysense.inference.range_smoothing import median_range
from skysense.inference.ray_spread import in_cell_weights, range_sigma, spread_along_rays
from skysense.inference.result import Segmentation
from skysense.inference.tracks import Track, duplicate_mask, lk_follow, prune_tracks, stack_last
from skysense.inference.triangulation import (
    cross_speeds,
    range_error_held,
    refine_points,
    slide_range_errors,
    triangulate_dlt,
    triangulation_angles,
    view_matrices,
)
from skysense.inference.update import COUNT_KEYS, ESTIMATE_KEYS, Update
from skysense.inference.visibility import heading, visible_2d, visible_3d
from skysense.inference.wind_filter import WindFilter

__all__ = ["COUNT_KEYS", "ESTIMATE_KEYS", "Pipeline", "Update"]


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
        terrain_alt_m: float | None = None,
    ) -> None:
        self.config = config
        self.segmenter = segmenter
        self.camera = camera
        self.origin = origin if origin is not None else GeoOrigin(0.0, 0.0, 0.0)
        self.lever_arm = None if lever_arm is None else np.asarray(lever_arm, float)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        h = config.plausibility.min_height_above_terrain_m
        #: the lowest plausible point height (m), or None (no terrain given, or the test off)
        self.floor_alt_m = None if terrain_alt_m is None or h is None else terrain_alt_m + h
        check_grid_budget(config.grid)  # before a run allocates its dense display window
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
        #: the poses and the wind under flight conditions (issue 12; ``flight``)
        self.flight = FlightConditions(config, camera, nav_accuracy)
        self._undistort_cache: dict[int, tuple[tuple, np.ndarray]] = {}
        if config.cluster.enabled:
            # scikit-learn's import (0.8-1.5 s) here, not in the first iteration that clusters:
            # that iteration took 930 ms against 100-130 around it in a flight-like run
            import sklearn.cluster  # noqa: F401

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
        pose = self.flight.clock_corrected(pose, up.t)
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
        c = up.counts
        c["segmented_px"] = int(mask.sum())  # the segmenter's mask, before it is grown
        if self.config.filters.mask_dilate_px > 0:
            mask = grow_mask(mask, self.config.filters.mask_dilate_px)
        if self._last_sample_c is not None:
            up.baseline_m = float(np.linalg.norm(pose.C - self._last_sample_c))
        if self._reference is None:
            self._reference = pose
        self.flight.record(self._n_samples, pose, up.t)
        tracked = self._follow(gray, mask, pose, up.t, c)
        self._start_track(gray, mask, pose, up.t, tracked, c)
        self.flight.adjust(self.tracks, self._undistorted, up.t, up.estimates, self._n_samples)
        self.flight.estimate_wind(self.tracks, self._undistorted, up.t, up.estimates)
        up.points, sigma = self._triangulate(pose, up.t, c)
        self._update_grids(up.points, sigma, pose)
        self.tracks = prune_tracks(self.tracks, self.config.tracking)
        while len(self.tracks) > self.config.tracking.max_tracks:
            self.tracks.pop(0)
        self.flight.forget(self.tracks, self._n_samples)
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

    @property
    def wind_filter(self) -> WindFilter | None:
        """The online wind filter (None unless ``wind.estimate.enabled``)."""
        return self.flight.wind_filter

    def wind_ned(self) -> np.ndarray | None:
        """The wind removed from cloud motion now (NED m/s): estimated, given, or None."""
        return self.flight.wind_ned()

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

    def _triangulate(
        self, pose: Pose, t: float, c: dict[str, int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Stages 5–7: triangulate every track, test plausibility, smooth the ranges (when
        ``triangulation.range_median_px`` > 0), cluster; returns (N, 3) NED points and (N,)
        their relative range sigmas for the grid (``ray_spread.range_sigma``; 0 when off)."""
        cfg = self.config
        ref = None if cfg.triangulation.absolute_poses else self._reference
        out_pts, out_src, out_px, out_ctr, out_sig = [], [], [], [], []
        spread = cfg.grid.range_spread_ms
        tri = cfg.triangulation
        smooth = tri.range_median_px > 0
        keeps: dict[int, np.ndarray] = {}
        wind_sigma = self.flight.wind_cross_sigma_ms() if tri.max_wind_range_error else 0.0
        for ti, tr in enumerate(self.tracks):
            if tr.n_views < 2 or tr.n_features == 0:
                continue
            poses = self.flight.view_poses(tr, t)
            und = self._undistorted(tr)
            P, rot, off = view_matrices(poses, self.camera, ref)
            X = triangulate_dlt(P, und)
            if cfg.triangulation.refine:
                X = refine_points(P, und, X, cfg.triangulation.refine_iterations)
            X_ned = X @ rot.T + off
            res = check_points(P, und, X, X_ned, poses[-1], self.camera, cfg.plausibility,
                               self.floor_alt_m, self.origin)
            c["lost_reprojection"] += int(res.bad_reprojection.sum())
            c["lost_implausible"] += int(res.implausible.sum())
            keep = res.keep
            emit = keep.copy()
            centres = np.stack([p.C for p in poses])
            slide = tri.max_slide_range_error
            if (tri.min_angle_deg > 0 or slide is not None) and keep.any():
                ang = triangulation_angles(centres, np.where(keep[:, None], X_ned, 0.0))
                held = keep & (ang < tri.min_angle_deg)
                c["held_angle"] += int(held.sum())
                emit &= ~held
                if slide is not None and emit.any():
                    err = slide_range_errors(P, und, np.where(emit[:, None], X, 0.0),
                                             np.asarray(tr.times), ang, self.camera.K[0, 0])
                    held = emit & (err > slide)
                    c["held_drift"] += int(held.sum())
                    emit &= ~held
            speed = np.full(len(X_ned), np.inf)
            if (tri.surface_drift_ms > 0 or wind_sigma > 0 or spread > 0) and emit.any():
                speed = cross_speeds(centres, np.asarray(tr.times),
                                     np.where(emit[:, None], X_ned, 0.0))
                held = emit & range_error_held(speed, tri.surface_drift_ms,
                                               tri.max_drift_range_error, wind_sigma,
                                               tri.max_wind_range_error)
                c["held_drift"] += int(held.sum())
                emit &= ~held
            keeps[ti] = keep
            idx = np.flatnonzero(emit)
            out_pts.append(X_ned[idx])
            out_sig.append(range_sigma(speed[idx], spread, cfg.grid.range_spread_max_sigma))
            out_src.append(np.stack([np.full(len(idx), ti), idx], axis=1))
            if smooth:  # where each point is seen now, for its image neighbours
                out_px.append(und[-1][idx])
                out_ctr.append(np.broadcast_to(poses[-1].C, (len(idx), 3)))
        pts = np.concatenate(out_pts) if out_pts else np.zeros((0, 3))
        sig = np.concatenate(out_sig) if out_sig else np.zeros(0)
        src = np.concatenate(out_src) if out_src else np.zeros((0, 2), np.int64)
        if smooth and len(pts):
            pts = median_range(pts, np.concatenate(out_ctr), np.concatenate(out_px),
                               tri.range_median_px, tri.range_median_min_points,
                               tri.range_median_gate)
        if cfg.cluster.enabled and len(pts):
            ck = cluster_filter(pts, cfg.cluster.eps_m, cfg.cluster.min_samples)
            c["lost_cluster"] += int((~ck).sum())
            for ti, fi in src[~ck]:
                keeps[int(ti)][int(fi)] = False
            pts, sig = pts[ck], sig[ck]
        for ti, keep in keeps.items():
            self.tracks[ti].keep(keep)
        c["points_triangulated"] = len(pts)
        return pts, sig

    def _update_grids(self, points: np.ndarray, sigma: np.ndarray, pose: Pose) -> None:
        """Stage 8: both grids, decaying everywhere or only where the camera could see; with
        ``grid.range_spread_ms`` each point's evidence spread along its ray (``ray_spread``)."""
        g = self.config.grid
        weights = None
        if sigma.any() and g.range_spread_mode == "weight":
            weights = in_cell_weights(points, pose.C, sigma, g.cell_m)
        elif sigma.any():
            points, weights = spread_along_rays(points, pose.C, sigma, g.cell_m / 2)
        d3 = d2 = None
        if g.decay_visible_only:
            rng = self.config.plausibility.max_range_m
            d3 = lambda cen: visible_3d(cen, pose, self.camera, rng)  # noqa: E731
            d2 = lambda cen: visible_2d(cen, pose, self.camera, rng)  # noqa: E731
        self.grid3d.update(points, d3, pose.C[:2], weights)
        self.grid2d.update(points[:, :2], d2, pose.C[:2], weights)

    # --- display ------------------------------------------------------------------------

    def radar(
        self, pose: Pose, half_extent_m: float = RADAR_HALF_EXTENT_M
    ) -> dict[str, np.ndarray]:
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
