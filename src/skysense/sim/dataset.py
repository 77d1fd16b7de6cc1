"""Still datasets in the MLAD-C layout: random worlds, random airborne poses, exact labels.

Sample i is drawn from ``np.random.default_rng([seed, i])`` alone, so a dataset is the same
whichever number of processes renders it, and two runs with one seed give identical files.
The mask of an image is its rendered cloud mask without regions smaller than
``MIN_AREA_PX``; the polygons are traced from each cloud's instance mask with the same
minimum area, so labels and masks describe the same clouds.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from skysense.core.errors import ConfigError
from skysense.datasets.polygons import mask_to_polygons
from skysense.datasets.writers import write_dataset_yaml, write_sample
from skysense.geometry import Camera
from skysense.sim.parallel import Progress, move_into_place, parallel_map, staging_dir
from skysense.sim.render import RenderResult, render
from skysense.sim.sampling import View, WorldConfig, random_view_pose, sample_world

#: connected cloud regions smaller than this (px²) are neither labelled nor masked
MIN_AREA_PX = 16
CLASS_NAMES = ("cloud",)


@dataclass(frozen=True)
class DatasetSummary:
    """What was written: the root, image counts per split and the instance count."""

    root: Path
    train: int
    val: int
    instances: int


def sample_still(
    seed: int, index: int, size: tuple[int, int], channels: int = 3, cfg: WorldConfig | None = None
) -> tuple[RenderResult, dict]:
    """Render still ``index`` of the dataset with ``seed``: random camera, pose and world."""
    rng = np.random.default_rng([seed, index])
    w, h = size
    hfov = rng.uniform(40.0, 75.0)
    camera = Camera.from_fov(w, h, hfov)
    pose, alt_agl, angles = random_view_pose(rng, camera)
    world = sample_world(rng, cfg or WorldConfig(), View(camera, pose, ground_d=alt_agl))
    return render(world, camera, pose, 0.0, channels=channels), {
        "hfov": hfov,
        "alt_agl": alt_agl,
        **angles,
    }


def labels_from_instances(instances: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Polygons (pixel coordinates) of every instance and the matching binary mask.

    Each instance's connected regions of at least MIN_AREA_PX become polygons; the mask is
    the union of those same regions (holes kept), so the two views agree.
    """
    polygons: list[np.ndarray] = []
    mask = np.zeros(instances.shape, bool)
    for k in np.unique(instances):
        if k == 0:
            continue
        m = (instances == k).astype(np.uint8)
        _n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        big = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= MIN_AREA_PX) + 1
        if len(big) == 0:
            continue
        keep = np.isin(lab, big)
        polys = mask_to_polygons(keep, min_area=MIN_AREA_PX * 0.5, epsilon_px=0.7)
        if polys:
            polygons.extend(polys)
            mask |= keep
    return polygons, mask


_STATE: dict = {}


def _init_worker(tmp: str, seed: int, size: tuple[int, int], channels: int) -> None:
    _STATE.update(tmp=Path(tmp), seed=seed, size=size, channels=channels)


def _write_still(job: tuple[int, str]) -> int:
    index, split = job
    r, _ = sample_still(_STATE["seed"], index, _STATE["size"], _STATE["channels"])
    polygons, mask = labels_from_instances(r.instances)
    write_sample(
        _STATE["tmp"] / split, f"{index:06d}", r.image, [0] * len(polygons), polygons, mask
    )
    return len(polygons)


def split_indices(n: int, val_frac: float, seed: int) -> list[str]:
    """The split ("train" or "val") of each of n samples: a seeded permutation, rounded."""
    n_val = round(n * val_frac)
    order = np.random.default_rng([seed, 2**31 - 1]).permutation(n)
    splits = ["train"] * n
    for i in order[:n_val]:
        splits[int(i)] = "val"
    return splits


def render_dataset(
    out: str | Path,
    n: int,
    size: tuple[int, int] = (800, 600),
    seed: int = 0,
    val_frac: float = 0.3,
    channels: int = 3,
    workers: int | None = None,
    progress: Progress | None = None,
) -> DatasetSummary:
    """Render n random stills into ``out`` in the MLAD-C layout with ``dataset.yaml``.

    Args:
        out: the dataset root (written aside, moved into place when complete).
        n: number of images.
        size: (width, height) in pixels.
        seed: the dataset's seed.
        val_frac: share of images in val/.
        channels: 3 (BGR colour) or 1 (grayscale, infrared-like).
        workers: processes (None: all cores).
        progress: optional progress wrapper.
    """
    if n < 1:
        raise ConfigError(f"--n must be at least 1, got {n}")
    if not 0.0 <= val_frac < 1.0:
        raise ConfigError(f"--val-frac must be in [0, 1), got {val_frac}")
    if channels not in (1, 3):
        raise ConfigError(f"--channels must be 1 or 3, got {channels}")
    if size[0] < 32 or size[1] < 32:
        raise ConfigError(f"--size must be at least 32x32, got {size[0]}x{size[1]}")
    out = Path(out)
    tmp = staging_dir(out, "dataset.yaml")
    try:
        splits = split_indices(n, val_frac, seed)
        for split in ("train", "val"):
            for sub in ("images", "labels", "masks"):
                (tmp / split / sub).mkdir(parents=True)
        counts = list(
            parallel_map(
                _write_still,
                list(enumerate(splits)),
                workers,
                _init_worker,
                (str(tmp), seed, tuple(size), channels),
                progress,
                "render dataset",
            )
        )
        write_dataset_yaml(tmp, list(CLASS_NAMES), channels=channels)
        move_into_place(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    n_val = splits.count("val")
    return DatasetSummary(out, n - n_val, n_val, int(sum(counts)))
