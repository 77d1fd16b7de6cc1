"""MkDocs hook: pages made from files that live elsewhere, so each has one source.

- ``tutorial.md`` from ``docs/tutorial.py`` (a jupytext percent script, the one the test suite
  executes): its markdown cells become text and its code cells ``python`` blocks.
- ``measured/results.md`` from ``benchmarks/RESULTS.md`` (written by ``make bench``; other
  people link to it there, so it stays there).
"""

from __future__ import annotations

from pathlib import Path

import jupytext
from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[2]


def tutorial_markdown(script: Path) -> str:
    """The percent script as markdown, without jupytext's metadata header."""
    nb = jupytext.read(script, fmt="py:percent")
    nb.metadata = {"jupytext": {"notebook_metadata_filter": "-all", "cell_metadata_filter": "-all"}}
    text = jupytext.writes(nb, fmt="md")
    return text + (
        "\n---\n\nThe script itself: [tutorial.py](tutorial.py) (`jupytext --to notebook "
        "docs/tutorial.py` makes a notebook of it).\n"
    )


def on_files(files: Files, config) -> Files:
    docs = Path(config["docs_dir"])
    files.append(File.generated(config, "tutorial.md",
                                content=tutorial_markdown(docs / "tutorial.py")))
    results = (ROOT / "benchmarks" / "RESULTS.md").read_text(encoding="utf-8")
    files.append(File.generated(config, "measured/results.md", content=results))
    return files
