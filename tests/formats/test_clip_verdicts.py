"""One clip reader, one set of rules: ``data check`` and ``run`` give the same verdict on the
same clip, broken in each of the ways below, and both name the same file.

Each case edits a small valid clip. Before the single reader, check and run disagreed on a
BOM, on stripped header spaces, on non-numeric cells (NaN for run), on duplicate frames (only
check saw them), on missing or non-image frames (run skipped them), and neither range-checked
poses.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from skysense.cli import main


def _meta(clip: Path, fn) -> None:
    lines = (clip / "meta.csv").read_text().splitlines()
    (clip / "meta.csv").write_text("\n".join(fn(lines)) + "\n")


def _cell(clip: Path, line: int, column: str, value: str) -> None:
    """Set one cell of meta.csv's (1-based) ``line``: line 2 is frame 0."""
    def edit(lines):
        col = lines[0].split(",").index(column)
        cells = lines[line - 1].split(",")
        cells[col] = value
        lines[line - 1] = ",".join(cells)
        return lines

    _meta(clip, edit)


def _yaml(clip: Path, old: str, new: str) -> None:
    p = clip / "clip.yaml"
    text = p.read_text()
    assert old in text, text
    p.write_text(text.replace(old, new))


def _frame(clip: Path, i: int) -> Path:
    return clip / "frames" / f"{i:06d}.png"


def _jump(clip: Path) -> None:
    _cell(clip, 5, "lat", "48.05")  # frame 3 is 11 km north of frames 2 and 4


BROKEN = {
    "no clip.yaml": (lambda c: (c / "clip.yaml").unlink(), "clip.yaml", "clip.yaml missing"),
    "bad format": (lambda c: _yaml(c, "skysense-clip/1", "other/2"), "clip.yaml", "format"),
    "fps zero": (lambda c: _yaml(c, "fps: 10.0", "fps: 0"), "clip.yaml", "fps must be"),
    "origin lat 95": (lambda c: _yaml(c, "lat: 47.95", "lat: 95.0"), "clip.yaml",
                      "origin.lat 95 is outside"),
    "wind not numbers": (lambda c: (c / "clip.yaml").write_text(
        (c / "clip.yaml").read_text() + "wind_ned: [a, b]\n"), "clip.yaml", "wind_ned"),
    "no meta.csv": (lambda c: (c / "meta.csv").unlink(), "meta.csv", "meta.csv missing"),
    "missing column": (lambda c: _meta(c, lambda ls: [ln.rsplit(",", 1)[0] for ln in ls]),
                       "meta.csv:1", "missing columns gimbal_roll"),
    "non-numeric cell": (lambda c: _cell(c, 3, "yaw", "north"), "meta.csv:3",
                         "yaw is not a number"),
    "duplicate frame": (lambda c: _cell(c, 5, "frame", "2"), "meta.csv:5", "frame 2 repeated"),
    "time backwards": (lambda c: _cell(c, 4, "t", "0.05"), "meta.csv:4", "does not increase"),
    "latitude 95": (lambda c: _cell(c, 2, "lat", "95"), "meta.csv:2", "lat 95 is outside"),
    "altitude 1e30": (lambda c: _cell(c, 2, "alt", "1e30"), "meta.csv:2", "alt 1e+30 is outside"),
    "pitch 120": (lambda c: _cell(c, 6, "pitch", "120"), "meta.csv:6", "pitch 120 is outside"),
    "position jump": (_jump, "meta.csv:5", "frame 3: position jumps"),
    "missing frame": (lambda c: _frame(c, 3).unlink(), "meta.csv:5",
                      "frame 3: frames/000003.png|jpg missing"),
    "non-image frame": (lambda c: _frame(c, 2).write_bytes(b"not an image"), "000002.png",
                        "not a PNG or JPEG"),
    "dangling symlink": (lambda c: (_frame(c, 1).unlink(), os.symlink(c / "gone.png",
                                                                     _frame(c, 1))),
                         "000001.png", "broken symlink"),
    "frame of another size": (lambda c: cv2.imwrite(str(_frame(c, 2)), np.zeros((30, 40),
                                                                                np.uint8)),
                              "000002.png", "frame is 40x30 but the camera is 64x48"),
    "16-bit frame": (lambda c: cv2.imwrite(str(_frame(c, 2)), np.zeros((48, 64), np.uint16)),
                     "000002.png", "16-bit image"),
    "mask of another size": (lambda c: cv2.imwrite(str(c / "masks" / "000001.png"),
                                                   np.zeros((10, 10), np.uint8)),
                             "000001.png", "mask is 10x10 but its frame is 64x48"),
    "truncated frame": (lambda c: _frame(c, 4).write_bytes(_frame(c, 4).read_bytes()[:-30]),
                        "000004.png", "truncated PNG"),
    "bad truth": (lambda c: (c / "truth.yaml").write_text(
        "clouds: [{center_ned: [0, 0, 0], size_ned: [1, 0, 1]}]\n"), "truth.yaml",
        "size_ned must be positive"),
}

