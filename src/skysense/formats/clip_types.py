"""The clip's value types: its header, its truth volumes, and the opened clip itself."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skysense.core.errors import DataError
from skysense.formats.images import read_image, read_mask
from skysense.geometry.camera import Camera
from skysense.geometry.geodesy import GeoOrigin

FRAME_SUFFIXES = (".png", ".jpg", ".jpeg")


@dataclass(frozen=True)
class TruthCloud:
    """One ground-truth cloud volume: an axis-aligned box in the clip's NED frame (m)."""

    name: str
    center_ned: tuple[float, float, float]
    size_ned: tuple[float, float, float]

    @property
    def lo(self) -> np.ndarray:
        """The box's minimum corner (N, E, D)."""
        return np.asarray(self.center_ned) - np.asarray(self.size_ned) / 2.0

    @property
    def hi(self) -> np.ndarray:
        """The box's maximum corner (N, E, D)."""
        return np.asarray(self.center_ned) + np.asarray(self.size_ned) / 2.0

    def corners(self) -> np.ndarray:
        """The eight corners, shape (8, 3)."""
        lo, hi = self.lo, self.hi
        return np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )


@dataclass(frozen=True)
class NavAccuracy:
    """clip.yaml ``nav_accuracy`` (DESIGN.md "Clips"): the metadata pose's stated 1-sigma
    accuracy and the known image-minus-metadata clock offset, the estimator's priors.

    Attributes:
        position_m: position, per axis, metres.
        attitude_deg: roll, pitch and yaw, degrees.
        time_offset_s: known clock offset: a row's pose is that of its image's time plus this
            (0: none known; an unknown offset is what the adjustment may estimate).
    """

    position_m: float = 2.0
    attitude_deg: float = 0.1
    time_offset_s: float = 0.0


@dataclass(frozen=True)
class ClipInfo:
    """The contents of ``clip.yaml`` (``nav_accuracy``: the defaults where the file has none)."""

    fps: float
    camera: Camera
    origin: GeoOrigin
    lever_arm_body: tuple[float, float, float] = (0.0, 0.0, 0.0)
    extra: dict = field(default_factory=dict)
    nav_accuracy: NavAccuracy = field(default_factory=NavAccuracy)


@dataclass
class Clip:
    """A clip on disk: its header, metadata rows and optional truth.

    Frames and masks are read lazily (``read_frame``, ``read_mask``); ``read_clip`` has checked
    every file's header already, so a long clip opens fast and a bad frame is found at once.
    """

    root: Path
    info: ClipInfo
    meta: list[dict[str, float]]
    truth: list[TruthCloud] | None

    def __len__(self) -> int:
        return len(self.meta)

    def frame_path(self, frame: int) -> Path | None:
        """The image file of frame number ``frame`` (any accepted suffix), or None if absent."""
        return find_image(self.root / "frames", frame)

    def mask_path(self, frame: int) -> Path | None:
        """The ground-truth mask file of frame ``frame``, or None if the clip has none."""
        return find_image(self.root / "masks", frame)

    def read_frame(self, frame: int) -> np.ndarray:
        """Frame number ``frame``, read by ``formats.images.read_image`` (8-bit, 1 or 3 channels).

        Raises:
            DataError: the file is missing or unreadable, naming it.
        """
        path = self.frame_path(frame)
        if path is None:
            raise DataError(f"frames/{frame:06d}.png|jpg missing", self.root / "frames")
        return read_image(path)

    def read_mask(self, frame: int) -> np.ndarray | None:
        """The (H, W) bool truth mask of frame ``frame``, or None where the clip has none."""
        path = self.mask_path(frame)
        return None if path is None else read_mask(path)

    @property
    def has_masks(self) -> bool:
        """Whether the clip has a ``masks/`` folder."""
        return (self.root / "masks").is_dir()

    def rows(self) -> Iterator[dict[str, float]]:
        """The meta.csv rows in order."""
        yield from self.meta


def find_image(folder: Path, frame: int) -> Path | None:
    """The file of frame number ``frame`` in ``folder`` (any accepted suffix), or None.

    A broken symlink counts as found, so that the reader can name it.
    """
    for suffix in FRAME_SUFFIXES:
        p = folder / f"{frame:06d}{suffix}"
        if p.is_file() or p.is_symlink():
            return p
    return None
