"""``import_bag``: a ROS 1 / ROS 2 bag (sqlite3 or MCAP) into a clip folder.

The steps, each in its own module: ``plan`` picks and checks the topics before anything is
read; ``collect`` reads the bag once, writing frames into a staging folder; ``assemble``
checks the navigation samples and interpolates them to the image stamps. Problems from all
three are reported together and the staging folder is removed, so a bad bag leaves nothing;
a good one is moved into place whole (``datasets.writers.staged_output``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skysense.bags.assemble import Assembled, check_frames, frame_rows, nav_series
from skysense.bags.collect import Collected, collect
from skysense.bags.io import open_bag, skysense_metadata
from skysense.bags.mapping import Mapping, load_mapping
from skysense.bags.messages import NS, MessageError, new_typestore
from skysense.bags.plan import ImportOptions, Plan, make_plan
from skysense.bags.problems import ProblemLog
from skysense.core.errors import ConfigError, DataError
from skysense.datasets.writers import staged_output
from skysense.formats.clip import (
    ClipInfo,
    meta_csv_text,
    parse_truth,
    write_clip_header,
    write_text_atomic,
)

#: clip.yaml keys this import sets itself (a bag's recorded clip header supplies the rest)
_OWN_KEYS = ("format", "fps", "camera", "origin", "lever_arm_body", "time_origin_ns", "bag")


@dataclass
class ImportSummary:
    """What ``import_bag`` wrote.

    Attributes:
        out: the clip folder.
        frames: frames written; masks: of them with a mask.
        images: images on the image topic; thinned: of them dropped by --every / --fps.
        topics: role -> topic read.
        notes: frames left out at the ends, samples without a value.
    """

    out: Path
    frames: int
    masks: int
    images: int
    thinned: int
    topics: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def import_bag(
    bag: str | Path,
    out: str | Path,
    opts: ImportOptions | None = None,
    mapping: str | Path | None = None,
) -> ImportSummary:
    """Convert a bag into a clip (DESIGN.md "Clips"), frames at their image stamps.

    Args:
        bag: a rosbag2 folder, a .db3 or .mcap file, or a ROS 1 .bag.
        out: the clip folder to create (must not exist).
        opts: topics, conventions, thinning; defaults read a bag written by ``export_bag``.
        mapping: a mapping file for custom message types (``skysense.bags.mapping``).

    Raises:
        BagProblems: every problem found (missing topics, gaps, stamps out of order, ...),
            one per line in ``.problems``; nothing is written.
        DataError, ConfigError: an unreadable bag, an existing ``out``, a bad option file.
    """
    bag, out, opts = Path(bag), Path(out), opts or ImportOptions()
    if out.exists():
        raise DataError("exists already; choose another --out or remove it first", out)
    mp = load_mapping(mapping) if mapping is not None else Mapping()
    try:
        ts = new_typestore(mp.types)
    except MessageError as exc:
        raise ConfigError(str(exc), mapping) from exc
    reader = open_bag(bag, ts)
    try:
        log = ProblemLog(bag)
        meta = skysense_metadata(reader, bag)
        plan = make_plan(reader.topics, opts, mp, meta, log)
        if plan is None:
            log.finish()
        if log:  # read on without writing, so every problem is listed at once
            _assemble(collect(reader, plan, None, opts, log), plan, opts, meta, log)
            log.finish()
        with staged_output(out) as tmp:
            # staged_output's folder comes from mkdtemp (0o700); a clip is shared like sim's
            umask = os.umask(0)
            os.umask(umask)
            tmp.chmod(0o777 & ~umask)
            got = collect(reader, plan, tmp, opts, log)
            summary = _write(tmp, got, plan, meta, bag, *_assemble(got, plan, opts, meta, log))
        summary.out = out
        return summary
    finally:
        reader.close()


def _assemble(
    got: Collected, plan: Plan, opts: ImportOptions, meta: dict, log: ProblemLog
) -> tuple[int, Assembled, dict[int, bytes]]:
    """Check what ``collect`` found and build the rows; raises BagProblems at the end."""
    if not got.frames:
        log.add(
            f"topic {plan.image}: no image kept ({got.images} on the topic, "
            f"{got.thinned} thinned out)"
        )
        log.finish()
    t0 = int(meta["time_origin_ns"]) if "time_origin_ns" in meta else got.first_stamp
    series = nav_series(got, plan, t0, log)
    asm = frame_rows(got, plan, series, t0, int(opts.max_gap_s * NS), log)
    masks = check_frames(got, plan, asm.kept, log)
    log.finish()
    return t0, asm, masks


def _write(
    tmp: Path,
    got: Collected,
    plan: Plan,
    meta: dict,
    bag: Path,
    t0: int,
    asm: Assembled,
    masks: dict[int, bytes],
) -> ImportSummary:
    """Write the clip's files into the staging folder (frames are there already)."""
    kept = {got.frames[k].index for k in asm.kept}
    for f in got.frames:
        if f.index not in kept:
            f.path.unlink()
    if masks:
        (tmp / "masks").mkdir()
        for frame, png in masks.items():
            (tmp / "masks" / f"{frame:06d}.png").write_bytes(png)
    recorded = meta.get("clip") or {}
    extra = {k: v for k, v in recorded.items() if k not in _OWN_KEYS}
    extra["time_origin_ns"] = t0
    extra["bag"] = {
        "source": bag.name,
        "topics": {
            "image": plan.image,
            **({"mask": plan.mask} if plan.mask else {}),
            **{r: s.topic for r, s in plan.roles.items()},
        },
        "conventions": plan.conventions.label(),
    }
    info = ClipInfo(_fps(got, asm.kept, recorded), got.camera, asm.origin, plan.lever_arm, extra)
    truth = parse_truth({"clouds": meta["truth"]}, bag) if meta.get("truth") else None
    write_clip_header(tmp, info, truth)
    write_text_atomic(tmp / "meta.csv", meta_csv_text(asm.rows))
    return ImportSummary(
        tmp,
        len(asm.rows),
        len(masks),
        got.images,
        got.thinned,
        dict(extra["bag"]["topics"]),
        asm.notes,
    )


def _fps(got: Collected, kept: list[int], recorded: dict) -> float:
    """The clip's frame rate: from the kept frames' median spacing (rounded to 1e-6 Hz)."""
    stamps = np.array([got.frames[k].stamp for k in kept], np.int64)
    if len(stamps) < 2:
        return float(recorded.get("fps", 1.0))
    return round(NS / float(np.median(np.diff(stamps))), 6)
