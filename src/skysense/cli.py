"""The ``skysense`` command: a thin layer over the Python API.

Each sub-command lives in ``skysense.commands.<name>`` and is imported only when it runs, so
``skysense --help`` is fast and the runtime commands never import torch. A SkysenseError
becomes one line on stderr and exit code 1; usage errors exit 2; ``--debug`` shows tracebacks.
An OSError that reaches here (a write the system refused outside ``core.files``) is one line
too, worded by ``core.files.fault_words``.
"""

from __future__ import annotations

import errno
import importlib
import os
import sqlite3
import sys

import click

from skysense import __version__
from skysense.core.errors import SkysenseError
from skysense.core.optional import missing_extra

#: sub-command name -> "module:attribute" of its click command (one explicit registry).
COMMANDS: dict[str, str] = {
    "run": "skysense.commands.run:run",
    "campaign": "skysense.commands.campaign:campaign",
    "report": "skysense.commands.report:report",
    "train": "skysense.commands.train:train",
    "data": "skysense.commands.data:data",
    "eval": "skysense.commands.eval:eval_cmd",
    "export": "skysense.commands.export:export",
    "segment": "skysense.commands.segment:segment",
    "sim": "skysense.commands.sim:sim",
    "demo": "skysense.commands.demo:demo",
}


class LazyGroup(click.Group):
    """A click group whose sub-commands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        target = COMMANDS.get(cmd_name)
        if target is None:
            return None
        module, attr = target.split(":")
        return getattr(importlib.import_module(module), attr)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="skysense")
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """skysense: cloud detection for UAV sense and avoid.

    \b
    Examples:
      skysense sim clip --scenario paper-approach --speed-kt 250 --out clip250
      skysense sim dataset --out synth --n 200 --size 640x480 --seed 1
      skysense data check synth
      python -m skysense run --clip clip250 --out runs/c250
    """
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug


def main(argv: list[str] | None = None) -> int:
    """Entry point: runs the command and maps errors to exit codes (1 bad input, 2 usage)."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    try:
        rv = cli.main(args=args, prog_name="skysense", standalone_mode=False)
        if isinstance(rv, int) and rv:  # ctx.exit(n) / click.exceptions.Exit(n) in a command
            return rv
    except click.exceptions.Exit as exc:
        return int(exc.exit_code)
    except click.UsageError as exc:
        exc.show()
        return 2
    except click.Abort:
        click.echo("aborted", err=True)
        return 1
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except SkysenseError as exc:
        if debug:
            raise
        click.echo(f"error: {exc}", err=True)
        return 1
    except (ImportError, OSError, sqlite3.OperationalError) as exc:
        # an optional extra not installed (one line with the pip command), or the last resort
        # for a write the system refused
        line = None if debug else (
            missing_extra(exc) if isinstance(exc, ImportError) else os_error_line(exc))
        if line is None:
            raise
        click.echo(f"error: {line}", err=True)
        return 1
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        return 130
    return 0


def os_error_line(exc: BaseException) -> str | None:
    """An OSError (with an errno) or sqlite3's refused write as one line naming the path;
    None for one that is a bug (no errno, or another sqlite3 error)."""
    from skysense.core.files import WRITE_ONLY, fault_words, shown_path

    words = fault_words(exc)
    if words is None:
        return None
    name = getattr(exc, "filename", None)
    if isinstance(exc, sqlite3.OperationalError):
        return f"cannot write a database: {words}"
    if not isinstance(name, str):
        return f"cannot write: {words}" if exc.errno in WRITE_ONLY else words
    # a path that is not there was being made (a read of a missing file is ENOENT)
    made = exc.errno in WRITE_ONLY or (exc.errno != errno.ENOENT and not os.path.lexists(name))
    return f"cannot write {shown_path(name)}: {words}" if made else f"{shown_path(name)}: {words}"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
