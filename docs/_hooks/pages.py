"""MkDocs hook: pages made from files that live elsewhere, so each has one source.

- ``tutorial.md`` from ``docs/tutorial.py`` (a jupytext percent script, the one the test suite
  executes): its markdown cells become text and its code cells ``python`` blocks.
- ``measured/results.md`` from ``benchmarks/RESULTS.md`` (written by ``make bench``; other
  people link to it there, so it stays there).
- ``cli.md``, the command reference: each command's own ``--help`` text, as click prints it
  (so the page and ``skysense COMMAND --help`` cannot say different things).
- ``api/PACKAGE.md``, one page per package of ``API_PACKAGES``: its docstring, then every
  public module found in its folder (a new module cannot be left out of the reference), each
  rendered once by mkdocstrings where it is defined.
"""

from __future__ import annotations

from pathlib import Path

import jupytext
from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[2]
#: the packages with a page in the API reference (issue 26's list)
API_PACKAGES = ("inference", "geometry", "metrics", "datasets", "training", "sim", "formats")


def tutorial_markdown(script: Path) -> str:
    """The percent script as markdown, without jupytext's metadata header."""
    nb = jupytext.read(script, fmt="py:percent")
    nb.metadata = {"jupytext": {"notebook_metadata_filter": "-all", "cell_metadata_filter": "-all"}}
    text = jupytext.writes(nb, fmt="md")
    return text + (
        "\n---\n\nThe script itself: [tutorial.py](tutorial.py) (`jupytext --to notebook "
        "docs/tutorial.py` makes a notebook of it).\n"
    )


#: the width click wraps help text at, on the page (a terminal's width varies)
HELP_WIDTH = 80


def help_texts() -> list[tuple[str, str]]:
    """(command path, its ``--help`` text) for ``skysense`` and every sub-command, depth first
    in click's order (the LazyGroup imports each command module, as ``--help`` does)."""
    import click

    from skysense.cli import cli

    out: list[tuple[str, str]] = []

    def walk(cmd: click.Command, ctx: click.Context) -> None:
        out.append((ctx.command_path, cmd.get_help(ctx)))
        if isinstance(cmd, click.Group):
            for name in cmd.list_commands(ctx):
                sub = cmd.get_command(ctx, name)
                walk(sub, click.Context(sub, info_name=name, parent=ctx,
                                        terminal_width=HELP_WIDTH, max_content_width=HELP_WIDTH))

    walk(cli, click.Context(cli, info_name="skysense", terminal_width=HELP_WIDTH,
                            max_content_width=HELP_WIDTH))
    return out


def cli_markdown() -> str:
    lines = ["# Command reference", "",
             "Each command's own `--help`, as `skysense COMMAND --help` prints it (this page is",
             "made from the commands when the site is built). Bad input exits 1 with one line,",
             "a usage error exits 2 ([Limits and errors](limits.md)).", ""]
    for path, text in help_texts():
        depth = min(path.count(" ") + 2, 4)
        lines += [f"{'#' * depth} {path}", "", "```text", text.rstrip(), "```", ""]
    return "\n".join(lines)


def api_markdown(package: str) -> str:
    """The reference page of ``skysense.PACKAGE``: the package's docstring and each public
    module's members (``filters`` in mkdocs.yml drops the private ones)."""
    folder = ROOT / "src" / "skysense" / package
    modules = sorted(p.stem for p in folder.glob("*.py") if not p.stem.startswith("_"))
    lines = [f"# skysense.{package}", "", f"::: skysense.{package}",
             "    options:", "      members: false", "      show_submodules: false", ""]
    for name in modules:
        lines += [f"## skysense.{package}.{name}", "", f"::: skysense.{package}.{name}",
                  "    options:", "      heading_level: 3", "      show_submodules: false", ""]
    return "\n".join(lines)


def on_files(files: Files, config) -> Files:
    docs = Path(config["docs_dir"])
    files.append(File.generated(config, "tutorial.md",
                                content=tutorial_markdown(docs / "tutorial.py")))
    results = (ROOT / "benchmarks" / "RESULTS.md").read_text(encoding="utf-8")
    files.append(File.generated(config, "measured/results.md", content=results))
    files.append(File.generated(config, "cli.md", content=cli_markdown()))
    for package in API_PACKAGES:
        files.append(File.generated(config, f"api/{package}.md", content=api_markdown(package)))
    return files
