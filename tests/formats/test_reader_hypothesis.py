"""Issue 25 part 5b: the clip.yaml, meta.csv and bag-metadata readers, fed any value.

Each property: the reader gives a valid object (finite numbers where numbers are read) or
problems of one line each naming the key, never a traceback, a hang or a large allocation
(``tracemalloc`` peak under ``BUDGET``). Every document is a valid one with one key replaced,
so the example reaches the check of that key instead of stopping at a missing one.
"""

from __future__ import annotations

import copy
import csv
import io
import math
import tracemalloc
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from skysense.bags.metadata import check_metadata
from skysense.core.errors import DataError
from skysense.core.problems import Problems
from skysense.formats.clip import clip_yaml_dict
from skysense.formats.clip_types import ClipInfo
from skysense.formats.clip_yaml import parse_clip_yaml
from skysense.formats.meta_csv import MAX_FRAME, META_COLUMNS, scan_meta_csv
from skysense.geometry import Camera, GeoOrigin

SETTINGS = settings(max_examples=50, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])
#: the most a reader may allocate for a document of a few hundred bytes
BUDGET = 5_000_000

SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e308, -1e-320, 2**63, "", "abc", "1.5", "nan", "[1, 2"]),
    st.text(max_size=8),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=4)
    | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=8,
)
#: three-number lists: the shape most keys want, so the values inside are what is tested
TRIPLES = st.lists(SCALARS, min_size=3, max_size=3)

CLIP = {
    "format": "skysense-clip/1",
    "fps": 10.0,
    "camera": {"width": 80, "height": 60, "fx": 69.0, "fy": 72.0, "cx": 40.0, "cy": 30.0,
               "dist": [0.0, 0.0, 0.0, 0.0, 0.0]},
    "origin": {"lat": 47.95, "lon": 11.6, "alt": 1500.0},
    "lever_arm_body": [0.5, 0.0, -0.2],
    "nav_accuracy": {"position_m": 1.0, "attitude_deg": 0.05, "time_offset_s": 0.0},
    "wind_ned": [3.0, -2.0, 0.0],
    "terrain_alt_m": 500.0,
    "time_origin_ns": 1_700_000_000_000_000_000,
    "sim": {"truth_time_s": 0.0},
}
CLIP_KEYS = ["format", "fps", "camera", "camera.width", "camera.fx", "camera.cx",
             "camera.dist", "origin", "origin.lat", "origin.alt", "lever_arm_body",
             "nav_accuracy", "nav_accuracy.position_m", "nav_accuracy.time_offset_s",
             "wind_ned", "terrain_alt_m", "time_origin_ns", "sim", "sim.truth_time_s",
             "truth_motion"]


def _replaced(doc: dict, dotted: str, value: object) -> dict:
    out = copy.deepcopy(doc)
    *parents, last = dotted.split(".")
    node = out
    for k in parents:
        node = node[k]
    node[last] = value
    return out


def _within_budget(fn, *args):
    tracemalloc.start()
    try:
        result = fn(*args)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < BUDGET, f"{fn.__name__} allocated {peak:,} bytes"
    return result


def _one_line_each(probs: Problems) -> None:
    for p in probs:
        assert "\n" not in str(p) and str(p).strip(), repr(str(p))


def _finite_info(info: ClipInfo) -> None:
    cam = info.camera
    numbers = [info.fps, cam.fx, cam.fy, cam.cx, cam.cy, *cam.dist, *info.lever_arm_body,
               info.origin.lat, info.origin.lon, info.origin.alt,
               info.nav_accuracy.position_m, info.nav_accuracy.attitude_deg]
    assert all(math.isfinite(v) for v in numbers), numbers
    assert info.fps > 0 and cam.width >= 1 and cam.height >= 1
    assert all(abs(v) <= 100 for v in info.lever_arm_body)
    assert max(cam.fx, cam.fy) <= 1e7 and all(abs(v) <= 1e4 for v in cam.dist)
    assert -cam.width <= cam.cx <= 2 * cam.width and -cam.height <= cam.cy <= 2 * cam.height
    assert info.nav_accuracy.position_m <= 1e5 and info.nav_accuracy.attitude_deg <= 180
    assert all(abs(v) <= 150 for v in info.extra.get("wind_ned", ()))
    sim = info.extra.get("sim", {})
    assert math.isfinite(sim.get("truth_time_s", 0.0))


