"""Helper modules shared by this folder's tests, importable by name.

Under ``--import-mode=importlib`` a test folder is not on ``sys.path``, so a helper beside the
tests (``flight_scene.py``) cannot be imported by name. pytest loads this conftest before the
folder's test modules; it registers each helper in ``sys.modules`` once, so the tests write
``from flight_scene import Scene`` (and the helper's dataclasses find their module).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

HELPERS = ("flight_scene", "synthetic_clip")

for _name in HELPERS:
    if _name not in sys.modules:
        _spec = importlib.util.spec_from_file_location(
            _name, Path(__file__).with_name(f"{_name}.py")
        )
        _mod = importlib.util.module_from_spec(_spec)
        sys.modules[_name] = _mod
        _spec.loader.exec_module(_mod)
