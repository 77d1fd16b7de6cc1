"""Session-wide test settings: every test runs offline, and optional tools write only to tmp."""

from __future__ import annotations

import os
import tempfile

import pytest

# Ultralytics (dev-only, for the compatibility tests) writes a settings file and may try to
# reach its hub at import; point it at a throwaway folder and offline mode before any import.
_YOLO_DIR = tempfile.mkdtemp(prefix="skysense-yolo-")
os.environ.setdefault("YOLO_CONFIG_DIR", _YOLO_DIR)
os.environ.setdefault("YOLO_OFFLINE", "1")
os.environ.setdefault("YOLO_AUTOINSTALL", "False")
os.environ.setdefault("YOLO_VERBOSE", "False")
# albumentations checks PyPI for a newer version at import unless told not to.
os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")
# Matplotlib must never need a display.
os.environ.setdefault("MPLBACKEND", "Agg")


#: seconds each of the longest test files takes on the project's 2-core machine (setup
#: included; ``pytest --durations``). Only the order uses them: ``make test`` runs with
#: ``--dist loadfile --no-loadscope-reorder``, and handing the longest files out first
#: (longest-processing-time-first) keeps one worker from running a long file alone at the
#: end. A file missing here only starts later; a wrong figure costs time, never a test.
LONGEST_FILES_S = {
    "test_readme.py": 100,
    "campaign/test_campaign_local.py": 48,
    "export/test_quantize.py": 46,
    "test_demo.py": 44,
    "docs/test_tutorial.py": 36,
    "inference/test_pipeline_flicker.py": 25,
    "inference/test_run_atomic.py": 30,
    "export/test_export_onnx.py": 25,
    "training/test_training_resume.py": 25,
    "inference/test_ultralytics_compat.py": 24,
    "inference/test_pipeline_synthetic.py": 22,
    "campaign/test_campaign_faults.py": 14,
    "training/test_training_ddp.py": 20,
    "training/test_training_run.py": 14,
    "report/test_report_page.py": 14,
    "docs/test_site.py": 12,
    "report/test_frame_views.py": 12,
}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The longest files first (LONGEST_FILES_S), every other file after them in its order."""
    here = os.path.dirname(__file__)

    def seconds(item: pytest.Item) -> float:
        rel = os.path.relpath(str(item.path), here).replace(os.sep, "/")
        return LONGEST_FILES_S.get(rel, 0)

    items.sort(key=lambda item: -seconds(item))  # stable: the rest keep collection order


def write_tiny_clip(root, n: int = 8, size=(64, 48), speed_ms: float = 50.0, fps: float = 10.0,
                    masks: bool = True):
    """A small valid clip (frames with a bright cloud blob, masks, meta.csv, truth.yaml).

    Written with the format's own writers; the camera flies north from the origin.
    """
    from pathlib import Path

    import cv2
    import numpy as np

    from skysense.formats import ClipInfo, TruthCloud, meta_csv_text, write_clip_header
    from skysense.geometry import Camera, GeoOrigin

    root = Path(root)
    (root / "frames").mkdir(parents=True, exist_ok=True)
    if masks:
        (root / "masks").mkdir(exist_ok=True)
    w, h = size
    cam = Camera.from_fov(w, h, 60.0, 45.0)
    write_clip_header(root, ClipInfo(fps=fps, camera=cam, origin=GeoOrigin(47.95, 11.6, 1500.0)),
                      [TruthCloud("c1", (3000.0, 0.0, -200.0), (1000.0, 1000.0, 600.0))])
    rows = []
    sky = np.linspace(170, 90, h)[:, None].repeat(w, 1).astype(np.uint8)
    for i in range(n):
        north = speed_ms * i / fps
        rows.append({"frame": i, "t": i / fps, "lat": 47.95 + north / 111_320.0, "lon": 11.6,
                     "alt": 1500.0, "roll": 0.0, "pitch": 0.0, "yaw": 0.0, "pan": 0.0,
                     "tilt": 0.0, "gimbal_roll": 0.0})
        mask = np.zeros((h, w), np.uint8)
        cv2.ellipse(mask, (w // 2 + i % 3, h // 3), (w // 5, h // 8), 0, 0, 360, 255, -1)
        img = cv2.merge([sky, sky, sky])
        img[mask > 0] = 235
        cv2.imwrite(str(root / "frames" / f"{i:06d}.png"), img)
        if masks:
            cv2.imwrite(str(root / "masks" / f"{i:06d}.png"), mask)
    (root / "meta.csv").write_text(meta_csv_text(rows))
    return root


@pytest.fixture
def tiny_clip():
    """The :func:`write_tiny_clip` factory: ``tiny_clip(root, n=8, size=(64, 48), ...)``."""
    return write_tiny_clip


@pytest.fixture(scope="session")
def approach_clip(tmp_path_factory):
    """``skysense sim clip --scenario paper-approach`` at 250 kt and 2.5 fps (51 m between
    frames), rendered once per size and frame count: ``approach_clip("400x300", 16)``.

    The clips are shared by every test that asks for the same one: read them, never change them.
    """
    from skysense.cli import main

    made = {}

    def render(size: str, frames: int):
        if (size, frames) not in made:
            out = tmp_path_factory.mktemp("approach") / "clip"
            args = (f"--scenario paper-approach --speed-kt 250 --fps 2.5 --size {size} "
                    f"--max-frames {frames} --workers 1")
            assert main(["sim", "clip", *args.split(), "--out", str(out)]) == 0
            made[(size, frames)] = out
        return made[(size, frames)]

    return render

