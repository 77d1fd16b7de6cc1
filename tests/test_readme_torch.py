"""The README and the guide's install page say which torch build is installed, and how to
get the CPU-only wheels.

It used to call the installed torch "CPU builds" while pip here installs 2.14.1+cu130 (a
6.6 GB venv). The check reads the installed version from its metadata (torch is not imported).
"""

from __future__ import annotations

import importlib.metadata as md
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = {name: (ROOT / name).read_text(encoding="utf-8") for name in ("README.md",
                                                                      "docs/install.md")}


def _installed_torch_version() -> str:
    """torch's own ``__version__`` (with its build tag, e.g. ``+cu130``), read from its
    ``version.py`` without importing torch; the wheel's metadata drops the tag."""
    spec = importlib.util.find_spec("torch")
    if spec is None or not spec.origin:
        pytest.skip("torch not installed (the train extra)")
    text = (Path(spec.origin).parent / "version.py").read_text(encoding="utf-8")
    found = re.search(r"__version__\s*=\s*['\"]([^'\"]+)", text)
    return found.group(1) if found else md.version("torch")


@pytest.mark.parametrize("name", sorted(PAGES))
def test_readme_names_the_installed_torch_build(name: str) -> None:
    text = PAGES[name]
    version = _installed_torch_version()
    base, _, local = version.partition("+")
    assert base in text
    if local.startswith("cu"):
        assert f"+{local}" in text, f"{name} does not say torch is the {local} build"
        assert not re.search(r"torch[^\n]*\n?[^\n]*\bCPU builds\b", text)


@pytest.mark.parametrize("name", sorted(PAGES))
def test_readme_says_how_to_install_the_cpu_wheels(name: str) -> None:
    assert "--index-url https://download.pytorch.org/whl/cpu" in PAGES[name]
