"""Finding a dataset's files: which layout a path is, and which image goes with which label/mask.

The layouts (DESIGN.md "Segmentation datasets"):

- ``yaml``: a dataset yaml (given, or found at the root); its split entries are folders
  (``train/images`` or ``train``) or ``.txt`` image lists. Labels live in the sibling
  ``labels/`` folder of an ``images/`` folder (Ultralytics' rule), masks in ``masks/``.
- ``splits``: ``train/`` and/or ``val/`` folders with ``images/``, ``labels/``, ``masks/`` but
  no yaml (one class, ``cloud``).
- ``pairs``: ``images/`` with ``masks/`` and/or ``labels/`` at the root and no split
  (``full_hd_mladc``, MLSD-C); split on the fly with ``split_indices``.
- ``coco``: ``annotations/instances_SPLIT.json`` (what ``data convert --to coco`` writes, or
  COCO's own layout); see ``datasets.coco``.
- ``gtmaps``: the ground-based sky photograph sets as their authors publish them, with no
  split: ``images/`` and a ground-truth folder (``GT_DIRS``, first found): SWIMSEG, SWINSEG
  and SWINySEG use ``GTmaps/NNNN_GT.png`` (255 cloud, 0 sky; SWINySEG's ``d0001`` /
  ``n0001`` stems pair the same way); HYTA (github.com/Soumyabrata/HYTA) uses ``2GT/``
  with JPEG maps ``B1_GT.jpg`` (its ``3GT/`` three-level maps are not read; the copy the
  authors' own scripts read, ``HYTA+GT/``, names the folder ``GT/``). A map pairs with the
  image whose stem is the map's without the ``_GT`` suffix (any case). A ``masks/`` folder
  wins over a ground-truth folder (that is a ``pairs`` layout). Split on the fly like pairs.

Any layout may have a ``metadata.csv`` at its root (``datasets.metadata``): each entry then
carries its row in ``Entry.meta``, so that a split can keep a day's images together.

Only directory listings (and that small csv) are read here, never an image, so opening a
5,488-image dataset takes milliseconds.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from skysense.core.errors import DataError
from skysense.core.problems import Problem
from skysense.datasets import coco
from skysense.datasets.dsyaml import DatasetYaml, find_dataset_yaml, read_dataset_yaml
from skysense.datasets.metadata import METADATA_NAME, Metadata, match_rows, read_metadata
from skysense.formats.images import IMAGE_SUFFIXES

DEFAULT_NAMES = ("cloud",)
#: ground-truth folders of the published photograph sets, in the order they are looked for.
GT_DIRS = ("GTmaps", "2GT", "GT")
GT_SUFFIX = "_GT"  #: removed (any case) from a ground-truth map's stem to find its image
#: layouts with no split on disk: split on the fly (``split_indices``).
UNSPLIT_KINDS = ("pairs", "gtmaps")


@dataclass(frozen=True)
class Entry:
    """One image and the files that label it."""

    stem: str
    split: str
    image: Path
    label: Path | None = None
    mask: Path | None = None
    coco: tuple[Path, int] | None = None  #: (instances JSON, image id) for the COCO layout
    #: the image's metadata.csv row (column -> value), where the dataset has one
    meta: dict[str, str] | None = field(default=None, hash=False)


@dataclass
class Source:
    """One image folder (or image list) with its label and mask folders, as found on disk."""

    split: str
    where: Path
    label_dir: Path | None = None
    mask_dir: Path | None = None
    mask_suffix: str = ""  #: stripped from mask stems before pairing (``_GT`` for GT maps)
    entries: list[Entry] = field(default_factory=list)
    duplicates: list[tuple[Path, Path]] = field(default_factory=list)  # (kept, also present)
    orphan_labels: list[Path] = field(default_factory=list)
    orphan_masks: list[Path] = field(default_factory=list)


@dataclass
class Layout:
    """What a dataset path holds.

    Attributes:
        kind: ``"yaml"``, ``"splits"``, ``"pairs"``, ``"gtmaps"`` or ``"coco"``.
        root: the dataset folder.
        names: the class names.
        channels: the declared channel count (yaml ``channels``), or None.
        yaml: the parsed yaml, for the ``yaml`` kind.
        sources: the image sources, each with its split (``"all"`` for pairs).
        problems: structural problems (missing split folders, yaml entries that do not exist).
        notes: remarks for the user.
        cloud_value, ignore_value: the yaml's mask values (None: nonzero is cloud, nothing
            ignored); ``open_dataset`` may be given them for a layout without yaml.
        metadata: the parsed ``metadata.csv`` at the root, or None.
    """

    kind: str
    root: Path
    names: tuple[str, ...]
    channels: int | None
    yaml: DatasetYaml | None
    sources: list[Source]
    problems: list[Problem] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    cloud_value: int | None = None
    ignore_value: int | None = None
    metadata: Metadata | None = None

    @property
    def unsplit(self) -> bool:
        """Whether the files have no split on disk (pairs, gtmaps): split on the fly."""
        return self.kind in UNSPLIT_KINDS

    def entries(self, split: str = "all") -> list[Entry]:
        """Entries of one split (``"all"``: every source's), in a stable order."""
        return [e for s in self.sources if split in ("all", s.split) for e in s.entries]


def _strip_suffix(stem: str, suffix: str) -> str:
    if suffix and len(stem) > len(suffix) and stem.lower().endswith(suffix.lower()):
        return stem[: -len(suffix)]
    return stem


def _files_by_stem(
    folder: Path | None, suffixes: Iterable[str], strip: str = ""
) -> dict[str, list[Path]]:
    out: dict[str, list[Path]] = {}
    if folder is None or not folder.is_dir():
        return out
    suffixes = tuple(suffixes)
    with os.scandir(folder) as it:
        for de in it:
            # a broken symlink is kept, so that reading it names it instead of skipping it
            dangling = de.is_symlink() and not os.path.exists(de.path)
            if de.name.startswith(".") or not (de.is_file() or dangling):
                continue
            p = Path(de.path)
            if p.suffix.lower() in suffixes:
                out.setdefault(_strip_suffix(p.stem, strip), []).append(p)
    for v in out.values():
        v.sort()
    return out


def scan_folder(
    split: str,
    image_dir: Path,
    label_dir: Path | None,
    mask_dir: Path | None,
    mask_suffix: str = "",
) -> Source:
    """Pair the files of one image folder with its label and mask folders by stem.

    ``mask_suffix`` (``"_GT"``) is removed from mask stems first, so ``GTmaps/0001_GT.png``
    pairs with ``images/0001.png``.
    """
    images = _files_by_stem(image_dir, IMAGE_SUFFIXES)
    labels = _files_by_stem(label_dir, (".txt",))
    masks = _files_by_stem(mask_dir, IMAGE_SUFFIXES, mask_suffix)
    src = Source(
        split,
        image_dir,
        label_dir if label_dir is not None and label_dir.is_dir() else None,
        mask_dir if mask_dir is not None and mask_dir.is_dir() else None,
        mask_suffix,
    )
    for stem in sorted(images):
        files = images[stem]
        src.duplicates.extend((files[0], f) for f in files[1:])
        mfiles = masks.get(stem, [])
        src.duplicates.extend((mfiles[0], f) for f in mfiles[1:])
        label = labels.get(stem, [None])[0]
        src.entries.append(Entry(stem, split, files[0], label, mfiles[0] if mfiles else None))
    src.orphan_labels = [labels[s][0] for s in sorted(labels) if s not in images]
    src.orphan_masks = [masks[s][0] for s in sorted(masks) if s not in images]
    return src


def _sibling(path: Path, old: str, new: str) -> Path | None:
    parts = list(path.parts)
    for i in range(len(parts) - 2, -1, -1):
        if parts[i] == old:
            parts[i] = new
            return Path(*parts)
    return None


def _scan_list(split: str, list_file: Path) -> Source:
    """An Ultralytics ``.txt`` image list: one image path per line, relative to its folder."""
    src = Source(split, list_file)
    try:
        lines = list_file.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"cannot read image list: {exc}", list_file) from exc
    for line in lines:
        line = line.strip()
        if not line:
            continue
        img = Path(line)
        img = img if img.is_absolute() else list_file.parent / img
        label = _sibling(img, "images", "labels")
        label = label.with_suffix(".txt") if label is not None else img.with_suffix(".txt")
        mask = None
        mask_like = _sibling(img, "images", "masks")
        if mask_like is not None:
            found = [
                mask_like.with_suffix(s)
                for s in IMAGE_SUFFIXES
                if mask_like.with_suffix(s).is_file()
            ]
            mask = found[0] if found else None
        src.entries.append(Entry(img.stem, split, img, label if label.is_file() else None, mask))
    return src


