"""Where the shipped configuration files are, for a source checkout and an installed package."""

from __future__ import annotations

import os
from pathlib import Path

from skysense.core.errors import ConfigError, ModelFormatError

#: ``configs/`` of a source checkout (src/skysense/core/paths.py -> repository root).
REPO_CONFIGS = Path(__file__).resolve().parents[3] / "configs"
#: the copy shipped inside the package, for installs that are not a source checkout.
PACKAGE_CONFIGS = Path(__file__).resolve().parents[1] / "configs"
#: The segmentation model shipped in the package, trained by ``skysense train`` on
#: ``skysense sim`` data (recipe configs/train/demo.yaml; README, "The shipped model").
SHIPPED_MODEL = Path(__file__).resolve().parents[1] / "assets" / "skysense-cloud.onnx"


def shipped_model() -> Path:
    """The shipped model's path (what ``skysense demo`` and ``skysense run`` use by default).

    Raises:
        ModelFormatError: this install lacks it.
    """
    if not SHIPPED_MODEL.is_file():
        raise ModelFormatError("the shipped model is missing from this install; give --model",
                               SHIPPED_MODEL)
    return SHIPPED_MODEL


def config_dirs() -> list[Path]:
    """Folders searched for shipped configs, first match wins: $SKYSENSE_CONFIGS, ./configs,
    the checkout's configs/, the package's copy."""
    dirs = []
    env = os.environ.get("SKYSENSE_CONFIGS")
    if env:
        dirs.append(Path(env))
    dirs += [Path.cwd() / "configs", REPO_CONFIGS, PACKAGE_CONFIGS]
    # in a checkout the package's copy is a link to the repository's: list each folder once
    unique = {d.resolve(): d for d in reversed(dirs) if d.is_dir()}
    return [d for d in dirs if d.is_dir() and unique.get(d.resolve()) is d]


def config_path(relative: str) -> Path:
    """A shipped config by its path under ``configs/`` (``"train/demo.yaml"``).

    Raises:
        ConfigError: no searched folder has it; the message lists where it looked.
    """
    for d in config_dirs():
        p = d / relative
        if p.is_file():
            return p
    looked = ", ".join(str(d) for d in config_dirs()) or "no configs folder found"
    raise ConfigError(f"shipped config '{relative}' not found (looked in: {looked})")


def known_configs(subdir: str) -> list[str]:
    """The names (stems) of the shipped configs under ``configs/SUBDIR``, for error messages."""
    return sorted({p.stem for d in config_dirs() for p in (d / subdir).glob("*.yaml")})
