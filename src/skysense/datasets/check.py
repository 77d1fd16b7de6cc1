"""``skysense data check`` for datasets: every problem, each with its file (and line).

What is checked (issue 3): unreadable or truncated images (and masks), an image without
label or mask (or without its label where the split has ``labels/``, without its mask where
it has ``masks/``), a label or mask without an image, a mask of another size than its
image, polygons with an odd coordinate count or fewer than three points, coordinates outside
[0, 1] beyond ``COORD_TOLERANCE``, class ids not in ``names``, zero-area polygons, yaml
entries that do not exist, and duplicate stems within a folder (``a.png`` next to ``a.jpg``:
which one is labelled?). Same stems in train and val are not flagged: several tools number
each split from zero. Photograph sets (``gtmaps``): a GT map without its image, an image
without its GT map, a map of the wrong size; a ``metadata.csv`` that does not parse or has a
row naming no image. Mask values (``cloud_value`` / ``ignore_value``) that the masks cannot
hold (a JPEG mask, 300 in an 8-bit mask) are problems too.

Images are decoded in a small thread pool (OpenCV releases the GIL), so checking MLAD-C
takes about a minute on two cores.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from skysense.core.errors import DataError
from skysense.core.problems import Problem
from skysense.datasets.labels import read_label_text, scan_labels
from skysense.datasets.layout import Entry, Layout, Source, resolve_layout
from skysense.datasets.loader import coco_instances, mask_values
from skysense.datasets.polygons import denormalize_polygon, mask_to_instances, polygons_to_mask
from skysense.formats.images import read_image, read_mask_values


@dataclass
class CheckReport:
    """The outcome of a dataset check.

    Attributes:
        problems: everything wrong, in file order.
        images: images checked.
        instances: instances (label polygons, or mask components where there is no label).
        cloud_px, total_px: cloud and total pixels (for the cloud pixel fraction).
        ignored_px: pixels of the ``ignore_value`` (cloud_px does not count them).
        sizes: ``"WxH"`` -> image count.
        channels: channel count -> image count.
        splits: split -> image count.
        kind: the layout kind; notes: remarks (fallbacks taken).
    """

    problems: list[Problem] = field(default_factory=list)
    images: int = 0
    instances: int = 0
    cloud_px: int = 0
    total_px: int = 0
    ignored_px: int = 0
    sizes: Counter = field(default_factory=Counter)
    channels: Counter = field(default_factory=Counter)
    splits: Counter = field(default_factory=Counter)
    kind: str = ""
    notes: list[str] = field(default_factory=list)

    @property
    def cloud_fraction(self) -> float:
        """Cloud pixels over all pixels (0 for an empty dataset)."""
        return self.cloud_px / self.total_px if self.total_px else 0.0

    def summary_lines(self) -> list[str]:
        """The human summary printed when the check passes."""
        sizes = ", ".join(f"{s} ({n})" for s, n in self.sizes.most_common(5))
        more = f" and {len(self.sizes) - 5} more" if len(self.sizes) > 5 else ""
        chans = ", ".join(f"{c}-channel ({n})" for c, n in sorted(self.channels.items()))
        splits = ", ".join(f"{s} {n}" for s, n in self.splits.items())
        ignored = (f"; ignored pixel fraction: {self.ignored_px / self.total_px:.3f}"
                   if self.ignored_px and self.total_px else "")
        return [
            f"layout: {self.kind}; images: {self.images} ({splits})",
            f"instances: {self.instances}; cloud pixel fraction: {self.cloud_fraction:.3f}"
            f"{ignored}",
            f"sizes: {sizes}{more}; {chans}",
        ] + [f"note: {n}" for n in self.notes]


@dataclass
class _EntryResult:
    problems: list[Problem]
    size: tuple[int, int] | None = None
    channels: int | None = None
    instances: int = 0
    cloud_px: int = 0
    ignored_px: int = 0


def _pairing_problems(entry: Entry, src: Source) -> list[Problem]:
    if entry.coco is not None:
        return []
    if entry.mask is None and src.mask_suffix and src.mask_dir is not None:
        return [Problem(entry.image, f"image without GT map: no "
                        f"{entry.stem}{src.mask_suffix}.* in {src.mask_dir}")]
    if entry.label is None and entry.mask is None:
        return [Problem(entry.image, "image without label or mask")]
    if entry.label is None and src.label_dir is not None:
        return [Problem(entry.image, f"no label file {entry.stem}.txt in {src.label_dir}")]
    if entry.mask is None and src.mask_dir is not None:
        return [Problem(entry.image, f"no mask {entry.stem}.* in {src.mask_dir}")]
    return []


def _read_checked_mask(
    entry: Entry, size: tuple[int, int] | None, res: _EntryResult, values: tuple
):
    """The entry's (cloud, ignore) maps, or None (unreadable, or not at its image's size)."""
    try:
        mask, ignore = read_mask_values(entry.mask, *values)
    except DataError as exc:
        res.problems.append(Problem(entry.mask, exc.message))
        return None
    if size is not None and mask.shape != (size[1], size[0]):
        res.problems.append(
            Problem(
                entry.mask,
                f"mask is {mask.shape[1]}x{mask.shape[0]} but its image "
                f"{entry.image.name} is {size[0]}x{size[1]}",
            )
        )
        return None
    if ignore is not None:
        res.ignored_px = int(ignore.sum())
    return mask


def _check_entry(entry: Entry, src: Source, num_classes: int, values: tuple) -> _EntryResult:
    res = _EntryResult([])
    try:
        img = read_image(entry.image)
        res.size, res.channels = (img.shape[1], img.shape[0]), (1 if img.ndim == 2 else 3)
    except DataError as exc:
        res.problems.append(Problem(entry.image, exc.message))
    res.problems.extend(_pairing_problems(entry, src))
    polys = None
    if entry.label is not None:
        try:
            insts, probs = scan_labels(read_label_text(entry.label), entry.label, num_classes)
            res.problems.extend(probs)
            res.instances = len(insts)
            if res.size is not None:
                polys = [denormalize_polygon(i.points, *res.size) for i in insts]
        except DataError as exc:
            res.problems.append(Problem(entry.label, exc.message))
    if entry.coco is not None and res.size is not None:
        try:
            masks = coco_instances(entry, (res.size[1], res.size[0]))[0]
            res.instances, res.cloud_px = len(masks), int(masks.any(axis=0).sum())
        except DataError as exc:
            res.problems.append(Problem(exc.path or entry.image, exc.message))
    mask = _read_checked_mask(entry, res.size, res, values) if entry.mask is not None else None
    if mask is not None:
        res.cloud_px = int(mask.sum())
        if entry.label is None:
            res.instances = len(mask_to_instances(mask)[1])
    elif polys is not None and res.size is not None:
        res.cloud_px = int(polygons_to_mask(polys, res.size[1], res.size[0]).sum())
    return res


def _structure_problems(layout: Layout) -> list[Problem]:
    problems = list(layout.problems)
    for src in layout.sources:
        for kept, dup in src.duplicates:
            problems.append(Problem(dup, f"duplicate stem '{kept.stem}' (also {kept.name})"))
        problems.extend(Problem(p, "label without image") for p in src.orphan_labels)
        what = "GT map" if src.mask_suffix else "mask"
        problems.extend(Problem(p, f"{what} without image") for p in src.orphan_masks)
        if not src.entries:
            problems.append(Problem(src.where, f"{src.split}: no images"))
    return problems


def inspect_dataset(
    path: str | Path,
    progress: Callable | None = None,
    workers: int = 4,
    *,
    cloud_value: int | None = None,
    ignore_value: int | None = None,
) -> CheckReport:
    """Check a dataset and gather its summary.

    Args:
        path: anything ``open_dataset`` accepts.
        progress: optional wrapper ``progress(iterable, total=...)`` (a progress bar).
        workers: decoding threads.
        cloud_value: the mask value that is cloud, for a layout without yaml (as open_dataset).
        ignore_value: the mask value that counts in no metric, likewise.

    Returns:
        The report; ``report.problems`` is empty when the dataset is fine.
    """
    report = CheckReport()
    try:
        layout = resolve_layout(path)
        values = mask_values(layout, cloud_value, ignore_value)
    except DataError as exc:
        report.problems.append(Problem(exc.path or Path(path), exc.message))
        return report
    report.kind, report.notes = layout.kind, list(layout.notes)
    report.problems.extend(_structure_problems(layout))
    jobs = [(e, s) for s in layout.sources for e in s.entries]
    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        results = pool.map(
            lambda job: _check_entry(job[0], job[1], len(layout.names), values), jobs
        )
        if progress is not None:
            results = progress(results, total=len(jobs))
        for (entry, _), res in zip(jobs, results, strict=True):
            report.problems.extend(res.problems)
            report.images += 1
            report.splits[entry.split] += 1
            report.instances += res.instances
            report.cloud_px += res.cloud_px
            report.ignored_px += res.ignored_px
            if res.size is not None:
                report.sizes[f"{res.size[0]}x{res.size[1]}"] += 1
                report.channels[res.channels] += 1
                report.total_px += res.size[0] * res.size[1]
    return report


def check_dataset(path: str | Path) -> list[Problem]:
    """Every problem in a dataset (empty when it is fine); training refuses a dataset with any.

    Examples:
        >>> for p in check_dataset("synth"): print(p)  # doctest: +SKIP
        synth/train/labels/000003.txt:2: odd number of coordinates (7); expected x y pairs
    """
    return inspect_dataset(path).problems


def first_problems(problems: list[Problem], n: int = 5) -> str:
    """The first ``n`` problems as one message (for errors that refuse a dataset)."""
    shown = "; ".join(str(p) for p in problems[:n])
    more = f" (and {len(problems) - n} more; run skysense data check)" if len(problems) > n else ""
    return f"{len(problems)} problem(s): {shown}{more}"
