"""``skysense data check CLIP``: the clip reader's own problem list, and a summary.

There is no second parser here: ``formats.inspect_clip`` is the reader ``skysense run`` uses,
with every frame and mask decoded as well (``decode=True``), so check and run agree.
"""

from __future__ import annotations

import math
from pathlib import Path

from skysense.core.problems import Problem
from skysense.formats.clip import Clip, inspect_clip


def is_clip_path(path: str | Path) -> bool:
    """Whether a path is a clip folder (or its clip.yaml) rather than a dataset."""
    p = Path(path)
    return (
        p.name == "clip.yaml"
        or (p.is_dir() and (p / "clip.yaml").is_file())
        or (p.is_dir() and (p / "meta.csv").is_file() and (p / "frames").is_dir())
    )


def check_clip(path: str | Path) -> list[Problem]:
    """Every problem in a clip folder (or the folder of a given clip.yaml); empty when fine."""
    return list(inspect_clip(path, decode=True)[1])


def clip_summary(clip: Clip) -> list[str]:
    """Summary lines for a clip that passed the check."""
    ts = [r["t"] for r in clip.meta if math.isfinite(r.get("t", math.nan))]
    dur = (ts[-1] - ts[0]) if len(ts) > 1 else 0.0
    cam = clip.info.camera
    return [
        f"clip: {len(clip)} frames over {dur:.1f} s at {clip.info.fps:g} fps, "
        f"{cam.width}x{cam.height}",
        f"masks: {'yes' if clip.has_masks else 'no'}; truth volumes: "
        f"{len(clip.truth) if clip.truth is not None else 'none'}",
    ]