def find_gt_dir(root: Path) -> Path | None:
    """The first of ``GT_DIRS`` that is a folder in ``root``, or None."""
    return next((root / n for n in GT_DIRS if (root / n).is_dir()), None)


def _scan_images_dir(split: str, image_dir: Path) -> Source:
    """``images/`` with its sibling ``labels/`` and ``masks/`` (or, without masks/, GT maps)."""
    parent = image_dir.parent
    gt = None if (parent / "masks").is_dir() else find_gt_dir(parent)
    if gt is not None:
        return scan_folder(split, image_dir, parent / "labels", gt, GT_SUFFIX)
    return scan_folder(split, image_dir, parent / "labels", parent / "masks")


def _scan_split_dir(split: str, d: Path) -> Source:
    image_dir = d / "images" if (d / "images").is_dir() else d
    if image_dir.name == "images":
        return _scan_images_dir(split, image_dir)
    return scan_folder(split, image_dir, image_dir, None)


def _from_yaml(yaml_path: Path) -> Layout:
    y = read_dataset_yaml(yaml_path)
    layout = Layout("yaml", yaml_path.parent, y.names, y.channels, y, [], notes=list(y.notes),
                    cloud_value=y.cloud_value, ignore_value=y.ignore_value)
    for split, entries in y.splits.items():
        for p in entries:
            if p.is_file() and p.suffix.lower() == ".txt":
                layout.sources.append(_scan_list(split, p))
            elif p.is_dir():
                layout.sources.append(_scan_split_dir(split, p))
            else:
                layout.problems.append(Problem(yaml_path, f"{split}: {p} does not exist"))
    return layout


