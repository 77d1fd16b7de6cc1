"""Ensemble feature detection inside the cloud mask (paper section 2.3.3).

Shi–Tomasi (``cv2.goodFeaturesToTrack``) and ORB (``cv2.ORB``) run on the raw frame and on a
contrast-enhanced (CLAHE) and a blurred copy, each restricted to the segmented cloud pixels;
the union, with exact duplicates removed, starts a new feature track.
"""

from __future__ import annotations

import cv2
import numpy as np

from skysense.inference.config import FeaturesConfig


def to_gray(image: np.ndarray) -> np.ndarray:
    """An 8-bit single-channel view of a BGR, BGRA or grayscale frame."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    if img.ndim == 2:
        return img
    if img.shape[2] == 1:
        return img[:, :, 0]
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY)
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def ensemble_images(gray: np.ndarray, cfg: FeaturesConfig) -> list[np.ndarray]:
    """The filtered versions of a frame the detectors run on, in ``cfg.images`` order."""
    out = []
    for name in cfg.images:
        if name == "raw":
            out.append(gray)
        elif name == "clahe":
            clahe = cv2.createCLAHE(
                clipLimit=cfg.clahe_clip, tileGridSize=(cfg.clahe_tile, cfg.clahe_tile)
            )
            out.append(clahe.apply(gray))
        else:
            out.append(cv2.GaussianBlur(gray, (cfg.blur_ksize, cfg.blur_ksize), 0))
    return out


def _crop(mask: np.ndarray, margin: int) -> tuple[tuple[int, int], tuple[int, int]]:
    """The rows and columns ``[start, stop)`` of the mask's bounding box widened by
    ``margin`` px, within the frame."""
    x, y, w, h = cv2.boundingRect(mask)
    rows = (max(0, y - margin), min(mask.shape[0], y + h + margin))
    return rows, (max(0, x - margin), min(mask.shape[1], x + w + margin))


def detect_features(image: np.ndarray, mask: np.ndarray, cfg: FeaturesConfig) -> np.ndarray:
    """Detect features inside a cloud mask with the configured ensemble.

    Args:
        image: HxW or HxWxC uint8 frame.
        mask: HxW bool cloud mask (the segmentation's union).
        cfg: the ensemble's parameters.

    Returns:
        (N, 2) float32 pixel positions (x, y), at most ``cfg.max_per_frame``, no two within
        half a pixel of each other.
    """
    gray = to_gray(image)
    m = np.asarray(mask, dtype=np.uint8) * 255
    if cfg.mask_erode_px > 0:
        k = 2 * cfg.mask_erode_px + 1
        m = cv2.erode(m, np.ones((k, k), np.uint8))
    if not m.any():
        return np.zeros((0, 2), np.float32)
    found: list[np.ndarray] = []
    orb = (
        cv2.ORB_create(nfeatures=cfg.orb_features, fastThreshold=cfg.orb_fast_threshold)
        if "orb" in cfg.detectors
        else None
    )
    # Shi–Tomasi runs on the mask's bounding box only, widened by its windows' reach: the
    # same corners as on the whole frame (its quality threshold is relative to the best
    # corner inside the mask), at a third of the time (clouds fill 3-30 % of a frame). ORB
    # keeps the whole frame: on a crop its pyramid samples other pixels, and the keypoints
    # move by up to a pixel (measured: 63-92 % within 1 px), which moved a run's figures.
    # The ensemble images are made whole first: CLAHE's tiles depend on the frame.
    (y0, y1), (x0, x1) = _crop(m, cfg.shi_tomasi_block_size + 2)
    m_crop = m[y0:y1, x0:x1]
    for img in ensemble_images(gray, cfg):
        if "shi_tomasi" in cfg.detectors:
            pts = cv2.goodFeaturesToTrack(
                img[y0:y1, x0:x1],
                maxCorners=cfg.shi_tomasi_max_corners,
                qualityLevel=cfg.shi_tomasi_quality,
                minDistance=cfg.shi_tomasi_min_distance_px,
                mask=m_crop,
                blockSize=cfg.shi_tomasi_block_size,
            )
            if pts is not None:
                found.append(pts.reshape(-1, 2) + np.array([x0, y0], np.float32))
        if orb is not None:
            kps = orb.detect(img, m)
            if kps:
                found.append(np.array([k.pt for k in kps], np.float32))
    if not found:
        return np.zeros((0, 2), np.float32)
    pts = np.concatenate(found).astype(np.float32)
    # ORB keypoints at coarse pyramid levels can fall a pixel outside the mask: keep only inside.
    xi = np.clip(np.rint(pts[:, 0]).astype(int), 0, m.shape[1] - 1)
    yi = np.clip(np.rint(pts[:, 1]).astype(int), 0, m.shape[0] - 1)
    pts = pts[m[yi, xi] > 0]
    # The ensemble finds the same corner several times: keep one per half-pixel cell.
    _, first = np.unique(np.floor(pts * 2.0).astype(np.int64), axis=0, return_index=True)
    pts = pts[np.sort(first)]
    return pts[: cfg.max_per_frame]
