"""Two views of one truth: instance masks <-> polygons (OpenCV contours and fills)."""

from __future__ import annotations

import cv2
import numpy as np

from skysense.core.checks import check_shape


def mask_to_polygons(
    mask: np.ndarray, min_area: float = 16.0, epsilon_px: float = 1.0
) -> list[np.ndarray]:
    """Outer contours of a binary mask as polygons in pixel coordinates.

    Each connected region gives one polygon (holes are not represented: YOLO-seg labels
    have none). Regions smaller than ``min_area`` px² are dropped.

    Args:
        mask: (H, W) array, nonzero = inside.
        min_area: minimum contour area in px².
        epsilon_px: Douglas–Peucker tolerance in px (0 keeps every contour point).

    Returns:
        A list of (K, 2) float arrays (x, y), K >= 3, in pixel corners convention of OpenCV.
    """
    m = check_shape(np.asarray(mask), ["H", "W"], "mask")
    binary = (m != 0).astype(np.uint8)
    contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    out = []
    for c in contours:
        if cv2.contourArea(c) < min_area:
            continue
        if epsilon_px > 0:
            c = cv2.approxPolyDP(c, epsilon_px, True)
        pts = c.reshape(-1, 2).astype(float)
        if len(pts) >= 3:
            out.append(pts)
    return out


def polygons_to_mask(polygons: list[np.ndarray], height: int, width: int) -> np.ndarray:
    """Fill pixel-coordinate polygons (each (K, 2)) into one (H, W) bool mask."""
    mask = np.zeros((height, width), np.uint8)
    pts = [
        np.round(np.asarray(p, dtype=float)).astype(np.int32).reshape(-1, 1, 2)
        for p in polygons
        if len(p) >= 3
    ]
    if pts:
        cv2.fillPoly(mask, pts, 1)
    return mask.astype(bool)


def polygon_to_mask(polygon: np.ndarray, height: int, width: int) -> np.ndarray:
    """Fill a single polygon (K, 2) in pixel coordinates into an (H, W) bool mask."""
    return polygons_to_mask([polygon], height, width)


def normalize_polygon(polygon: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel coordinates (K, 2) to YOLO's normalised [0, 1] coordinates."""
    p = np.asarray(polygon, dtype=float)
    return np.clip(p / np.array([width, height], dtype=float), 0.0, 1.0)


def denormalize_polygon(polygon: np.ndarray, width: int, height: int) -> np.ndarray:
    """YOLO's normalised coordinates (K, 2) to pixel coordinates."""
    return np.asarray(polygon, dtype=float) * np.array([width, height], dtype=float)


def mask_to_instances(
    mask: np.ndarray, min_area: float = 16.0, epsilon_px: float = 0.0
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Split a binary cloud mask into instances: its 8-connected components.

    Each component of at least ``min_area`` pixels is one instance; its mask is exactly the
    component's pixels (holes kept) and its polygon the traced outer contour. With
    ``epsilon_px == 0`` the contour is only chain-compressed (straight pixel runs merged,
    OpenCV's CHAIN_APPROX_SIMPLE), which is lossless: filling the polygon gives the
    component back exactly (holes aside). ``epsilon_px > 0`` simplifies further with
    Douglas–Peucker, which cuts corners: at 1 px, 800x600 clouds keep IoU ~0.99 but
    100-pixel blobs drop to ~0.95. Smaller components than ``min_area`` are dropped.

    Returns:
        ``(masks, polygons)``: (N, H, W) bool and N (K, 2) float pixel polygons.
    """
    m = (check_shape(np.asarray(mask), ["H", "W"], "mask") != 0).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    masks, polys = [], []
    for k in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[k])
        if area < min_area:
            continue
        crop = (labels[y : y + h, x : x + w] == k).astype(np.uint8)
        contours, _ = cv2.findContours(crop, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        c = max(contours, key=cv2.contourArea)
        if epsilon_px > 0:
            c = cv2.approxPolyDP(c, epsilon_px, True)
        pts = c.reshape(-1, 2).astype(float) + np.array([x, y], float)
        if len(pts) < 3:  # a one- or two-pixel-wide sliver: use its bounding box
            pts = np.array([[x, y], [x + w - 1, y], [x + w - 1, y + h - 1], [x, y + h - 1]], float)
        masks.append(labels == k)
        polys.append(pts)
    stack = np.stack(masks) if masks else np.zeros((0, *m.shape), bool)
    return stack, polys
