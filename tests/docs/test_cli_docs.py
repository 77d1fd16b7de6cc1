"""The guide and the commands' --help say the same things.

The command reference (cli.md) is each command's own --help, generated when the site is built
(one source; tests/docs/test_site.py checks the page). Here: every option the guide's prose and
examples name exists, on the skysense command the text names or, for a benchmark script's,
in that script; and every command the guide's commands run exists. An option renamed in code
fails here until the page says the new name.
"""

from __future__ import annotations

import re
from pathlib import Path

import click

from skysense.cli import cli

ROOT = Path(__file__).resolve().parents[2]
PAGES = [*sorted((ROOT / "docs").rglob("*.md")), ROOT / "README.md", ROOT / "docs" / "tutorial.py"]
#: options of other programs the pages show (pip, torchrun, jupytext, dask worker)
OTHER_TOOLS = {"--index-url", "--nproc_per_node", "--to", "--nthreads", "--nworkers",
               "--memory-limit"}


def _all_commands() -> dict[str, click.Command]:
    found: dict[str, click.Command] = {}

    def walk(cmd: click.Command, path: str, ctx: click.Context) -> None:
        found[path] = cmd
        if isinstance(cmd, click.Group):
            for name in cmd.list_commands(ctx):
                sub = cmd.get_command(ctx, name)
                walk(sub, f"{path} {name}".strip(), click.Context(sub, info_name=name, parent=ctx))

    walk(cli, "", click.Context(cli, info_name="skysense"))
    return found


def _options(cmd: click.Command) -> set[str]:
    return {o for p in cmd.params
            for o in (*getattr(p, "opts", []), *getattr(p, "secondary_opts", []))}


def _benchmark_options() -> set[str]:
    """Options the benchmark scripts declare (argparse ``add_argument("--x"``), read as text so
    that no benchmark is imported."""
    found: set[str] = set()
    for script in (ROOT / "benchmarks").glob("*.py"):
        text = script.read_text("utf-8")
        found |= set(re.findall(r"""add_argument\(\s*["'](--[a-z0-9-]+)""", text))
    return found


def test_every_named_option_exists() -> None:
    commands = _all_commands()
    known = set().union(*(_options(c) for c in commands.values())) | _benchmark_options()
    known |= OTHER_TOOLS | {"--help", "--version", "--debug"}
    unknown = {}
    for page in PAGES:
        text = page.read_text("utf-8")
        for opt in set(re.findall(r"(?<![\w-])--[a-z][a-z0-9_-]*[a-z0-9]", text)):
            if opt not in known:
                unknown.setdefault(page.relative_to(ROOT).as_posix(), []).append(opt)
    assert unknown == {}


def _code_lines(page: Path) -> list[str]:
    """The ``skysense ...`` lines of the page's shell-like fenced blocks, comments dropped."""
    lines, lang = [], None
    for ln in page.read_text(encoding="utf-8").splitlines():
        if ln.startswith("```"):
            lang = ln[3:].strip() if lang is None else None
        elif lang in ("sh", "bash", "text", "") and ln.strip().startswith("skysense "):
            lines.append(ln.split("  #")[0].strip())
    return lines


def test_options_in_examples_belong_to_their_command() -> None:
    """In each example line, the sub-command exists and takes every option the line gives it."""
    commands = _all_commands()
    wrong = []
    for page in PAGES:
        for line in _code_lines(page):
            words = line.split()[1:]
            path = []
            while words and " ".join([*path, words[0]]) in commands:
                path.append(words.pop(0))
            cmd = commands[" ".join(path)]
            if isinstance(cmd, click.Group):
                wrong.append(f"{page.name}: {line} (no such command)")
                continue
            for opt in (w.split("=")[0] for w in words if w.startswith("--")):
                if opt not in _options(cmd):
                    wrong.append(f"{page.name}: {line} ({opt})")
    assert wrong == []


def test_the_checks_find_a_wrong_option() -> None:
    """The walk sees the real options (a misspelt one is not among them)."""
    commands = _all_commands()
    assert "--baseline-m" in _options(commands["run"])
    assert "--baseline" not in _options(commands["run"])
    assert "--group-by" in _options(commands["data split"])
