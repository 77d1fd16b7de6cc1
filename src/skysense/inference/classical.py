"""The classical, non-learned cloud segmenter: the reference row of every evaluation table.

After the classical methods the paper's related work (section 1.1.1) describes: clouds scatter
red and blue about evenly, so their red-to-blue ratio is near 1 where clear sky's is small
[13, 14]; they are bright [16]; a threshold is found per image with Otsu's method on a
significance map, with a fixed threshold when the histogram is not bimodal [15, 16]; and clouds
show far less detail than the ground, so a detail map rejects textured regions [16, 17].

Per image:

1. cloudiness ``c`` in [0, 1]: for colour, ``ratio_weight * min(R / B, 1) + (1 - ratio_weight)
   * brightness``; for grayscale (infrared-like) images, brightness alone;
2. threshold: Otsu on ``c`` (scikit-image) when the two classes it separates differ by at
   least ``min_separation`` in mean, else ``unimodal_threshold``; never below ``min_cloudiness``
   (so a plain sky, however bimodal, yields nothing);
3. candidate mask ``c > threshold``, opened (speckle) and with small holes filled;
4. instances are its connected components (scikit-image ``label``) of at least ``min_area``;
   a component whose median local detail (standard deviation of brightness over the
   component's own pixels in a ``detail_window`` window) exceeds ``max_detail`` is ground-like
   and dropped;
5. score of a component: 0.5 at the threshold rising to 1 at full cloudiness (its mean ``c``),
   so the evaluator can rank instances like a network's confidences.

A baseline, so its known failures are kept, not tuned away: hazy horizons and the sun's
surroundings have high red-to-blue ratios, and shadowed cloud parts are dim.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Annotated

import cv2
import numpy as np

from skysense.core.checks import Ge, Interval, checked
from skysense.core.errors import ShapeError
from skysense.formats.segmentation import Segmentation
from skysense.metrics.matching import masks_to_boxes

#: a share or a cloudiness value
_Unit = Annotated[float, Interval(ge=0, le=1)]


@dataclass(frozen=True)
@checked("classical")
class ClassicalConfig:
    """Parameters of the classical segmenter (defaults suit daylight sky images).

    Attributes:
        ratio_weight: weight of the red-to-blue cue against brightness in colour images.
        min_cloudiness: lowest threshold ever used on the cloudiness map.
        min_separation: Otsu's two class means must differ by this much to trust it.
        unimodal_threshold: threshold used when the histogram is not bimodal.
        detail_window: side (px, at working resolution) of the local-detail window.
        max_detail: components whose median local brightness std exceeds this are ground.
        min_texture: components whose median local std is below this are dropped (0: off; a
            grayscale option against smooth bright sky, since grey has no colour cue).
        min_area_frac: minimum component area as a fraction of the image.
        min_area_px: minimum component area in pixels (at full resolution).
        open_radius: radius (px) of the opening that removes speckle.
        max_hole_frac: holes smaller than this fraction of the image are filled.
        max_side: images larger than this (longest side, px) are processed downscaled.
    """

    ratio_weight: _Unit = 0.5
    min_cloudiness: _Unit = 0.7
    min_separation: _Unit = 0.15
    unimodal_threshold: _Unit = 0.8
    detail_window: Annotated[int, Interval(ge=3, le=255)] = 9
    max_detail: Annotated[float, Ge(0)] = 0.08
    min_texture: Annotated[float, Ge(0)] = 0.0
    min_area_frac: _Unit = 0.0005
    min_area_px: Annotated[int, Ge(0)] = 16
    open_radius: Annotated[int, Interval(ge=0, le=100)] = 1
    max_hole_frac: _Unit = 0.001
    max_side: Annotated[int, Interval(ge=32, le=16384)] = 1024


def cloudiness_map(image: np.ndarray, ratio_weight: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Cloud-likeness and brightness of an image, both (H, W) float32 in [0, 1].

    Args:
        image: (H, W) grayscale or (H, W, 3) BGR uint8. A colour image whose channels are all
            equal is treated as grayscale (it has no colour cue).
        ratio_weight: weight of min(R / B, 1) against brightness for colour images.
    """
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    grey_stored_as_bgr = img.ndim == 3 and bool(
        (img[:, :, 0] == img[:, :, 2]).all() and (img[:, :, 0] == img[:, :, 1]).all())
    if img.ndim == 2 or grey_stored_as_bgr:
        gray = (img if img.ndim == 2 else img[:, :, 0]).astype(np.float32) / 255.0
        return gray, gray
    f = img.astype(np.float32)
    b, r = f[:, :, 0], f[:, :, 2]
    brightness = f.mean(axis=2) / 255.0
    ratio = np.minimum(r / np.maximum(b, 1.0), 1.0)
    return ratio_weight * ratio + (1.0 - ratio_weight) * brightness, brightness


