"""Memory bounded before decoding (issue 25, part 2): sizes come from headers and shapes.

A 30000x30000 PNG of one colour is 2.6 MB on disk and 2.7 GB decoded; a model may declare a
65536x65536 input; ``grid.cell_m: 0.01`` asks for a 4000001x4000001 window. Each is refused
from its header or shape with the figure, before anything that size exists. The PNGs here are
written without their pixels (``skysense.testing.zero_png``: one deflate block of zero rows
repeated, so building one costs milliseconds and no pixel buffer), and they are valid: without
the checks they would decode.
"""

from __future__ import annotations

import io
import json
import os
import re
import struct
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
import yaml

from skysense.core.errors import ConfigError, DataError, ModelFormatError
from skysense.core.limits import (
    check_buffer,
    check_pixels,
    format_bytes,
    max_buffer_bytes,
    max_pixels,
    megapixels,
)
from skysense.formats.images import image_size_from_header, read_image, read_mask
from skysense.testing import huge_input_onnx, image_bag, zero_png

ASSETS = Path(__file__).resolve().parents[2] / "src" / "skysense" / "assets"
SHIPPED = ASSETS / "skysense-cloud.onnx"
BIG = "30000x30000 = 900 MP is over the 100 MP limit (SKYSENSE_MAX_PIXELS"
BIG_RE = re.escape(BIG)
RSS_LIMIT_MB = 1536


@pytest.fixture(scope="module")
def big_png() -> bytes:
    return zero_png(30000, 30000)


def test_zero_png_is_a_real_png() -> None:
    img = cv2.imdecode(np.frombuffer(zero_png(300, 7), np.uint8), cv2.IMREAD_UNCHANGED)
    assert img.shape == (7, 300, 3) and img.max() == 0
    grey = cv2.imdecode(np.frombuffer(zero_png(5, 1000, 0), np.uint8), cv2.IMREAD_UNCHANGED)
    assert grey.shape == (1000, 5)


def test_limits_their_defaults_figures_and_overrides(monkeypatch) -> None:
    monkeypatch.delenv("SKYSENSE_MAX_PIXELS", raising=False)
    monkeypatch.delenv("SKYSENSE_MAX_BUFFER_MB", raising=False)
    assert max_pixels() == 100_000_000 and max_buffer_bytes() == 2048 * 2**20
    check_pixels(10000, 10000, "a.png")  # exactly 100 MP is allowed
    with pytest.raises(DataError, match=r"a\.png: image 10000x10001 = 100 MP is over") as e:
        check_pixels(10000, 10001, "a.png")
    assert str(e.value).count("\n") == 0
    assert megapixels(900_000_000) == "900 MP" and megapixels(12_345_678) == "12.3 MP"
    # 3 x 65536^2 float32 = 48 GiB; 4000001^2 float64 = 116 TiB (the traceback)
    assert format_bytes(3 * 65536**2 * 4) == "48 GiB"
    assert format_bytes(4_000_001**2 * 8) == "116 TiB"
    assert format_bytes(2 * 2**30) == "2 GiB" and format_bytes(1023) == "1023 B"
    monkeypatch.setenv("SKYSENSE_MAX_PIXELS", "1_000_000_000")
    check_pixels(30000, 30000, "a.png")
    monkeypatch.setenv("SKYSENSE_MAX_BUFFER_MB", "1")
    check_buffer(2**20, "x", None)
    with pytest.raises(ConfigError, match=r"^cfg\.yaml: x needs 1 MiB, over the 1 MiB budget "
                       r"\(SKYSENSE_MAX_BUFFER_MB\); lower it$"):
        check_buffer(2**20 + 1, "x", "cfg.yaml", "lower it")
    monkeypatch.setenv("SKYSENSE_MAX_PIXELS", "lots")
    with pytest.raises(ConfigError, match="SKYSENSE_MAX_PIXELS must be a positive whole number"):
        max_pixels()


