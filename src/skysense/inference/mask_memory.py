"""The previous cloud mask carried forward by the tracked motion (issue 11, flickering masks).

A learned segmenter's mask for a big cloud can vanish or shrink in one sample frame and come
back in the next. The contour filter (features outside the latest mask go, paper 2.3.4) would
then empty every track through that cloud, and the grid would lose the cloud for seconds. So
where a cloud region of the previous sample frame lost much of its area in the new mask, that
region is warped into the new frame with the image motion (a homography of the LK-tracked
features, or the camera rotation when too few are tracked) and kept for the contour filter,
for at most ``hold_frames`` consecutive sample frames. New tracks start only in the fresh mask,
so a false positive is never kept alive by its own carried copy.

The state is one (H, W) uint8 *age* map: 0 where the segmenter saw cloud in this frame,
1 … ``hold_frames`` where the cloud is carried (for that many frames in a row), ``NO_CLOUD``
elsewhere. It is warped as a whole, so each pixel's age travels with it and a hold expires
per region, not globally.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from skysense.core.checks import check_shape
from skysense.inference.config import FiltersConfig
from skysense.inference.filters import fit_homography

NO_CLOUD = 255  #: the age map's value where there is no cloud, fresh or carried
MIN_MOTION_INLIERS = 8  #: fewer RANSAC inliers than this and the tracked motion is not trusted
MAX_MOTION_POINTS = 512  #: pairs used to fit the motion (evenly thinned; RANSAC cost bound)


@dataclass(frozen=True)
class HeldMask:
    """The cloud mask of one sample frame, fresh and carried parts.

    Attributes:
        age: (H, W) uint8: 0 fresh cloud, k in 1 … hold_frames carried for k frames,
            ``NO_CLOUD`` none.
    """

    age: np.ndarray

    @classmethod
    def fresh_only(cls, mask: np.ndarray) -> HeldMask:
        """A frame's state with nothing carried: the segmenter's (H, W) bool mask as it is."""
        m = np.asarray(mask, bool)
        return cls(np.where(m, 0, NO_CLOUD).astype(np.uint8))

    @property
    def mask(self) -> np.ndarray:
        """(H, W) bool: what the contour filter keeps features on (fresh ∪ carried)."""
        return self.age != NO_CLOUD

    @property
    def fresh(self) -> np.ndarray:
        """(H, W) bool: where the segmenter saw cloud in this frame (where new tracks may start)."""
        return self.age == 0

    @property
    def carried(self) -> np.ndarray:
        """(H, W) bool: the part kept from earlier frames only."""
        return (self.age != 0) & (self.age != NO_CLOUD)


def warp_age(age: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Move an age map into the next frame: pixel x of the old frame goes to ``H x``.

    Nearest-neighbour, so ages stay integers and a mask stays binary; what comes from outside
    the old image is ``NO_CLOUD``.

    Args:
        age: (H, W) uint8 age map (``HeldMask.age``).
        H: (3, 3) homography from the old frame's pixels to the new frame's.

    Returns:
        (H, W) uint8 age map in the new frame.
    """
    a = check_shape(np.asarray(age, np.uint8), ["H", "W"], "age")
    h = check_shape(np.asarray(H, np.float64), [3, 3], "H")
    return cv2.warpPerspective(
        a,
        h,
        (a.shape[1], a.shape[0]),
        flags=cv2.INTER_NEAREST,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=NO_CLOUD,
    )


def lost_regions(warped: np.ndarray, fresh: np.ndarray, min_loss: float) -> np.ndarray:
    """Where a cloud region of the previous frame lost at least ``min_loss`` of its area.

    Regions are the 8-connected components of the warped previous mask. Judging each region
    as a whole keeps thin slivers along the edges of a well-segmented cloud (warp and mask
    edge jitter) from being carried; of a region that vanished or shrank, all that is missing
    is carried.

    Args:
        warped: (H, W) bool, the previous frame's mask moved into this frame.
        fresh: (H, W) bool, this frame's mask from the segmenter.
        min_loss: in (0, 1]: the share of a region's area missing from ``fresh``.

    Returns:
        (H, W) bool: the missing pixels of the regions that lost enough (``warped & ~fresh``
        restricted to them).
    """
    w = check_shape(np.asarray(warped, bool), ["H", "W"], "warped")
    f = check_shape(np.asarray(fresh, bool), list(w.shape), "fresh")
    missing = w & ~f
    if not missing.any():
        return missing
    n, labels = cv2.connectedComponents(w.astype(np.uint8), connectivity=8)
    area = np.bincount(labels.ravel(), minlength=n)
    lost = np.bincount(labels[missing], minlength=n)
    carry = lost >= min_loss * area
    carry[0] = False  # label 0 is the background
    if not carry.any():  # the common case: every region is (nearly) all there
        return np.zeros_like(missing)
    return missing & carry[labels]


def carry_mask(
    prev: HeldMask, fresh: np.ndarray, H: np.ndarray, hold_frames: int, min_loss: float
) -> HeldMask:
    """This frame's mask: the fresh one plus what the previous frame's mask lost, warped.

    Args:
        prev: the previous sample frame's state (its fresh and carried parts).
        fresh: (H, W) bool mask the segmenter gave for this frame.
        H: (3, 3) homography from the previous sample frame's pixels to this one's.
        hold_frames: at most this many consecutive frames a pixel is carried (0: never).
        min_loss: share of a previous region's area that must be missing to carry it.

    Returns:
        The new state: ``fresh`` at age 0, carried pixels at their previous age + 1.
    """
    f = check_shape(np.asarray(fresh, bool), list(prev.age.shape), "fresh")
    if hold_frames <= 0:
        return HeldMask.fresh_only(f)
    old = warp_age(prev.age, H)
    carried = lost_regions(old != NO_CLOUD, f, min_loss) & (old < hold_frames)
    if not carried.any():
        return HeldMask.fresh_only(f)
    age = np.where(carried, old + np.uint8(1), np.uint8(NO_CLOUD))  # old < hold_frames <= 254
    age[f] = 0
    return HeldMask(age.astype(np.uint8, copy=False))