@SETTINGS
@given(key=st.sampled_from(CLIP_KEYS), value=st.one_of(VALUES, TRIPLES))
@example(key="lever_arm_body", value=["a", "b", "c"])
@example(key="lever_arm_body", value=[1e300, 0, 0])  # a unit slip, not a lever arm
@example(key="camera.fx", value=1e300)
@example(key="camera.cx", value=-1e300)
@example(key="wind_ned", value=[1e300, 0, 0])
@example(key="nav_accuracy.position_m", value=1e300)
def test_clip_yaml_any_value_gives_a_header_or_a_line_naming_the_key(key, value) -> None:
    doc = _replaced(CLIP, key, value)
    # through YAML text, as a file gives it (tuples and such never reach the reader)
    doc = yaml.safe_load(yaml.safe_dump(doc))
    probs = Problems()
    info = _within_budget(parse_clip_yaml, doc, Path("clip.yaml"), probs)
    _one_line_each(probs)
    if info is None:
        assert probs
        top = key.split(".")[0]
        assert any(top in p.message for p in probs), (key, value, [str(p) for p in probs])
    else:
        assert not probs
        _finite_info(info)


@SETTINGS
@given(text=st.text(max_size=200))
def test_clip_yaml_any_text_is_a_header_or_one_line(text: str, tmp_path: Path) -> None:
    from skysense.formats.clip import inspect_clip

    (tmp_path / "clip.yaml").write_text(text, encoding="utf-8")
    clip, probs = _within_budget(inspect_clip, tmp_path)
    assert clip is None and probs  # no meta.csv, no frames: never a clip
    _one_line_each(probs)


CELLS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(2**80), 2**80).map(str),
    st.sampled_from(["", "nan", "inf", "-inf", "1e309", "-1e309", "0x10", "1_000", " 3 ",
                     "1e9", "999999999", "1000000000", "NaN", "abc", "1e200", "-1e200"]),
    st.text(max_size=10),
)
ROW0 = ["0", "0.0", "47.95", "11.6", "1500.0", "0", "0", "0", "0", "0", "0"]


@SETTINGS
@given(cells=st.lists(st.tuples(st.integers(0, len(META_COLUMNS) - 1), CELLS), max_size=6),
       rows=st.integers(1, 4))
@example(cells=[(1, "inf")], rows=1)  # t = inf was kept as a row
@example(cells=[(4, "1e200")], rows=3)  # the jump check squared 1e200: OverflowError
@example(cells=[(0, "1e300")], rows=1)  # a 300-digit frame file name: OSError at the lookup
def test_meta_csv_any_cell_gives_rows_or_lines_naming_the_column(
    cells, rows, tmp_path: Path
) -> None:
    table = [[str(i) if c == 0 else str(float(i) / 10) if c == 1 else v
              for c, v in enumerate(ROW0)] for i in range(rows)]
    for n, (col, text) in enumerate(cells):
        table[n % rows][col] = text
    buf = io.StringIO()
    csv.writer(buf).writerows([list(META_COLUMNS), *table])
    path = tmp_path / "meta.csv"
    path.write_text(buf.getvalue(), encoding="utf-8")
    probs = Problems()
    got, lines = _within_budget(scan_meta_csv, path, probs)
    _one_line_each(probs)
    assert len(got) == len(lines) <= rows
    for p in probs:
        assert p.line is None or 1 <= p.line <= rows + 1
    if not probs:
        assert len(got) == rows
        for row in got:
            assert isinstance(row["frame"], int) and 0 <= row["frame"] <= MAX_FRAME
            # a cell is a finite number, or NaN (empty / nan: the frame is skipped and counted)
            assert all(math.isfinite(row[k]) or math.isnan(row[k]) for k in META_COLUMNS)
            assert math.isfinite(row["t"]) or math.isnan(row["t"])


