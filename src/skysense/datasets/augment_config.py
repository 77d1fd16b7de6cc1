"""The augmentation recipe as a frozen dataclass (torch-free; ``augment.py`` builds it).

A recipe is an ordered list of albumentations transforms, each named by its albumentations
class (from ``ALLOWED_TRANSFORMS``) with its probability and keyword arguments, exactly as
albumentations 2.0.8 spells them; ``build_augmenter`` validates them strictly, so a
misspelt or 1.x-style argument (``fog_coef_lower``) is an error, not a warning.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from skysense.core.checks import Ge, Interval, checked
from skysense.core.config import load_config
from skysense.core.errors import ConfigError

#: the transforms a recipe may use: those that matter for airborne clouds (photometric:
#: brightness, contrast, gamma, hue/saturation, haze, sun flare, motion blur, noise, JPEG
#: artefacts; geometric: flips, scale, crop, small rotations) and a few helpers.
ALLOWED_TRANSFORMS = (
    "RandomBrightnessContrast",
    "RandomGamma",
    "HueSaturationValue",
    "RandomToneCurve",
    "CLAHE",
    "RandomFog",
    "RandomSunFlare",
    "RandomShadow",
    "MotionBlur",
    "GaussianBlur",
    "Defocus",
    "GaussNoise",
    "ISONoise",
    "ImageCompression",
    "ToGray",
    "HorizontalFlip",
    "Affine",
    "Rotate",
    "SafeRotate",
    "RandomScale",
    "RandomResizedCrop",
    "RandomSizedCrop",
    "RandomCrop",
    "PadIfNeeded",
    "Resize",
    "LongestMaxSize",
)


@dataclass(frozen=True)
@checked("transform")
class TransformSpec:
    """One step of a recipe.

    Attributes:
        name: the albumentations class name (one of ``ALLOWED_TRANSFORMS``).
        p: the probability it is applied.
        params: its keyword arguments (albumentations 2.0.8 names).
    """

    name: str
    p: Annotated[float, Interval(ge=0, le=1)] = 0.5
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.name not in ALLOWED_TRANSFORMS:
            raise ConfigError(
                f"unknown transform {self.name!r} (allowed: {', '.join(ALLOWED_TRANSFORMS)})"
            )
        if "p" in self.params:
            raise ConfigError(f"{self.name}: give p next to params, not inside them")


@dataclass(frozen=True)
@checked()
class AugmentConfig:
    """An augmentation recipe (``configs/augment/*.yaml``).

    Attributes:
        transforms: applied in order to the image and every instance mask together.
        min_area: px²; an instance smaller than this after the transform (cropped away,
            shrunk) is dropped, and so is each smaller piece of one that was cut in two.
        epsilon_px: Douglas–Peucker tolerance for the polygons re-traced from the masks
            (0: lossless chain compression, see ``mask_to_instances``).
    """

    transforms: tuple[TransformSpec, ...] = ()
    min_area: Annotated[float, Ge(0)] = 16.0
    epsilon_px: Annotated[float, Ge(0)] = 0.0


def default_augment_config_path() -> Path:
    """The shipped ``configs/augment/default.yaml`` (see ``skysense.core.paths``)."""
    from skysense.core.paths import config_path

    return config_path("augment/default.yaml")


def load_augment_config(path: str | Path | None = None) -> AugmentConfig:
    """Load a recipe (the default recipe when ``path`` is None); errors name key and file."""
    return load_config(default_augment_config_path() if path is None else path, AugmentConfig)
