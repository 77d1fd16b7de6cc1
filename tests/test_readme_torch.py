"""The README says which torch build is installed, and how to get the CPU-only wheels.

It used to call the installed torch "CPU builds" while pip here installs 2.14.1+cu130 (a
6.6 GB venv). The check reads the installed version from its metadata (torch is not imported).
"""

from __future__ import annotations

import importlib.metadata as md
import importlib.util
import re
from pathlib import Path

import pytest

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def _installed_torch_version() -> str:
    """torch's own ``__version__`` (with its build tag, e.g. ``+cu130``), read from its
    ``version.py`` without importing torch; the wheel's metadata drops the tag."""
    spec = importlib.util.find_spec("torch")
    if spec is None or not spec.origin:
        pytest.skip("torch not installed (the train extra)")
    text = (Path(spec.origin).parent / "version.py").read_text(encoding="utf-8")
    found = re.search(r"__version__\s*=\s*['\"]([^'\"]+)", text)
    return found.group(1) if found else md.version("torch")


def test_readme_names_the_installed_torch_build() -> None:
    version = _installed_torch_version()
    base, _, local = version.partition("+")
    assert base in README
    if local.startswith("cu"):
        assert f"+{local}" in README, f"README does not say torch is the {local} build"
        assert not re.search(r"torch[^\n]*\n?[^\n]*\bCPU builds\b", README)


def test_readme_says_how_to_install_the_cpu_wheels() -> None:
    assert "--index-url https://download.pytorch.org/whl/cpu" in README
