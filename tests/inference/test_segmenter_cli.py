"""``skysense segment``: masks, orange-contour overlays, a detections table; bad input exits 1."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from skysense.cli import main

pytest.importorskip("onnx")
from skysense.export.fixed_model import write_fixed_output_model


@pytest.fixture
def model(tmp_path):
    rows = np.zeros((4 + 1 + 32, 84), np.float32)
    rows[:5, 0] = [20, 20, 16, 16, 0.9]  # one cloud, box 12..28 at 64x64
    rows[5, 0] = 1.0
    protos = np.zeros((32, 16, 16), np.float32)
    protos[0] = 1.0
    return write_fixed_output_model(tmp_path / "m.onnx", rows, protos,
                                    metadata={"names": {0: "cloud"}, "task": "segment"})


def test_segment_writes_masks_overlays_and_table(tmp_path, model, capsys) -> None:
    a, b = tmp_path / "a.png", tmp_path / "sub" / "a.png"
    b.parent.mkdir()
    cv2.imwrite(str(a), np.full((64, 64, 3), 40, np.uint8))
    cv2.imwrite(str(b), np.full((128, 128), 40, np.uint8))  # grayscale, 2x: box 24..56
    out = tmp_path / "out"
    rc = main(["segment", "--model", str(model), str(a), str(b), "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    mask = cv2.imread(str(out / "masks" / "a.png"), cv2.IMREAD_UNCHANGED)
    assert mask.shape == (64, 64) and (mask[12:28, 12:28] == 255).all() and mask.sum() == 255 * 256
    big = cv2.imread(str(out / "masks" / "a_1.png"), cv2.IMREAD_UNCHANGED)
    assert (big > 0).sum() == 32 * 32
    over = cv2.imread(str(out / "overlays" / "a.png"))
    orange = np.all(np.abs(over.astype(int) - (0, 165, 255)) < 40, axis=2)
    assert orange[10:30, 10:30].any() and not orange[40:, 40:].any()
    assert (over[50, 50] == 40).all()  # away from the contour the image is unchanged
    table = (out / "detections.csv").read_text().splitlines()
    assert table[0].startswith("image,instance,class,name,score") and len(table) == 3
    assert ",cloud,0.90000,12.00,12.00,28.00,28.00,256" in table[1]


def test_segment_bad_inputs_are_one_line_exit_1(tmp_path, model, capsys) -> None:
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"nope")
    notmodel = tmp_path / "x.onnx"
    notmodel.write_text("hello")
    for args in (["--model", str(model), str(junk)], ["--model", str(notmodel), str(junk)]):
        rc = main(["segment", *args, "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        lines = [ln for ln in err.splitlines() if "%|" not in ln and ln.strip()]  # not tqdm's
        assert rc == 1 and len(lines) == 1 and lines[0].startswith("error:")
        assert ("junk.png" in err) if "m.onnx" in args[1] else ("x.onnx" in err)


def _instances(out) -> int:
    return len((out / "detections.csv").read_text().splitlines()) - 1


def test_segment_conf_defaults_to_the_models_own_and_conf_overrides_it(tmp_path, capsys) -> None:
    rows = np.zeros((4 + 1 + 32, 84), np.float32)
    rows[:5, 0] = [20, 20, 16, 16, 0.9]
    rows[5, 0] = 1.0
    protos = np.zeros((32, 16, 16), np.float32)
    protos[0] = 1.0
    strict = write_fixed_output_model(tmp_path / "strict.onnx", rows, protos,
                                      metadata={"names": {0: "cloud"}, "conf": 0.95})
    img = tmp_path / "a.png"
    cv2.imwrite(str(img), np.full((64, 64, 3), 40, np.uint8))
    runs = {"own": [], "given": ["--conf", "0.5"]}
    for name, extra in runs.items():
        out = tmp_path / name
        assert main(["segment", "--model", str(strict), str(img), "--out", str(out), *extra]) == 0
        runs[name] = (_instances(out), capsys.readouterr().out)
    assert runs["own"][0] == 0 and "conf 0.95 (the model's own)" in runs["own"][1]
    assert runs["given"][0] == 1 and "conf 0.5 (given)" in runs["given"][1]


def test_segment_a_very_high_conf_finds_nothing(tmp_path, model, capsys) -> None:
    img = tmp_path / "a.png"
    cv2.imwrite(str(img), np.full((64, 64, 3), 40, np.uint8))
    assert main(["segment", "--model", str(model), str(img), "--out", str(tmp_path / "d")]) == 0
    assert _instances(tmp_path / "d") == 1  # no conf in the file: 0.25 keeps the 0.9 cloud
    assert main(["segment", "--model", str(model), str(img), "--out", str(tmp_path / "h"),
                 "--conf", "0.99"]) == 0
    assert _instances(tmp_path / "h") == 0
    mask = cv2.imread(str(tmp_path / "h" / "masks" / "a.png"), cv2.IMREAD_UNCHANGED)
    assert not mask.any()
    capsys.readouterr()
    assert main(["segment", "--model", str(model), str(img), "--out", str(tmp_path / "x"),
                 "--conf", "2"]) == 2  # a usage error
    assert "--conf" in capsys.readouterr().err
