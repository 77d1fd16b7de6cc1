"""Still datasets in the MLAD-C layout: random worlds, random airborne poses, exact labels.

Sample i is drawn from ``np.random.default_rng([seed, i])`` and its recipe alone (the style
components draw from their own streams ``[seed, i, k]``), so a dataset is the same whichever
number of processes renders it, and two runs with one seed give identical files. The recipe of
each image (``styles.plan_recipes``) is fixed before rendering; ``styles.csv`` records it with
what was drawn (docs/formats.md).

The mask of an image is its rendered cloud mask without regions smaller than
``MIN_AREA_PX``; the polygons are traced from each cloud's instance mask with the same
minimum area, so labels and masks describe the same clouds.
"""

from __future__ import annotations

import csv
import dataclasses
import io
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from skysense.core.errors import ConfigError
from skysense.core.files import staged_folder
from skysense.datasets.polygons import mask_to_polygons
from skysense.datasets.writers import write_dataset_yaml, write_sample
from skysense.geometry import Camera, Pose
from skysense.sim.grounds import make_ground
from skysense.sim.parallel import Progress, parallel_map
from skysense.sim.render import RenderResult, render
from skysense.sim.sampling import View, WorldConfig, random_view_pose
from skysense.sim.sensor import apply_sensor, sample_sensor
from skysense.sim.skyphoto import render_sky_photo
from skysense.sim.styles import Recipe, StyleSet, parse_styles, plan_recipes
from skysense.sim.stylesample import horizon_roll_deg, style_world, sun_angle_deg, whole_sky_sun

#: connected cloud regions smaller than this (px²) are neither labelled nor masked
MIN_AREA_PX = 16
CLASS_NAMES = ("cloud",)
#: the columns of styles.csv, one row per image (docs/formats.md)
STYLE_COLUMNS = (
    "stem",
    "split",
    "style",
    "ground",
    "effects",
    "sun_elevation_deg",
    "sun_angle_deg",
    "roll_deg",
)
#: stream numbers of the style components: [seed, index, stream]
_ROLL, _SUN, _GROUND, _SENSOR = 1, 2, 3, 4


@dataclass(frozen=True)
class DatasetSummary:
    """What was written: the root, image counts per split and the instance count."""

    root: Path
    train: int
    val: int
    instances: int


def sample_still(
    seed: int,
    index: int,
    size: tuple[int, int],
    channels: int = 3,
    cfg: WorldConfig | None = None,
    recipe: Recipe | None = None,
) -> tuple[RenderResult, dict]:
    """Render still ``index`` of the dataset with ``seed``: random camera, pose and world.

    The default recipe (cumulus over farmland, no effects) draws and renders exactly what
    this function did before styles existed. Each component draws from its own stream, so
    e.g. adding ``noise`` to a selection leaves the scene of every image as it was.

    Returns:
        the render (image after sensor effects; mask, instances and alpha as rendered) and
        what was drawn: camera and pose angles, ``style``, ``ground``, ``effects`` (those
        applied: scene ones first), ``sun_elevation_deg``, ``sun_angle_deg``.
    """
    recipe = recipe or Recipe()
    rng = np.random.default_rng([seed, index])
    w, h = size
    hfov = rng.uniform(40.0, 75.0)
    camera = Camera.from_fov(w, h, hfov)
    if recipe.cloud == "skyphoto":
        return _sky_photo_still(rng, seed, index, camera, hfov, channels, recipe)
    pose, alt_agl, angles = random_view_pose(rng, camera)
    if "roll" in recipe.effects:
        angles["gimbal_roll"] = horizon_roll_deg(np.random.default_rng([seed, index, _ROLL]))
        pose = Pose.from_attitude(np.zeros(3), **angles)
    world = style_world(recipe.cloud, rng, cfg or WorldConfig(), View(camera, pose, alt_agl))
    scene = ["roll"] if "roll" in recipe.effects else []
    if "sun" in recipe.effects and recipe.cloud != "backlit":  # backlit is its light
        sun = whole_sky_sun(np.random.default_rng([seed, index, _SUN]), pose)
        world = dataclasses.replace(world, lighting=sun)
        scene.insert(0, "sun")
    if recipe.ground != "farmland":
        ground = make_ground(np.random.default_rng([seed, index, _GROUND]), recipe.ground, alt_agl)
        world = dataclasses.replace(world, terrain=ground)
    result = render(world, camera, pose, 0.0, channels=channels)
    params, applied = sample_sensor(np.random.default_rng([seed, index, _SENSOR]), recipe.effects)
    result.image = apply_sensor(result.image, params)
    return result, {
        "hfov": hfov,
        "alt_agl": alt_agl,
        **angles,
        "style": recipe.cloud,
        "ground": recipe.ground,
        "effects": (*scene, *applied),
        "sun_elevation_deg": world.lighting.sun_elevation_deg,
        "sun_angle_deg": sun_angle_deg(world.lighting, pose),
    }