ACCEPTED = {
    "as written": lambda c: None,
    "UTF-8 BOM": lambda c: (c / "meta.csv").write_bytes(b"\xef\xbb\xbf" +
                                                         (c / "meta.csv").read_bytes()),
    "spaces in the header": lambda c: _meta(c, lambda ls: [", ".join(ls[0].split(",")),
                                                           *ls[1:]]),
    "empty cell": lambda c: _cell(c, 3, "roll", ""),
}


def _check(clip: Path, capsys) -> tuple[int, str]:
    """Exit code and the verdict: the summary (stdout) on a pass, the problems (stderr) else."""
    capsys.readouterr()
    rc = main(["data", "check", str(clip)])
    cap = capsys.readouterr()
    return rc, cap.out if rc == 0 else cap.err


def _run(clip: Path, out: Path, capsys) -> tuple[int, str]:
    capsys.readouterr()
    rc = main(["run", "--clip", str(clip), "--mask-source", "truth", "--baseline-m", "10",
               "--out", str(out), "--no-report"])
    return rc, capsys.readouterr().err


@pytest.mark.parametrize("case", list(BROKEN), ids=list(BROKEN))
def test_check_and_run_refuse_the_same_broken_clip(case, tmp_path, tiny_clip, capsys) -> None:
    clip = tiny_clip(tmp_path / "clip")
    edit, where, what = BROKEN[case]
    edit(clip)
    rc, out = _check(clip, capsys)
    assert rc == 1, out
    assert any(where in line and what in line for line in out.splitlines()), out
    rc, err = _run(clip, tmp_path / "run", capsys)
    assert rc == 1, err
    assert where.split(":")[0] in err and what in err and "Traceback" not in err, err
    assert not (tmp_path / "run").exists()  # a failed run leaves no folder


@pytest.mark.parametrize("case", list(ACCEPTED), ids=list(ACCEPTED))
def test_check_and_run_accept_the_same_clip(case, tmp_path, tiny_clip, capsys) -> None:
    clip = tiny_clip(tmp_path / "clip")
    ACCEPTED[case](clip)
    rc, out = _check(clip, capsys)
    assert rc == 0, out
    rc, err = _run(clip, tmp_path / "run", capsys)
    assert rc == 0, err
    assert (tmp_path / "run" / "metrics.json").is_file()


def test_there_is_one_clip_parser() -> None:
    """datasets/clipcheck.py (the second parser) is gone; data check uses formats' reader."""
    import skysense.datasets as ds

    assert not (Path(ds.__file__).parent / "clipcheck.py").exists()
    src = (Path(ds.__file__).parent / "clips.py").read_text()
    assert "inspect_clip" in src and "import csv" not in src and "read_yaml" not in src


@pytest.mark.parametrize("case", ["frame of another size", "mask of another size"])
def test_a_wrong_size_names_the_file_and_both_sizes(case, tmp_path, tiny_clip, capsys) -> None:
    """With the classical segmenter this was an OpenCV assertion traceback."""
    clip = tiny_clip(tmp_path / "clip")
    edit, where, what = BROKEN[case]
    edit(clip)
    capsys.readouterr()
    assert main(["run", "--clip", str(clip), "--model", "classical", "--out",
                 str(tmp_path / "run")]) == 1
    err = capsys.readouterr().err
    assert where in err and what in err and "Traceback" not in err, err
