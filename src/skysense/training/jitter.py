"""Batched photometric jitter on the training device (kornia), with an explicit generator.

Colour jitter is cheap per pixel but touches every pixel of every image; doing it on the
device after the batch is stacked keeps the CPU data loader free for geometry. The factors
are drawn from a ``torch.Generator`` seeded by the trainer from (seed, epoch, step), so runs
and resumed runs draw the same values and the global RNG is never touched.
"""

from __future__ import annotations

import torch


def photometric_jitter(
    images: torch.Tensor, strength: float, generator: torch.Generator
) -> torch.Tensor:
    """Random brightness, contrast (and for RGB saturation and hue) per image.

    Args:
        images: (B, C, H, W) float in [0, 1], C = 1 or 3 (RGB).
        strength: 0 = off; 1 = brightness +-0.2, contrast x[0.7, 1.3], saturation x[0.5, 1.5],
            hue +-0.05 rad (scaled linearly).
        generator: the source of the random factors (on the CPU).

    Returns:
        The jittered images, clamped to [0, 1].
    """
    if strength <= 0:
        return images
    from kornia import enhance

    b = images.shape[0]

    def draw(lo: float, hi: float) -> torch.Tensor:
        return (lo + (hi - lo) * torch.rand(b, generator=generator)).to(images.device, images.dtype)

    s = float(strength)
    out = enhance.adjust_brightness(images, draw(-0.2 * s, 0.2 * s), clip_output=True)
    out = enhance.adjust_contrast(out, draw(1 - 0.3 * s, 1 + 0.3 * s), clip_output=True)
    if images.shape[1] == 3:
        out = enhance.adjust_saturation(out, draw(1 - 0.5 * s, 1 + 0.5 * s))
        out = enhance.adjust_hue(out, draw(-0.05 * s, 0.05 * s))
    return out.clamp_(0, 1)