BLOCK = {
    "format": "skysense-bag/1",
    "clip": dict(CLIP),
    "truth": [{"name": "c1", "center_ned": [15000.0, 0.0, -500.0],
               "size_ned": [4000.0, 4000.0, 1000.0]}],
    "time_origin_ns": 1_700_000_000_000_000_000,
    "conventions": "ned/frd",
    "topics": {"image": "/camera/image_raw", "position": "/ins/fix"},
}
BLOCK_KEYS = ["time_origin_ns", "clip", "clip.lever_arm_body", "clip.fps", "clip.camera",
              "clip.origin", "clip.nav_accuracy", "clip.wind_ned", "clip.sim", "truth",
              "truth.0", "conventions", "topics", "topics.image"]
#: clip.yaml keys an import sets itself (bags.read._OWN_KEYS)
OWN = ("format", "fps", "camera", "origin", "lever_arm_body", "time_origin_ns", "bag")


def _replaced_block(key: str, value: object) -> dict:
    if key == "truth.0":
        out = copy.deepcopy(BLOCK)
        out["truth"][0] = value
        return out
    return _replaced(BLOCK, key, value)


def _as_import_uses_it(block: dict) -> None:
    """What bags.read and bags.plan do with a checked block: none of it may raise, and the
    clip.yaml the import writes from it must read back."""
    from skysense.bags.conventions import Conventions
    from skysense.formats.clip_yaml import parse_truth

    int(block.get("time_origin_ns", 0))
    recorded = block.get("clip") or {}
    lever = tuple(float(v) for v in recorded.get("lever_arm_body", (0.0, 0.0, 0.0)))
    float(recorded.get("fps", 1.0))
    if block.get("conventions"):
        Conventions.parse(block["conventions"])
    (block.get("topics") or {}).get("image")
    if block.get("truth"):
        parse_truth({"clouds": block["truth"]}, Path("bag"))
    extra = {k: v for k, v in recorded.items() if k not in OWN}
    info = ClipInfo(10.0, Camera(80, 60, 69.0, 72.0, 40.0, 30.0, (0.0,) * 5),
                    GeoOrigin(47.95, 11.6, 1500.0), lever, extra)
    probs = Problems()
    parse_clip_yaml(yaml.safe_load(yaml.safe_dump(clip_yaml_dict(info))), Path("c"), probs)
    assert not probs, [str(p) for p in probs]


@SETTINGS
@given(key=st.sampled_from(BLOCK_KEYS), value=st.one_of(VALUES, TRIPLES))
def test_bag_metadata_any_value_is_usable_or_one_line_naming_the_key(key, value) -> None:
    block = yaml.safe_load(yaml.safe_dump(_replaced_block(key, value)))
    try:
        got = _within_budget(check_metadata, block, Path("flight"))
    except DataError as exc:
        text = str(exc)
        assert "\n" not in text and text.startswith("flight: custom_data skysense."), text
        top = key.split(".")[0]
        assert f"skysense.{top}" in text, (key, text)
        return
    assert got is block
    _as_import_uses_it(got)


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("clip.lever_arm_body", ["a", "b", "c"],
         "skysense.clip.lever_arm_body must be three numbers, got ['a', 'b', 'c']"),
        ("time_origin_ns", "abc",
         "skysense.time_origin_ns must be a whole number of ns in [0, 2^63), got 'abc'"),
        ("time_origin_ns", -5, "got -5"),
        ("clip.fps", "ten", "skysense.clip.fps must be a positive number, got 'ten'"),
        ("truth.0", {"center_ned": [1, 2], "size_ned": [1, 1, 1]},
         "skysense.truth[0].center_ned must be three numbers"),
        ("conventions", "up/down", "skysense.conventions must be WORLD/BODY"),
        ("topics", ["/a"], "skysense.topics must map roles to topic names"),
    ],
)
def test_bag_metadata_issue_cases(key, value, expected) -> None:
    with pytest.raises(DataError) as err:
        check_metadata(_replaced_block(key, value), Path("flight"))
    assert str(err.value).startswith("flight: custom_data ") and expected in str(err.value)