def local_detail(brightness: np.ndarray, window: int, mask: np.ndarray | None = None) -> np.ndarray:
    """(H, W) local standard deviation of brightness over a ``window`` box (the detail map).

    With ``mask``, only pixels inside it count (a masked box filter), so the step from a cloud
    to the sky around it does not read as detail and small clouds keep a low value.
    """
    k = (int(window), int(window))

    def box(a: np.ndarray) -> np.ndarray:
        return cv2.blur(a, k, borderType=cv2.BORDER_REFLECT)

    if mask is None:
        mean, sq = box(brightness), box(brightness * brightness)
    else:
        m = mask.astype(np.float32)
        weight = np.maximum(box(m), 1e-6)
        mean = box(brightness * m) / weight
        sq = box(brightness * brightness * m) / weight
    return np.sqrt(np.maximum(sq - mean * mean, 0.0))


def choose_threshold(c: np.ndarray, cfg: ClassicalConfig) -> float:
    """Otsu's threshold on the cloudiness map if it is bimodal enough, else the fixed one."""
    from skimage.filters import threshold_otsu

    if float(c.max() - c.min()) < 1e-6:
        t = cfg.unimodal_threshold
    else:
        t = float(threshold_otsu(c, nbins=256))
        low, high = c[c <= t], c[c > t]
        if high.size == 0 or low.size == 0 or float(high.mean() - low.mean()) < cfg.min_separation:
            t = cfg.unimodal_threshold
    return max(t, cfg.min_cloudiness)


class ClassicalSegmenter:
    """Red-to-blue ratio + brightness + Otsu + detail map; returns instances like a network.

    Args:
        config: the parameters (``ClassicalConfig()`` by default).

    Examples:
        >>> seg = ClassicalSegmenter()
        >>> out = seg(cv2.imread("frame.png"))  # doctest: +SKIP
        >>> out.cloud_mask.mean()  # doctest: +SKIP
    """

    def __init__(self, config: ClassicalConfig | None = None) -> None:
        self.config = config or ClassicalConfig()

    def __call__(self, image: np.ndarray) -> Segmentation:
        """Segment one image: (H, W) or (H, W, 1|3) uint8, BGR."""
        from skimage.measure import label, regionprops

        img = np.asarray(image)
        if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (1, 3)):
            raise ShapeError("image", img.shape, ["H", "W", "1|3"])
        cfg = self.config
        t0 = time.perf_counter()
        h, w = img.shape[:2]
        scale = min(1.0, cfg.max_side / max(h, w))
        work = img
        if scale < 1.0:
            size = (max(1, round(w * scale)), max(1, round(h * scale)))
            work = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        c, brightness = cloudiness_map(work, cfg.ratio_weight)
        t = choose_threshold(c, cfg)
        cand = (c > t).astype(np.uint8)
        if cfg.open_radius > 0:
            k = 2 * cfg.open_radius + 1
            disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
            cand = cv2.morphologyEx(cand, cv2.MORPH_OPEN, disk)
        cand = _fill_small_holes(cand.astype(bool), cfg.max_hole_frac * cand.size)
        detail = local_detail(brightness, cfg.detail_window, cand)
        labels = label(cand, connectivity=2)
        min_area = max(cfg.min_area_px * scale * scale, cfg.min_area_frac * cand.size)
        t1 = time.perf_counter()

        kept: list[tuple[int, float]] = []
        for region in regionprops(labels):
            if region.area < min_area:
                continue
            rr, cc = region.coords[:, 0], region.coords[:, 1]
            med_detail = float(np.median(detail[rr, cc]))
            if med_detail > cfg.max_detail or med_detail < cfg.min_texture:
                continue
            mean_c = float(c[rr, cc].mean())
            score = 0.5 + 0.5 * (mean_c - t) / max(1.0 - t, 1e-3)
            kept.append((region.label, float(np.clip(score, 0.0, 1.0))))
        if scale < 1.0:
            labels = cv2.resize(labels.astype(np.int32), (w, h), interpolation=cv2.INTER_NEAREST)
        masks = np.zeros((len(kept), h, w), bool)
        for i, (lab, _) in enumerate(kept):
            masks[i] = labels == lab
        out = Segmentation(masks_to_boxes(masks), np.array([s for _, s in kept], float),
                           np.zeros(len(kept), int), masks)
        out.timing_ms = {"preprocess": 0.0, "inference": (t1 - t0) * 1e3,
                         "postprocess": (time.perf_counter() - t1) * 1e3}
        return out


def _fill_small_holes(mask: np.ndarray, max_area: float) -> np.ndarray:
    """Fill background regions not touching the border and smaller than ``max_area`` px."""
    if max_area < 1:
        return mask
    from skimage.measure import label

    holes = label(~mask, connectivity=1)
    if holes.max() == 0:
        return mask
    counts = np.bincount(holes.ravel())
    border = np.unique(np.concatenate([holes[0], holes[-1], holes[:, 0], holes[:, -1]]))
    small = counts <= max_area
    small[0] = False
    small[border] = False
    return mask | small[holes]