def test_sizes_from_headers_of_every_format(tmp_path: Path, big_png: bytes) -> None:
    img = np.zeros((20, 30, 3), np.uint8)
    for ext in (".png", ".jpg", ".bmp", ".tif", ".webp"):
        ok, buf = cv2.imencode(ext, img)
        assert ok and image_size_from_header(buf.tobytes()) == (30, 20), ext
    assert image_size_from_header(big_png) == (30000, 30000)
    (tmp_path / "big.png").write_bytes(big_png)
    assert image_size_from_header(tmp_path / "big.png") == (30000, 30000)
    assert image_size_from_header(b"not an image at all") is None
    ok, jpg = cv2.imencode(".jpg", img)
    filled = jpg.tobytes()[:2] + b"\xff\xff" + jpg.tobytes()[2:]  # fill bytes before a marker
    assert cv2.imdecode(np.frombuffer(filled, np.uint8), 1).shape == (20, 30, 3)
    assert image_size_from_header(filled) == (30, 20)
    # past Pillow's own decompression-bomb limit (179 MP), which would refuse without a size
    from PIL import Image

    buf = io.BytesIO()
    Image.new("L", (4, 4)).save(buf, "BMP")
    bmp = bytearray(buf.getvalue())
    bmp[18:26] = struct.pack("<ii", 30000, 30000)  # BITMAPINFOHEADER width, height
    assert image_size_from_header(bytes(bmp)) == (30000, 30000)


def test_readers_refuse_from_the_header(tmp_path: Path, big_png: bytes) -> None:
    p = tmp_path / "big.png"
    p.write_bytes(big_png)
    for read in (read_image, read_mask):
        with pytest.raises(DataError, match=f"big.png: image {BIG_RE}"):
            read(p)


def test_bag_messages_refuse_before_decoding(big_png: bytes) -> None:
    from skysense.bags.messages import MessageError, compressed_payload, image_array

    msg = SimpleNamespace(format="png", data=np.frombuffer(big_png, np.uint8))
    with pytest.raises(MessageError, match=r"compressed image \(png\) " + BIG_RE):
        compressed_payload(msg)
    raw = SimpleNamespace(encoding="bgr8", width=30000, height=30000, step=90000,
                          data=np.zeros(16, np.uint8))
    with pytest.raises(MessageError, match=r"image \(bgr8\) " + BIG_RE):
        image_array(raw)


def test_grid_budget_at_the_cell_size_boundary(monkeypatch) -> None:
    from skysense.inference.config import GridConfig
    from skysense.inference.grid import check_grid_budget, window_size

    monkeypatch.delenv("SKYSENSE_MAX_BUFFER_MB", raising=False)
    # S = 2 ceil(20000 / cell) + 1; 96 B a cell against 2 GiB = 2147483648 B
    assert window_size(20000.0, 9.0) == 4447 and window_size(20000.0, 8.0) == 5001
    check_grid_budget(GridConfig(cell_m=300.0), "p.yaml")
    check_grid_budget(GridConfig(cell_m=9.0), "p.yaml")  # 4447^2 x 96 = 1.90e9 B
    with pytest.raises(ConfigError) as e:  # 5001^2 x 96 = 2.40e9 B
        check_grid_budget(GridConfig(cell_m=8.0), "p.yaml")
    assert str(e.value) == (
        "p.yaml: grid.cell_m 8: the 2D grid's ±20 km window of 5001x5001 cells (96 B a cell) "
        "needs 2.24 GiB, over the 2 GiB budget (SKYSENSE_MAX_BUFFER_MB); use a larger "
        "grid.cell_m")


def test_model_input_budget(monkeypatch) -> None:
    from skysense.inference.segmenter import Segmenter

    # the shipped 1x3x288x384 float32 input: 288 x 384 px x (3 x 4 + 3 + 8) B = 2.43 MiB
    monkeypatch.setenv("SKYSENSE_MAX_BUFFER_MB", "2")
    with pytest.raises(ModelFormatError) as e:
        Segmenter(SHIPPED)
    assert str(e.value) == (
        f"{SHIPPED}: input 'images' of 1x3x288x384 float32 (with its letterboxed image and "
        "mask prototypes) needs 2.43 MiB, over the 2 MiB budget (SKYSENSE_MAX_BUFFER_MB); "
        "export the model at a smaller imgsz")
    monkeypatch.setenv("SKYSENSE_MAX_BUFFER_MB", "3")
    assert Segmenter(SHIPPED).input_shape == (288, 384)


