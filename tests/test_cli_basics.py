"""The command shell: help, usage errors exit 2, input errors exit 1 with one line."""

from __future__ import annotations

import subprocess
import sys

import click
import pytest

from skysense import cli


def test_every_registered_command_has_help_with_an_example() -> None:
    for name in cli.COMMANDS:
        cmd = cli.cli.get_command(click.Context(cli.cli), name)
        assert cmd is not None, name
        commands = [cmd]
        if isinstance(cmd, click.Group):
            commands = [
                cmd.get_command(click.Context(cmd), n)
                for n in cmd.list_commands(click.Context(cmd))
            ]
        for sub in commands:
            text = sub.get_help(click.Context(sub, info_name=sub.name))
            assert "skysense " in text, f"{name} {sub.name}: --help has no example"


def test_usage_error_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["no-such-command"]) == 2
    assert "No such command" in capsys.readouterr().err


def test_skysense_error_is_one_line_and_exit_1(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from skysense.core.errors import DataError

    @click.command("boom")
    def boom() -> None:
        """Raise a DataError (skysense boom)."""
        raise DataError("image is truncated", "x/y.png")

    monkeypatch.setitem(cli.COMMANDS, "boom", "tests_boom:boom")
    module = type(sys)("tests_boom")
    module.boom = boom
    monkeypatch.setitem(sys.modules, "tests_boom", module)
    assert cli.main(["boom"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: x/y.png: image is truncated"]
    with pytest.raises(DataError):
        cli.main(["--debug", "boom"])


def test_console_script_version() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "skysense.cli", "--version"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "skysense" in out.stdout
