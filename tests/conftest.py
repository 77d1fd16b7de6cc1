"""Session-wide test settings: every test runs offline, and optional tools write only to tmp."""

from __future__ import annotations

import os
import tempfile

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