def test_coco_record_over_the_limit(tmp_path: Path) -> None:
    from skysense.datasets import open_dataset

    (tmp_path / "images").mkdir()
    (tmp_path / "annotations").mkdir()
    cv2.imwrite(str(tmp_path / "images" / "a.png"), np.zeros((40, 50, 3), np.uint8))
    data = {"images": [{"id": 7, "file_name": "a.png", "width": 30000, "height": 30000}],
            "categories": [{"id": 1, "name": "cloud"}],
            "annotations": [{"id": 1, "image_id": 7, "category_id": 1, "iscrowd": 0,
                             "segmentation": [[10, 10, 30, 10, 30, 30]]}]}
    (tmp_path / "annotations" / "instances_train.json").write_text(json.dumps(data))
    with pytest.raises(DataError, match="instances_train.json: image 7's record: " + BIG_RE):
        open_dataset(tmp_path, "train")[0].masks  # noqa: B018 - the read is the test


# ---------------------------------------------------------------------------------------------
# the cases through the command line, in one child process that reports its peak RSS

_CHILD = r"""
import contextlib, io, json, resource, sys
# address space, MiB: a regression fails with MemoryError instead of exhausting the machine
# (the cases themselves reach about 1 GiB of it on 2 cores; threads add more on big machines)
limit = int(sys.argv[2]) * 2**20
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
from skysense.cli import main
report = []
for name, args in json.loads(sys.argv[1]):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(args)
        except MemoryError:
            rc = "MemoryError"
    try:  # this process's own high-water mark (ru_maxrss would include the parent's at spawn)
        status = open("/proc/self/status").read()
        rss = int(status.split("VmHWM:")[1].split()[0]) / 1024
    except (OSError, IndexError):
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    report.append({"case": name, "rc": rc, "out": out.getvalue(), "err": err.getvalue(),
                   "rss_mb": rss})
print(json.dumps(report))
"""


def _write_cases(tmp: Path, big: bytes, tiny_clip) -> tuple[list, dict]:
    """The issue's inputs, and the problem line each command must print."""
    clip = tiny_clip(tmp / "clip", n=3, size=(64, 48))
    (clip / "frames" / "000001.png").write_bytes(big)
    cam = tiny_clip(tmp / "cam", n=2, size=(64, 48), masks=False)
    info = yaml.safe_load((cam / "clip.yaml").read_text())
    info["camera"].update(width=30000, height=30000, cx=15000.0, cy=15000.0)
    (cam / "clip.yaml").write_text(yaml.safe_dump(info))
    for f in (cam / "frames").iterdir():
        f.write_bytes(big)
    ds = tmp / "pairs"
    for sub in ("images", "masks"):
        (ds / sub).mkdir(parents=True)
    for i in range(2):
        cv2.imwrite(str(ds / "images" / f"{i}.png"), np.full((24, 32, 3), 99, np.uint8))
        cv2.imwrite(str(ds / "masks" / f"{i}.png"), np.full((24, 32), 255, np.uint8))
    (ds / "images" / "1.png").write_bytes(big)
    (tmp / "big.png").write_bytes(big)
    text = (Path(__file__).resolve().parents[2] / "configs" / "pipeline" / "default.yaml")
    cfg = tmp / "pipeline.yaml"
    cfg.write_text(text.read_text().replace("cell_m: 300.0", "cell_m: 0.01"))
    assert "cell_m: 0.01" in cfg.read_text()
    cases = [
        ("data check clip", ["data", "check", str(clip)]),
        ("run, camera declared 30000x30000", ["run", "--clip", str(cam), "--out",
                                              str(tmp / "r1"), "--no-report"]),
        ("data check dataset", ["data", "check", str(ds)]),
        ("segment", ["segment", "--model", str(SHIPPED), str(tmp / "big.png"), "--out",
                     str(tmp / "s1")]),
        ("run, grid.cell_m 0.01", ["run", "--clip", str(tiny_clip(tmp / "ok", n=2)), "--config",
                                   str(cfg), "--out", str(tmp / "r2"), "--no-report"]),
    ]
    lines = {
        "data check clip": f"{clip}/frames/000001.png: frame {BIG}",
        "run, camera declared 30000x30000": f"error: {cam}/clip.yaml: camera {BIG}",
        "data check dataset": f"{ds}/images/1.png: image {BIG}",
        "segment": f"error: {tmp}/big.png: image {BIG}",
        "run, grid.cell_m 0.01": (
            f"error: {cfg}: grid.cell_m 0.01: the 2D grid's ±20 km window of 4000001x4000001 "
            "cells (96 B a cell) needs 1.36 PiB, over the 2 GiB budget"),
    }
    return cases, lines


