"""``skysense data check``: one planted problem of each kind is named; a clean dataset passes."""

from __future__ import annotations

import shutil

import cv2
import numpy as np
import pytest
import yaml

from skysense.cli import main
from skysense.datasets import check_clip, check_dataset
from skysense.datasets.check import first_problems


def _run(capsys, *args):
    """Exit code and the verdict: the summary (stdout) on a pass, else the problem lines.

    Problems go to stderr with their count last, and nothing to stdout.
    """
    rc = main(["data", "check", *map(str, args)])
    cap = capsys.readouterr()
    if rc == 0:
        return rc, cap.out
    assert cap.out == "", cap.out
    lines = cap.err.strip().splitlines()
    assert lines[-1] == f"{len(lines) - 1} problem(s) in {args[0]}", cap.err
    return rc, "\n".join(lines[:-1])


def _plant(root):
    """One problem of each kind the issue lists; returns (file name, message part) pairs."""
    tr, va = root / "train", root / "val"
    (tr / "images" / "toy00000.png").write_bytes(b"this is not a png")  # unreadable
    png = (tr / "images" / "toy00001.png").read_bytes()
    (tr / "images" / "toy00001.png").write_bytes(png[: len(png) // 2])  # truncated
    (tr / "labels" / "toy00002.txt").unlink()
    (tr / "masks" / "toy00002.png").unlink()  # image without label or mask
    shutil.copy(tr / "labels" / "toy00003.txt", tr / "labels" / "ghost.txt")  # label w/o image
    shutil.copy(tr / "masks" / "toy00003.png", tr / "masks" / "phantom.png")  # mask w/o image
    m = cv2.imread(str(tr / "masks" / "toy00004.png"), cv2.IMREAD_GRAYSCALE)
    cv2.imwrite(str(tr / "masks" / "toy00004.png"), cv2.resize(m, (50, 40)))  # wrong size
    lab = va / "labels" / "toy00006.txt"
    lab.write_text(
        lab.read_text() + "0 0.1 0.1 0.2 0.2 0.3\n"  # odd count
        "0 0.1 0.1 0.2 0.2\n"  # two points
        "0 0.1 0.1 1.5 0.2 0.3 0.3\n"  # outside [0, 1]
        "7 0.1 0.1 0.2 0.1 0.2 0.2\n"
    )  # class not in names
    data = yaml.safe_load((root / "dataset.yaml").read_text())
    data["test"] = "test/images"  # a yaml path that does not exist
    (root / "dataset.yaml").write_text(yaml.safe_dump(data))
    shutil.copy(va / "images" / "toy00007.png", va / "images" / "toy00007.jpg")  # duplicate stem
    n = len(lab.read_text().splitlines())
    return [
        ("toy00000.png", "cannot decode"),
        ("toy00001.png", "truncated PNG"),
        ("toy00002.png", "image without label or mask"),
        ("ghost.txt", "label without image"),
        ("phantom.png", "mask without image"),
        ("toy00004.png", "mask is 50x40 but its image"),
        (f"toy00006.txt:{n - 3}", "odd number of coordinates"),
        (f"toy00006.txt:{n - 2}", "at least 3 are needed"),
        (f"toy00006.txt:{n - 1}", "coordinate 1.5 outside [0, 1]"),
        (f"toy00006.txt:{n}", "class id 7 not in names"),
        ("dataset.yaml", "test/images does not exist"),
        ("toy00007.jpg", "duplicate stem 'toy00007'"),
    ]


@pytest.mark.parametrize("fixture", ["toy", "toy_gray"])
def test_clean_dataset_passes_with_a_summary(fixture, request, capsys):
    root = request.getfixturevalue(fixture)
    rc, out = _run(capsys, root)
    assert rc == 0, out
    assert "images: 9 (train 6, val 3)" in out and "cloud pixel fraction" in out
    assert "96x72 (9)" in out and ("1-channel" if fixture == "toy_gray" else "3-channel") in out
    assert _run(capsys, root / "dataset.yaml")[0] == 0


def test_every_planted_problem_is_named(toy, capsys):
    expected = _plant(toy)
    rc, out = _run(capsys, toy)
    assert rc == 1
    lines = out.strip().splitlines()
    for where, what in expected:
        assert any(where in line and what in line for line in lines), (where, what, out)
    assert len(lines) == len(expected), out  # nothing else, nothing twice
    msg = first_problems(check_dataset(toy), 3)
    assert msg.startswith(f"{len(expected)} problem(s)") and "and 9 more" in msg


def _write_clip(root, n=4, size=(64, 48)):
    (root / "frames").mkdir(parents=True)
    (root / "masks").mkdir()
    (root / "clip.yaml").write_text(
        "format: skysense-clip/1\nfps: 5\n"
        "camera: {width: 64, height: 48, fx: 60, fy: 60, cx: 32, cy: 24, dist: [0, 0, 0, 0]}\n"
        "origin: {lat: 47.9, lon: 11.6, alt: 900}\nvendor: other-tool\n"
    )
    rows = ["t,frame,lat,lon,alt,roll,pitch,yaw,pan,tilt,gimbal_roll,extra"]  # other column order
    for i in range(n):
        rows.append(f"{0.2 * i},{i},47.9,11.6,900,0,0,0,0,0,0,x")
        cv2.imwrite(
            str(root / "frames" / f"{i:06d}.jpg"), np.full((size[1], size[0], 3), 90, np.uint8)
        )
        if i % 2 == 0:  # masks for some frames only: allowed
            cv2.imwrite(
                str(root / "masks" / f"{i:06d}.png"), np.zeros((size[1], size[0]), np.uint8)
            )
    (root / "meta.csv").write_text("\n".join(rows) + "\n")
    (root / "truth.yaml").write_text(
        "clouds:\n- {name: a, center_ned: [1000, 0, -100], size_ned: [300, 300, 200]}\n"
    )
    return root


def test_clip_from_another_tool_passes(tmp_path, capsys):
    clip = _write_clip(tmp_path / "clip")
    rc, out = _run(capsys, clip)
    assert rc == 0, out
    assert "4 frames" in out


def test_clip_planted_problems_are_named(tmp_path, capsys):
    clip = _write_clip(tmp_path / "clip", n=6)
    y = (clip / "clip.yaml").read_text().replace("fps: 5", "fps: -1").replace("fx: 60", "fx: zero")
    (clip / "clip.yaml").write_text(y)
    rows = (clip / "meta.csv").read_text().splitlines()
    rows[3] = rows[3].replace("0.4,2,", "0.1,2,", 1)  # time goes back (line 4)
    rows[4] = rows[4].replace(",3,", ",2,", 1)  # frame repeated (line 5)
    rows[5] = rows[5].replace(",4,", ",4.5,", 1)  # not an integer frame (line 6)
    rows.append("1.4,9,47.9,11.6,900,0,0,0,0,0,0,x")  # frame 9 has no image (line 8)
    (clip / "meta.csv").write_text("\n".join(rows) + "\n")
    cv2.imwrite(str(clip / "masks" / "000000.png"), np.zeros((10, 10), np.uint8))  # wrong size
    (clip / "frames" / "000001.jpg").write_bytes(b"")
    (clip / "truth.yaml").write_text("clouds:\n- {center_ned: [0, 0, 0], size_ned: [100, 0, 5]}\n")
    rc, out = _run(capsys, clip)
    assert rc == 1
    expected = [
        ("clip.yaml", "fps must be a positive number"),
        ("clip.yaml", "camera.fx must be a number"),
        ("meta.csv:4", "does not increase"),
        ("meta.csv:5", "frame 2 repeated"),
        ("meta.csv:6", "non-negative integer"),
        ("meta.csv:8", "frames/000009.png|jpg missing"),
        ("000000.png", "mask is 10x10 but its frame is 64x48"),
        ("000001.jpg", "empty file"),
        ("truth.yaml", "size_ned must be positive"),
    ]
    lines = out.strip().splitlines()
    for where, what in expected:
        assert any(where in line and what in line for line in lines), (where, what, out)
    assert len(lines) == len(expected), out


def test_missing_meta_columns_and_files(tmp_path):
    clip = _write_clip(tmp_path / "clip", n=2)
    (clip / "meta.csv").write_text("frame,t\n0,0\n")
    probs = check_clip(clip)
    assert len(probs) == 1 and "missing columns lat, lon" in probs[0].message and probs[0].line == 1
    (clip / "clip.yaml").unlink()
    assert any("clip.yaml missing" in str(p) for p in check_clip(clip))
