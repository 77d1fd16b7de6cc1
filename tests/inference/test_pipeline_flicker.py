"""A segmenter whose cloud mask vanishes in every third sample frame (issue 11): with
``filters.mask_hold_frames`` the tracks and the grid survive it; without, they do not.

The clip is test_pipeline_synthetic.py's world-fixed clouds, approached from 9 km to 3 km
(300 m per frame at 1 fps, so at the 200 m baseline every frame is a sample frame). The
"segmenter" returns the clip's true mask for each frame (looked up by the frame's pixels);
the flickering wrapper withholds it (an empty mask) in sample frames 2, 5, 8, …
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from synthetic_clip import make_clip

from skysense.formats import read_clip
from skysense.inference.config import load_pipeline_config
from skysense.inference.result import Segmentation
from skysense.inference.runner import run_clip

WITHHOLD_EVERY = 3


def _key(image: np.ndarray) -> bytes:
    return hashlib.blake2b(np.ascontiguousarray(image).tobytes(), digest_size=16).digest()


class TruthSegmenter:
    """The clip's true mask of whichever frame it is given (one instance, the union)."""

    def __init__(self, clip_dir: Path) -> None:
        clip = read_clip(clip_dir)
        self.masks = {}
        for row in clip.meta:
            f = int(row["frame"])
            img = cv2.imread(str(clip.frame_path(f)), cv2.IMREAD_UNCHANGED)
            mask = cv2.imread(str(clip.mask_path(f)), cv2.IMREAD_GRAYSCALE) > 0
            self.masks[_key(img)] = mask

    def __call__(self, image: np.ndarray) -> Segmentation:
        m = self.masks[_key(image)]
        return Segmentation(np.zeros((1, 4)), np.ones(1), np.zeros(1, int), m[None])


class Withholding:
    """Wraps a segmenter; in every ``every``-th distinct frame it sees, it finds no cloud."""

    def __init__(self, inner: TruthSegmenter, every: int = WITHHOLD_EVERY) -> None:
        self.inner, self.every = inner, every
        self.order: dict[bytes, int] = {}  # the run's preflight repeats the first frame

    def __call__(self, image: np.ndarray) -> Segmentation:
        n = self.order.setdefault(_key(image), len(self.order))
        if n % self.every == self.every - 1:
            return Segmentation.empty(*image.shape[:2])
        return self.inner(image)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[dict]]:
    """iterations of default.yaml with the hold on and off, clean and withheld."""
    root = tmp_path_factory.mktemp("flicker")
    clip_dir = make_clip(root / "clip", frames=21, speed_ms=300.0, fps=1.0)
    clip, truth = read_clip(clip_dir), TruthSegmenter(clip_dir)
    out = {}
    for name, hold, seg in (
        ("clean_on", 2, truth),
        ("clean_off", 0, truth),
        ("flicker_on", 2, Withholding(truth)),
        ("flicker_off", 0, Withholding(truth)),
    ):
        # the wind gate off: while the filter starts from its 5 m/s prior it holds most of
        # the first kilometre's points, and 7 cells there make a ratio test of one cell
        overrides = {"filters.mask_hold_frames": hold, "triangulation.max_wind_range_error": None}
        cfg = load_pipeline_config("default", overrides=overrides)
        res = run_clip(clip, root / name, cfg, seg, show_progress=False)
        out[name] = res.rows
    return out


def occupied_per_km(rows: list[dict]) -> dict[int, int]:
    """Occupied cells summed over the sample frames in each 1 km bin of distance to the cloud."""
    out: dict[int, int] = {}
    for r in rows:
        b = int(r["dist_nearest_cloud_m"] // 1000)
        out[b] = out.get(b, 0) + int(r["occupied_cells"])
    return out


def inside_share(rows: list[dict]) -> float:
    occ = sum(r["inside_cells"] + r["outside_cells"] for r in rows)
    return sum(r["inside_cells"] for r in rows) / occ


def test_the_clip_spans_the_range_bins(runs: dict[str, list[dict]]) -> None:
    clean = occupied_per_km(runs["clean_on"])
    assert len(runs["clean_on"]) == 21
    assert sum(1 for v in clean.values() if v > 0) >= 5, clean  # 3 … 8 km hold cells


def test_with_the_hold_a_withheld_mask_loses_no_cloud(runs: dict[str, list[dict]]) -> None:
    clean, held = occupied_per_km(runs["clean_on"]), occupied_per_km(runs["flicker_on"])
    assert clean.keys() == held.keys()
    for b in clean:
        assert held[b] >= 0.9 * clean[b], (b, held[b], clean[b])
    assert inside_share(runs["flicker_on"]) >= inside_share(runs["clean_on"])


def test_without_the_hold_a_withheld_mask_empties_the_grid(runs: dict[str, list[dict]]) -> None:
    """The same withholding, switch off: the test above would fail."""
    clean, lost = occupied_per_km(runs["clean_on"]), occupied_per_km(runs["flicker_off"])
    short = [b for b in clean if lost[b] < 0.9 * clean[b]]
    assert len(short) >= 4, (lost, clean)
    assert sum(lost.values()) < 0.5 * sum(clean.values())


def test_withheld_frames_keep_tracks_but_start_none(runs: dict[str, list[dict]]) -> None:
    """In a withheld frame the carried mask keeps the tracked features (so points still enter
    the grid) and no new track starts: detection sees only the fresh (empty) mask."""
    for i, r in enumerate(runs["flicker_on"]):
        withheld = i % WITHHOLD_EVERY == WITHHOLD_EVERY - 1
        assert (r["held_mask_px"] > 0) == withheld, i
        if withheld:
            assert r["features_detected"] == 0 and r["kept_by_mask_hold"] > 0, i
            assert r["segmented_px"] == 0 and r["points_triangulated"] > 0, i
    assert all(r["kept_by_mask_hold"] == 0 for r in runs["flicker_off"])


def test_clean_masks_are_not_changed_by_the_hold(runs: dict[str, list[dict]]) -> None:
    """True masks never lose a cloud between sample frames here: nothing is carried and the
    inside share is the same or better with the switch on."""
    assert all(r["held_mask_px"] == 0 for r in runs["clean_on"])
    assert inside_share(runs["clean_on"]) >= inside_share(runs["clean_off"])
    assert occupied_per_km(runs["clean_on"]) == occupied_per_km(runs["clean_off"])