def _from_coco(root: Path) -> Layout:
    """One source per instances JSON; an image record without its file is a problem."""
    indexes = [coco.read_index(f) for f in coco.annotation_files(root)]
    names = indexes[0].names or DEFAULT_NAMES
    layout = Layout("coco", root, names, None, None, [])
    for ix in indexes:
        layout.problems.extend(ix.problems)
        if ix.names != indexes[0].names:
            layout.problems.append(Problem(ix.file, f"categories {list(ix.names)} differ from "
                                           f"{indexes[0].file.name}'s {list(names)}"))
        src = Source(ix.split, ix.file)
        split_name = ix.file.stem[len("instances_"):]
        for image_id, im in sorted(ix.images.items(), key=lambda kv: str(kv[1]["file_name"])):
            img = coco.find_image(root, split_name, str(im["file_name"]))
            if img is None:
                layout.problems.append(Problem(ix.file, f"image {im['file_name']!r} "
                                               f"(id {image_id}) not found"))
                continue
            src.entries.append(Entry(img.stem, ix.split, img, coco=(ix.file, image_id)))
        layout.sources.append(src)
    return layout


def _gtmaps_layout(root: Path, gt: Path) -> Layout:
    layout = Layout("gtmaps", root, DEFAULT_NAMES, None, None,
                    [scan_folder("all", root / "images", root / "labels", gt, GT_SUFFIX)])
    others = [n for n in (*GT_DIRS, "3GT") if n != gt.name and (root / n).is_dir()]
    if others:
        layout.notes.append(f"ground truth read from {gt.name}/; {', '.join(others)} not read")
    return layout