def _bag_case(tmp: Path, big: bytes) -> tuple[list, dict]:
    """A ROS 2 bag (rosbags writes it) whose third CompressedImage is the 30000x30000 PNG; fix,
    IMU and camera info are there, so that image is the only problem."""
    small = zero_png(32, 24)
    bag = image_bag(tmp / "flight", [small, small, big, small])
    args = ["data", "import-bag", str(bag), "--out", str(tmp / "c"),
            "--image-topic", "/cam/compressed", "--fixed-gimbal", "0,0,0"]
    return [("import-bag", args)], {
        "import-bag": f"{bag}: topic /cam/compressed: compressed image (png) {BIG}"}


def _huge_model_case(tmp: Path) -> tuple[list, dict]:
    """An ONNX model declaring a 1x3x65536x65536 input (needs the onnx package to write)."""
    pytest.importorskip("onnx")
    path = huge_input_onnx(tmp / "huge.onnx")
    cv2.imwrite(str(tmp / "small.png"), np.zeros((24, 32, 3), np.uint8))
    args = ["segment", "--model", str(path), str(tmp / "small.png"), "--out", str(tmp / "s2")]
    # 65536^2 px x 23 B = 92 GiB
    return [("segment, model input 65536x65536", args)], {
        "segment, model input 65536x65536": (
            f"error: {path}: input 'images' of 1x3x65536x65536 float32 (with its letterboxed "
            "image and mask prototypes) needs 92 GiB, over the 2 GiB budget")}


def test_each_case_one_line_exit_1_and_small_peak_rss(tmp_path: Path, big_png, tiny_clip):
    cases, lines = _write_cases(tmp_path, big_png, tiny_clip)
    more, more_lines = _bag_case(tmp_path, big_png)
    cases, lines = cases + more, {**lines, **more_lines}
    try:
        more, more_lines = _huge_model_case(tmp_path)
        cases, lines = cases + more, {**lines, **more_lines}
    except pytest.skip.Exception:
        pass  # a runtime-only install: the model case is covered by test_model_input_budget
    env = {k: v for k, v in os.environ.items() if not k.startswith("SKYSENSE_MAX_")}
    env.update(NO_ALBUMENTATIONS_UPDATE="1")
    proc = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(cases), str(8 * 1024)],
                          capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    print("\npeak RSS of the child after each case (MB):")
    for r in report:
        print(f"  {r['case']}: {r['rss_mb']:.0f}")
    for r in report:
        said = [ln for ln in (r["err"] + r["out"]).splitlines() if "over the" in ln]
        assert r["rc"] == 1, r
        assert len(said) == 1 and said[0].startswith(lines[r["case"]]), (r["case"], said)
        assert "Traceback" not in r["err"]
        assert r["rss_mb"] < RSS_LIMIT_MB, r["case"]


def test_grid_budget_where_configs_are_loaded(tmp_path: Path) -> None:
    """A campaign refuses the config before any run; a Pipeline built in code refuses too."""
    from skysense.campaign.expand import _load
    from skysense.geometry import Camera
    from skysense.inference.config import load_pipeline_config
    from skysense.inference.pipeline import Pipeline

    text = (Path(__file__).resolve().parents[2] / "configs" / "pipeline" / "default.yaml")
    cfg = tmp_path / "fine.yaml"
    cfg.write_text(text.read_text().replace("cell_m: 300.0", "cell_m: 0.01"))
    with pytest.raises(ConfigError, match=rf"^camp\.yaml: configs\[0\]: {re.escape(str(cfg))}: "
                       r"grid\.cell_m 0\.01: .* needs 1\.36 PiB"):
        _load(str(cfg), {}, "configs[0]", "camp.yaml", {})
    with pytest.raises(ConfigError, match=r"^grid\.cell_m 0\.01: the 2D grid's ±20 km window"):
        Pipeline(load_pipeline_config(cfg), None, Camera.from_fov(64, 48, 60.0, 45.0))