def rotation_homography(K: np.ndarray, R_prev: np.ndarray, R_cur: np.ndarray) -> np.ndarray:
    """The image motion of points at infinity between two camera orientations.

    ``H = K R_curᵀ R_prev K⁻¹`` (the infinite homography, Hartley & Zisserman 2nd ed. 13.4):
    a good model for clouds kilometres away, used when too few features were tracked. It
    ignores lens distortion and the parallax of the baseline.

    Args:
        K: (3, 3) intrinsics.
        R_prev: (3, 3) camera → NED rotation (``Pose.R_nc``) of the previous frame.
        R_cur: (3, 3) the same of the current frame.

    Returns:
        (3, 3) homography from the previous frame's pixels to the current one's.
    """
    k = check_shape(np.asarray(K, float), [3, 3], "K")
    a = check_shape(np.asarray(R_prev, float), [3, 3], "R_prev")
    b = check_shape(np.asarray(R_cur, float), [3, 3], "R_cur")
    return k @ b.T @ a @ np.linalg.inv(k)


def motion_homography(
    prev: np.ndarray,
    cur: np.ndarray,
    threshold_px: float,
    rng: np.random.Generator | None = None,
) -> np.ndarray | None:
    """The dominant image motion of tracked features, as a RANSAC homography.

    In raw (distorted) pixels, where the masks live: over one baseline the distortion moves
    a cloud by far less than the mask's own edge uncertainty.

    Args:
        prev: (N, 2) raw pixel positions in the previous sample frame.
        cur: (N, 2) the same features' LK positions in this one.
        threshold_px: RANSAC reprojection threshold.
        rng: seeds RANSAC.

    Returns:
        (3, 3) homography, or None when fewer than ``MIN_MOTION_INLIERS`` pairs agree on one
        or it flips the image (non-positive determinant).
    """
    p = check_shape(np.asarray(prev, np.float64), ["N", 2], "prev")
    c = check_shape(np.asarray(cur, np.float64), ["N", 2], "cur")
    if len(p) < MIN_MOTION_INLIERS:
        return None
    if len(p) > MAX_MOTION_POINTS:
        idx = np.linspace(0, len(p) - 1, MAX_MOTION_POINTS).round().astype(int)
        p, c = p[idx], c[idx]
    h, inliers = fit_homography(p, c, threshold_px, rng)
    if h is None or inliers.sum() < MIN_MOTION_INLIERS or np.linalg.det(h[:2, :2]) <= 0:
        return None
    return h / h[2, 2]


class MaskMemory:
    """The pipeline's hook: remembers the last sample frame's mask and carries it forward.

    Args:
        cfg: ``mask_hold_frames`` (0: the fresh mask is used as it is), ``mask_hold_min_loss``
            and ``ransac_px`` (the motion fit's RANSAC threshold).
        K: (3, 3) intrinsics, for the rotation fallback.
    """

    def __init__(self, cfg: FiltersConfig, K: np.ndarray) -> None:
        self.hold_frames, self.min_loss = cfg.mask_hold_frames, cfg.mask_hold_min_loss
        self.threshold_px = cfg.ransac_px
        self.K = np.asarray(K, float)
        self.state: HeldMask | None = None
        self._R_prev: np.ndarray | None = None

    def update(
        self,
        fresh: np.ndarray,
        prev_pts: np.ndarray,
        cur_pts: np.ndarray,
        R_cur: np.ndarray,
        seed: int = 0,
    ) -> HeldMask:
        """This sample frame's mask from its fresh (H, W) bool mask and the tracked motion.

        Args:
            fresh: (H, W) bool, the segmenter's mask.
            prev_pts: (N, 2) LK pair starts in the previous sample frame.
            cur_pts: (N, 2) their ends in this one.
            R_cur: (3, 3) this frame's camera → NED rotation.
            seed: seeds the motion's RANSAC (its own stream: the pipeline's RNG is untouched,
                so with nothing to carry a run repeats the switched-off run exactly).
        """
        f = np.asarray(fresh, bool)
        prev, R_prev = self.state, self._R_prev
        self._R_prev = np.asarray(R_cur, float).copy()
        if self.hold_frames <= 0 or prev is None or prev.age.shape != f.shape:
            self.state = HeldMask.fresh_only(f)
            return self.state
        if not prev.mask.any():  # nothing to carry: no motion to fit
            self.state = HeldMask.fresh_only(f)
            return self.state
        H = motion_homography(prev_pts, cur_pts, self.threshold_px, np.random.default_rng(seed))
        if H is None:
            H = rotation_homography(self.K, R_prev, R_cur)
        self.state = carry_mask(prev, f, H, self.hold_frames, self.min_loss)
        return self.state

    def contour_mask(
        self,
        fresh: np.ndarray,
        prev_pts: np.ndarray,
        cur_pts: np.ndarray,
        R_cur: np.ndarray,
        seed: int = 0,
    ) -> np.ndarray:
        """The contour filter's (H, W) bool mask: ``update(...).mask``; ``fresh`` when off."""
        if self.hold_frames <= 0:
            return np.asarray(fresh, bool)
        return self.update(fresh, prev_pts, cur_pts, R_cur, seed).mask