def _detect(path: Path) -> Layout:
    if path.is_file():
        if path.suffix.lower() not in (".yaml", ".yml"):
            raise DataError("expected a dataset folder or a dataset yaml", path)
        if path.name == "clip.yaml":
            raise DataError(
                "this is a clip, not a dataset (skysense data check accepts both)", path
            )
        return _from_yaml(path)
    if (path / "clip.yaml").is_file():
        raise DataError("this is a clip (clip.yaml), not a dataset", path)
    yaml_path = find_dataset_yaml(path)
    if yaml_path is not None:
        return _from_yaml(yaml_path)
    if coco.annotation_files(path):
        return _from_coco(path)
    splits = [s for s in ("train", "val") if (path / s).is_dir()]
    if splits:
        layout = Layout(
            "splits",
            path,
            DEFAULT_NAMES,
            None,
            None,
            [_scan_split_dir(s, path / s) for s in splits],
        )
        layout.notes.append("no dataset yaml: one class, 'cloud'")
        return layout
    if (path / "images").is_dir():
        gt = find_gt_dir(path)
        if gt is not None and not (path / "masks").is_dir():
            return _gtmaps_layout(path, gt)
        src = scan_folder("all", path / "images", path / "labels", path / "masks")
        return Layout("pairs", path, DEFAULT_NAMES, None, None, [src])
    raise DataError(
        "no dataset here: expected a dataset yaml, train/ and val/ folders, "
        f"or images/ with masks/, labels/ or a ground-truth folder ({', '.join(GT_DIRS)})",
        path,
    )


def _attach_metadata(layout: Layout) -> None:
    """Give each entry its metadata.csv row; unreadable rows and orphans become problems."""
    file = layout.root / METADATA_NAME
    if not file.is_file():
        return
    meta = read_metadata(file)
    layout.metadata = meta
    layout.problems.extend(meta.problems)
    stems = {e.stem for s in layout.sources for e in s.entries}
    found, orphans = match_rows(meta, sorted(stems))
    layout.problems.extend(orphans)
    for src in layout.sources:
        src.entries = [
            replace(e, meta=meta.rows[found[e.stem]]) if e.stem in found else e
            for e in src.entries
        ]
    missing = sorted(stems - set(found))
    if missing and meta.rows:
        layout.notes.append(f"{len(missing)} image(s) without a {METADATA_NAME} row "
                            f"(first: {missing[0]})")


def resolve_layout(path: str | Path) -> Layout:
    """Find out what a dataset path is and list its files (no image is read).

    Args:
        path: a dataset yaml, a folder with one, a ``train/``/``val/`` folder, a pair
            folder (``images/`` + ``masks/`` and/or ``labels/``), or a published photograph
            set (``images/`` + ``GTmaps/``, ``2GT/`` or ``GT/``; see the module docstring).

    Raises:
        DataError: the path does not exist, is a clip, or holds no known layout; a bad yaml.
    """
    path = Path(path)
    if not path.exists():
        raise DataError("not found", path)
    layout = _detect(path)
    _attach_metadata(layout)
    return layout


def split_indices(n: int, val_frac: float, seed: int) -> np.ndarray:
    """A deterministic train/val assignment: a bool array, True = validation.

    ``round(n * val_frac)`` items go to validation, chosen by a permutation from
    ``np.random.default_rng(seed)``; callers pass items in a stable (sorted) order, so the
    same files, fraction and seed always give the same split.
    """
    if not 0.0 <= val_frac <= 1.0:
        raise DataError(f"val_frac must be in [0, 1], got {val_frac}")
    is_val = np.zeros(n, bool)
    n_val = round(n * val_frac)
    is_val[np.random.default_rng(seed).permutation(n)[:n_val]] = True
    return is_val
