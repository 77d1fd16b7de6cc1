"""The command's edges: ``python -m skysense``, a missing training extra, quiet progress in
logs, and examples in every group's help."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from skysense.cli import main

NO_TORCH = Path(__file__).parent / "no_torch"


def _python_m(args: list[str], no_torch: bool = False) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if no_torch:
        env["PYTHONPATH"] = os.pathsep.join([str(NO_TORCH), env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "skysense", *args], env=env,
                          capture_output=True, text=True, timeout=120)


def test_python_m_skysense_runs_the_command() -> None:
    res = _python_m(["--help"])
    assert res.returncode == 0 and "Usage:" in res.stdout and "run" in res.stdout, res.stderr


@pytest.mark.parametrize("args", [["train", "--data", "nowhere"],
                                  ["export", "--weights", "x.pt", "--out", "x.onnx"]],
                         ids=["train", "export"])
def test_without_the_train_extra_one_line_says_how_to_get_it(args: list[str]) -> None:
    res = _python_m(args, no_torch=True)
    err = res.stderr.strip()
    assert res.returncode == 1, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "pip install 'skysense[train]'" in err


def test_progress_is_quiet_when_stderr_is_not_a_terminal(tmp_path: Path, capsys,
                                                         monkeypatch) -> None:
    from skysense.core.progress import progress
    from skysense.datasets import make_toy_dataset

    monkeypatch.delenv("SKYSENSE_PROGRESS", raising=False)
    assert list(progress(range(5), total=5, desc="x")) == list(range(5))
    assert capsys.readouterr().err == ""
    root = make_toy_dataset(tmp_path / "toy", 3, 2, size=(64, 48))
    assert main(["data", "check", str(root)]) == 0
    err = capsys.readouterr().err
    assert "\r" not in err and "img/s" not in err and "it/s" not in err, err
    monkeypatch.setenv("SKYSENSE_PROGRESS", "1")  # forced on
    list(progress(range(3), total=3, desc="forced"))
    assert "forced" in capsys.readouterr().err


@pytest.mark.parametrize("group", ["data", "sim"])
def test_every_group_help_has_examples(group: str, capsys) -> None:
    assert main([group, "--help"]) == 0
    out = capsys.readouterr().out
    assert "Examples:" in out and f"skysense {group} " in out, out
