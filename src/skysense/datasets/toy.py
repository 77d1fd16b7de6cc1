"""Tiny synthetic cloud datasets with exact masks, for tests, examples and smoke training.

Not a renderer (that is ``skysense.sim``): a few bright, textured blobs on a blue-ish sky
gradient, each blob a random star-shaped polygon. Masks are the filled polygons, so labels
and masks agree exactly, and blobs never touch, so instances equal connected components
(masks-only loading recovers the same instances).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from skysense.datasets.polygons import polygons_to_mask
from skysense.datasets.writers import write_dataset_yaml, write_sample

#: the class names of toy datasets.
TOY_NAMES = ("cloud",)


def _blob_polygon(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """A star-shaped polygon (K, 2) in pixels: an ellipse with a wobbly radius."""
    short = min(width, height)
    rx = rng.uniform(0.08, 0.2) * short
    ry = rx * rng.uniform(0.5, 1.0)
    cx = rng.uniform(rx + 2, width - rx - 2)
    cy = rng.uniform(ry + 2, height - ry - 2)
    k = 24
    angles = np.linspace(0, 2 * np.pi, k, endpoint=False)
    phase = rng.uniform(0, 2 * np.pi, 3)
    wobble = 1 + 0.15 * np.sin(2 * angles + phase[0]) + 0.08 * np.sin(3 * angles + phase[1])
    pts = np.stack([cx + rx * wobble * np.cos(angles), cy + ry * wobble * np.sin(angles)], axis=1)
    pts[:, 0] = np.clip(pts[:, 0], 0, width - 1)
    pts[:, 1] = np.clip(pts[:, 1], 0, height - 1)
    return np.round(pts)


def make_toy_sample(
    rng: np.random.Generator,
    size: tuple[int, int] = (128, 96),
    channels: int = 3,
    max_blobs: int = 3,
) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """One toy image with its blob polygons and instance masks.

    Args:
        rng: the random generator (the only source of randomness).
        size: (width, height) in pixels.
        channels: 3 for BGR, 1 for grayscale.
        max_blobs: at most this many blobs (at least one).

    Returns:
        ``(image, polygons_px, masks)``: (H, W[, 3]) uint8, a list of (K, 2) float pixel
        polygons and (N, H, W) bool instance masks, one per polygon.
    """
    width, height = size
    if channels not in (1, 3):
        raise ValueError(f"channels must be 1 or 3, got {channels}")
    yy = np.linspace(0.0, 1.0, height, dtype=np.float32)[:, None] * np.ones((1, width), np.float32)
    sky = np.stack([200 - 60 * yy, 150 - 30 * yy, 90 + 20 * yy], axis=-1)  # BGR: blue at the top
    sky += rng.normal(0, 3, sky.shape).astype(np.float32)
    polygons: list[np.ndarray] = []
    masks: list[np.ndarray] = []
    taken = np.zeros((height, width), bool)
    gap = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))
    for _ in range(8 * max_blobs):
        if len(polygons) >= int(rng.integers(1, max_blobs + 1)):
            break
        poly = _blob_polygon(rng, width, height)
        m = polygons_to_mask([poly], height, width)
        grown = cv2.dilate(m.astype(np.uint8), gap).astype(bool)
        if (grown & taken).any() or m.sum() < 30:
            continue
        taken |= grown
        polygons.append(poly)
        masks.append(m)
    texture = cv2.GaussianBlur(rng.normal(0, 1, (height, width)).astype(np.float32), (0, 0), 2.0)
    cloud = np.clip(225 + 20 * texture, 0, 255)[..., None] * np.ones((1, 1, 3), np.float32)
    union = np.any(masks, axis=0) if masks else np.zeros((height, width), bool)
    image = np.where(union[..., None], cloud, sky)
    image = np.clip(image, 0, 255).astype(np.uint8)
    if channels == 1:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    stack = np.stack(masks) if masks else np.zeros((0, height, width), bool)
    return image, polygons, stack


def make_toy_dataset(
    root: str | Path,
    n_train: int,
    n_val: int,
    size: tuple[int, int] = (128, 96),
    channels: int = 3,
    seed: int = 0,
    image_suffix: str = ".png",
) -> Path:
    """Write a toy dataset in the MLAD-C layout (``train/``, ``val/``, ``dataset.yaml``).

    Args:
        root: the dataset folder (created).
        n_train: images in ``train/``.
        n_val: images in ``val/``.
        size: (width, height) of every image.
        channels: 3 (BGR) or 1 (grayscale).
        seed: the seed; the same arguments give the same files.
        image_suffix: ``.png`` (lossless) or ``.jpg``.

    Returns:
        The dataset root.

    Examples:
        >>> from skysense.datasets import open_dataset  # doctest: +SKIP
        >>> ds = open_dataset(make_toy_dataset(tmp_path / "toy", 8, 4))  # doctest: +SKIP
    """
    root = Path(root)
    rng = np.random.default_rng(seed)
    index = 0
    for split, n in (("train", n_train), ("val", n_val)):
        split_dir = root / split
        for sub in ("images", "labels", "masks"):
            (split_dir / sub).mkdir(parents=True, exist_ok=True)
        for _ in range(n):
            image, polygons, masks = make_toy_sample(rng, size, channels)
            union = np.any(masks, axis=0) if len(masks) else np.zeros(image.shape[:2], bool)
            write_sample(split_dir, f"toy{index:05d}", image, [0] * len(polygons), polygons, union,
                         image_suffix)
            index += 1
    write_dataset_yaml(root, list(TOY_NAMES), channels=channels)
    return root
