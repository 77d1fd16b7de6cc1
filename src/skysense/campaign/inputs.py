"""The input hash of a run: what decides its result (clip, resolved config, model, options).

A re-run campaign skips a finished run whose hash is unchanged. The clip's small files
(clip.yaml, meta.csv, truth.yaml) are hashed by content; its frames and masks by name, size
and modification time, so a campaign of 200 flights does not read every image again to find
that nothing changed (copying a clip without keeping times makes its runs run again).
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import lru_cache
from pathlib import Path

from skysense.campaign.expand import RunSpec
from skysense.campaign.spec import RunOptions
from skysense.core.config import dump_config
from skysense.inference.config import PipelineConfig

CLIP_TEXT_FILES = ("clip.yaml", "meta.csv", "truth.yaml")
CLIP_IMAGE_DIRS = ("frames", "masks")


def clip_hash(root: str | Path) -> str:
    """A hash of a clip folder's content (text files) and image listing (name, size, mtime)."""
    root = Path(root)
    h = hashlib.sha256()
    for name in CLIP_TEXT_FILES:
        p = root / name
        h.update(f"\0{name}\0".encode())
        if p.is_file():
            h.update(p.read_bytes())
    for sub in CLIP_IMAGE_DIRS:
        d = root / sub
        entries = sorted(os.scandir(d), key=lambda e: e.name) if d.is_dir() else []
        for e in entries:
            st = e.stat()
            h.update(f"\0{sub}/{e.name}\0{st.st_size}\0{st.st_mtime_ns}".encode())
    return h.hexdigest()


@lru_cache(maxsize=64)
def _file_hash(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def model_hash(model: str) -> str:
    """A hash of the mask source: the model file's bytes, or the word (truth, classical)."""
    if model == "shipped":
        from skysense.core.paths import shipped_model

        model = str(shipped_model())
    if not os.path.isfile(model):
        return model
    st = os.stat(model)
    return _file_hash(model, st.st_size, st.st_mtime_ns)


def input_hash(spec: RunSpec, config: PipelineConfig, options: RunOptions,
               clip_digest: str | None = None) -> str:
    """The run's input hash (hex, 16 characters)."""
    parts = {
        "clip": clip_digest if clip_digest is not None else clip_hash(spec.clip),
        "config": dump_config(config),
        "model": model_hash(spec.model),
        "conf": options.conf,
        "seed": spec.seed,
        "max_frames": options.max_frames,
    }
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:16]