def _sky_photo_still(
    rng: np.random.Generator,
    seed: int,
    index: int,
    camera: Camera,
    hfov: float,
    channels: int,
    recipe: Recipe,
) -> tuple[RenderResult, dict]:
    """``sample_still`` for the sky-only ``skyphoto`` style: its own view, sun and camera;
    the recipe's ground, sun and roll do not apply, its sensor effects do."""
    result, drawn = render_sky_photo(rng, camera, channels)
    params, applied = sample_sensor(np.random.default_rng([seed, index, _SENSOR]), recipe.effects)
    result.image = apply_sensor(result.image, params)
    return result, {
        "hfov": hfov,
        "alt_agl": 0.0,
        "gimbal_roll": drawn["roll_deg"],
        "style": recipe.cloud,
        "ground": "none",
        "effects": applied,
        "sun_elevation_deg": drawn["sun_elevation_deg"],
        "sun_angle_deg": drawn["sun_angle_deg"],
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


def _write_still(job: tuple[int, str, Recipe]) -> tuple[int, dict]:
    index, split, recipe = job
    r, info = sample_still(_STATE["seed"], index, _STATE["size"], _STATE["channels"], recipe=recipe)
    polygons, mask = labels_from_instances(r.instances)
    stem = f"{index:06d}"
    write_sample(_STATE["tmp"] / split, stem, r.image, [0] * len(polygons), polygons, mask)
    row = {
        "stem": stem,
        "split": split,
        "style": info["style"],
        "ground": info["ground"],
        "effects": "+".join(info["effects"]),
        "sun_elevation_deg": f"{info['sun_elevation_deg']:.2f}",
        "sun_angle_deg": f"{info['sun_angle_deg']:.2f}",
        "roll_deg": f"{info['gimbal_roll']:.2f}",
    }
    return len(polygons), row


def styles_csv_text(rows: list[dict]) -> str:
    """styles.csv: a header of STYLE_COLUMNS and one row per image, in stem order."""
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=list(STYLE_COLUMNS), lineterminator="\n")
    wr.writeheader()
    wr.writerows(rows)
    return buf.getvalue()


def split_indices(n: int, val_frac: float, seed: int) -> list[str]:
    """The split ("train" or "val") of each of n samples: a seeded permutation, rounded."""
    n_val = round(n * val_frac)
    order = np.random.default_rng([seed, 2**31 - 1]).permutation(n)
    splits = ["train"] * n
    for i in order[:n_val]:
        splits[int(i)] = "val"
    return splits


def still_seconds(size: tuple[int, int]) -> float:
    """About how long one still of ``size`` (w, h) takes to render in one process: 0.1 s and
    2.6 us per pixel on this project's 2-core machine (sets how many workers pay off)."""
    return 0.1 + 2.6e-6 * size[0] * size[1]


def render_dataset(
    out: str | Path,
    n: int,
    size: tuple[int, int] = (800, 600),
    seed: int = 0,
    val_frac: float = 0.3,
    channels: int = 3,
    workers: int | None = None,
    progress: Progress | None = None,
    styles: StyleSet | str | None = None,
    val_styles: StyleSet | str | None = None,
) -> DatasetSummary:
    """Render n random stills into ``out`` in the MLAD-C layout with ``dataset.yaml``.

    ``styles.csv`` beside ``dataset.yaml`` records each image's style, ground and effects.

    Args:
        out: the dataset root (written aside, moved into place when complete).
        n: number of images.
        size: (width, height) in pixels.
        seed: the dataset's seed.
        val_frac: share of images in val/.
        channels: 3 (BGR colour) or 1 (grayscale, infrared-like).
        workers: processes (None: all cores).
        progress: optional progress wrapper.
        styles: what train images (and val images, unless ``val_styles``) are drawn from:
            a StyleSet or a ``--styles`` string (``styles.STYLE_INFO``); None: ``cumulus``,
            the original look, image for image.
        val_styles: what val images are drawn from (None: ``styles``); with
            ``styles.hold_out`` this makes a leave-one-style-out dataset.
    """
    if n < 1:
        raise ConfigError(f"--n must be at least 1, got {n}")
    if not 0.0 <= val_frac < 1.0:
        raise ConfigError(f"--val-frac must be in [0, 1), got {val_frac}")
    if channels not in (1, 3):
        raise ConfigError(f"--channels must be 1 or 3, got {channels}")
    if size[0] < 32 or size[1] < 32:
        raise ConfigError(f"--size must be at least 32x32, got {size[0]}x{size[1]}")
    train_sel = parse_styles(styles)
    val_sel = train_sel if val_styles is None else parse_styles(val_styles, "--val-styles")
    out = Path(out)
    with staged_folder(out, "dataset.yaml", "dataset") as tmp:
        splits = split_indices(n, val_frac, seed)
        recipes = plan_recipes(splits, train_sel, val_sel, seed)
        for split in ("train", "val"):
            for sub in ("images", "labels", "masks"):
                (tmp / split / sub).mkdir(parents=True)
        results = list(
            parallel_map(
                _write_still,
                list(zip(range(n), splits, recipes, strict=True)),
                workers,
                _init_worker,
                (str(tmp), seed, tuple(size), channels),
                progress,
                "render dataset",
                work_s=n * still_seconds(size),
            )
        )
        write_dataset_yaml(tmp, list(CLASS_NAMES), channels=channels)
        (tmp / "styles.csv").write_text(styles_csv_text([r for _, r in results]), "utf-8")
    n_val = splits.count("val")
    return DatasetSummary(out, n - n_val, n_val, int(sum(c for c, _ in results)))
