"""Photometric sensor effects applied to a rendered image: exposure, white balance, vignetting,
defocus and motion blur, shot and read noise, JPEG.

Real cameras differ from the renderer's ideal one in exactly these ways, and a segmenter that
only saw ideal images keys on their cleanliness. Parameters are drawn once
(``sample_sensor``) and applied deterministically (``apply_sensor``), so an image can be
reproduced from its parameters. The effects only ever touch the image: masks and labels
describe the clouds, not the camera, and stay exactly as rendered.

Order follows the light: gains and vignetting act on linear intensity, then the optics blur
it, the sensor adds noise, the camera encodes gamma and compresses.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

#: chance that each selected effect is applied to an image (clean images stay in the mix)
EFFECT_P = 0.35
_GAMMA = 2.2
_DECODE = ((np.arange(256, dtype=np.float32) / 255.0) ** _GAMMA).astype(np.float32)


@dataclass(frozen=True)
class SensorParams:
    """One image's sensor effects; the neutral value of each switches it off.

    Attributes:
        exposure: linear gain (1: none).
        wb: (3,) BGR channel gains (ones: none); ignored for single-channel images.
        vignette: relative intensity loss in the corners (0: none), ``1 - v r²`` falloff.
        blur_sigma: Gaussian defocus sigma in pixels (0: none).
        motion_px: motion-blur streak length in pixels (0: none), at ``motion_deg``.
        shot: shot-noise variance per unit of linear intensity (0: none).
        read: read-noise standard deviation in linear intensity (0: none).
        jpeg_quality: JPEG quality 1-100 (0: none).
        noise_seed: seed of the noise pattern.
    """

    exposure: float = 1.0
    wb: tuple[float, float, float] = (1.0, 1.0, 1.0)
    vignette: float = 0.0
    blur_sigma: float = 0.0
    motion_px: float = 0.0
    motion_deg: float = 0.0
    shot: float = 0.0
    read: float = 0.0
    jpeg_quality: int = 0
    noise_seed: int = 0


def sample_sensor(
    rng: np.random.Generator, effects: tuple[str, ...]
) -> tuple[SensorParams, tuple[str, ...]]:
    """Draw parameters for the selected sensor effects; returns them and the applied names.

    Every effect draws its values whether or not it is applied, so switching one effect on
    or off never changes another's values. Names that are not sensor effects are ignored.
    """
    on = {name: bool(rng.uniform() < EFFECT_P) for name in sorted(_DRAWS)}
    values = {name: _DRAWS[name](rng) for name in sorted(_DRAWS)}
    kw: dict = {}
    applied = []
    for name in ("exposure", "whitebalance", "vignette", "blur", "motion", "noise", "jpeg"):
        if name in effects and on[name]:
            kw.update(values[name])
            applied.append(name)
    return SensorParams(**kw), tuple(applied)


def _wb(rng: np.random.Generator) -> dict:
    r, b = np.exp(rng.normal(0.0, 0.12, 2))
    return {"wb": (float(b), 1.0, float(r))}


_DRAWS = {
    "exposure": lambda rng: {"exposure": float(np.exp(rng.uniform(np.log(0.45), np.log(2.0))))},
    "whitebalance": _wb,
    "vignette": lambda rng: {"vignette": float(rng.uniform(0.15, 0.55))},
    "blur": lambda rng: {"blur_sigma": float(rng.uniform(0.5, 2.0))},
    "motion": lambda rng: {
        "motion_px": float(rng.uniform(3.0, 15.0)),
        "motion_deg": float(rng.uniform(0.0, 180.0)),
    },
    "noise": lambda rng: {
        "shot": float(rng.uniform(0.0002, 0.002)),
        "read": float(rng.uniform(0.001, 0.008)),
        "noise_seed": int(rng.integers(0, 2**31 - 1)),
    },
    "jpeg": lambda rng: {"jpeg_quality": int(rng.integers(20, 86))},
}


def is_neutral(p: SensorParams) -> bool:
    """Whether ``p`` switches every effect off (the noise seed alone does nothing)."""
    return dataclasses.replace(p, noise_seed=0) == SensorParams()


def motion_kernel(length_px: float, angle_deg: float) -> np.ndarray:
    """A normalised line kernel (K, K) of ``length_px`` at ``angle_deg`` (0: horizontal)."""
    k = int(np.ceil(length_px)) | 1
    kern = np.zeros((k, k), np.float32)
    c = (k - 1) / 2.0
    a = np.radians(angle_deg)
    half = (length_px - 1) / 2.0
    for s in np.linspace(-half, half, max(2 * k, 2)):
        kern[round(c - s * np.sin(a)), round(c + s * np.cos(a))] = 1.0
    return kern / kern.sum()


def apply_sensor(image: np.ndarray, p: SensorParams) -> np.ndarray:
    """The image (H, W) or (H, W, 3) uint8 as this sensor would have recorded it.

    With neutral parameters the input is returned unchanged (the same array).
    """
    if is_neutral(p):
        return image
    lin = _DECODE[image]
    gain = np.float32(p.exposure)
    if image.ndim == 3:
        lin *= (np.asarray(p.wb, np.float32) * gain)[None, None]
    else:
        lin *= gain
    h, w = image.shape[:2]
    if p.vignette > 0:
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - (w - 1) / 2) ** 2 + (yy - (h - 1) / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
        fall = 1.0 - np.float32(p.vignette) * r2
        lin *= fall[..., None] if image.ndim == 3 else fall
    if p.blur_sigma > 0:
        lin = cv2.GaussianBlur(lin, (0, 0), p.blur_sigma, borderType=cv2.BORDER_REFLECT)
    if p.motion_px > 0:
        lin = cv2.filter2D(
            lin, -1, motion_kernel(p.motion_px, p.motion_deg), borderType=cv2.BORDER_REFLECT
        )
    if p.shot > 0 or p.read > 0:
        rng = np.random.default_rng(p.noise_seed)
        sd = np.sqrt(np.maximum(lin, 0.0) * np.float32(p.shot) + np.float32(p.read) ** 2)
        lin += sd * rng.standard_normal(lin.shape, dtype=np.float32)
    out = np.clip(lin, 0.0, 1.0) ** np.float32(1.0 / _GAMMA)
    img = np.clip(out * 255.0 + 0.5, 0, 255).astype(np.uint8)
    if p.jpeg_quality > 0:
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(p.jpeg_quality)])
        if ok:
            img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    return img
