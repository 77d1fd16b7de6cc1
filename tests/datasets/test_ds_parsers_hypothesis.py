"""Arbitrary text into the label parser and the dataset-yaml reader: a clear error or a
correct parse, never a crash or a silently wrong mask."""

from __future__ import annotations

import re

import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from skysense.core.errors import DataError
from skysense.datasets.dsyaml import parse_dataset_yaml
from skysense.datasets.labels import COORD_TOLERANCE, LabelError, parse_labels
from skysense.datasets.polygons import denormalize_polygon, polygons_to_mask

_NUM = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

coord = st.floats(0, 1, allow_nan=False).map(lambda v: f"{v:.6f}")
valid_line = st.builds(
    lambda c, pts: " ".join([str(c), *pts]),
    st.integers(0, 2),
    st.lists(st.tuples(coord, coord), min_size=3, max_size=8).map(
        lambda ps: [v for p in ps for v in p]
    ),
)
noise = st.text(alphabet=st.characters(codec="utf-8"), max_size=40)
token = st.one_of(
    coord,
    st.sampled_from(
        [
            "nan",
            "inf",
            "-0.5",
            "1.5",
            "1e400",
            "0x1",
            "１",
            "1_0",
            "",
            " ",
            "\t",
            "\r",
            "\x0c",
            "-",
            ".",
            "1.",
            ".5",
            "2",
        ]
    ),
    noise,
)
label_text = st.one_of(
    st.lists(valid_line, max_size=5).map("\n".join),
    st.lists(st.one_of(valid_line, st.lists(token, max_size=12).map(" ".join)), max_size=6).map(
        "\n".join
    ),
    noise,
)


def _reference(line: str):
    """An independent reading of one line: ASCII decimal tokens only, else None."""
    toks = line.split()
    if not toks or not toks[0].isascii() or not toks[0].isdigit():
        return None
    if not all(_NUM.fullmatch(t) for t in toks[1:]):
        return None
    vals = np.array([float(t) for t in toks[1:]])
    if len(vals) < 6 or len(vals) % 2:
        return None
    return int(toks[0]), vals.reshape(-1, 2)


@SETTINGS
@given(label_text)
def test_label_parser_errors_clearly_or_parses_exactly(text):
    try:
        insts = parse_labels(text, "x.txt", num_classes=3)
    except LabelError as exc:
        # a clear error: file and line, and the line exists
        m = re.match(r"x\.txt:(\d+): \S", str(exc))
        assert m and 1 <= int(m.group(1)) <= len(text.split("\n"))
        return
    lines = text.split("\n")
    nonblank = [i for i, line in enumerate(lines, 1) if line.split()]
    assert [i.line for i in insts] == nonblank  # nothing dropped silently
    for inst in insts:
        ref = _reference(lines[inst.line - 1])
        assert ref is not None, lines[inst.line - 1]
        cls, pts = ref
        assert inst.cls == cls < 3
        assert np.all(
            np.abs(pts - inst.points) <= COORD_TOLERANCE
        )  # clipped at most by the tolerance
        assert inst.points.min() >= 0 and inst.points.max() <= 1
        # the mask drawn from the parse equals the mask drawn from the reference reading
        a = polygons_to_mask([denormalize_polygon(inst.points, 64, 48)], 48, 64)
        b = polygons_to_mask([denormalize_polygon(np.clip(pts, 0, 1), 64, 48)], 48, 64)
        assert np.array_equal(a, b)


@SETTINGS
@given(st.lists(valid_line, min_size=1, max_size=5))
def test_valid_label_lines_round_trip(lines):
    text = "\r\n".join(lines) + "\n"
    try:
        insts = parse_labels(text, "y.txt", num_classes=3)
    except LabelError as exc:
        assert "zero area" in str(exc)  # hypothesis found collinear points: refused, not drawn
        return
    assert len(insts) == len(lines)
    for inst, line in zip(insts, lines, strict=True):
        vals = np.array(line.split()[1:], float).reshape(-1, 2)
        assert inst.cls == int(line.split()[0]) and np.array_equal(inst.points, vals)


yaml_scalar = st.one_of(
    st.none(), st.booleans(), st.integers(-3, 5), st.floats(allow_nan=True), st.text(max_size=12)
)
yaml_value = st.recursive(
    yaml_scalar,
    lambda inner: st.one_of(
        st.lists(inner, max_size=3),
        st.dictionaries(st.one_of(st.integers(-1, 3), st.text(max_size=6)), inner, max_size=3),
    ),
    max_leaves=8,
)
yaml_doc = st.dictionaries(
    st.sampled_from(["path", "train", "val", "test", "names", "nc", "channels", "download", "x"]),
    st.one_of(
        yaml_value,
        st.sampled_from(["train/images", ".", "/nope"]),
        st.just({0: "cloud"}),
        st.just(["cloud", "sky"]),
    ),
    max_size=7,
)


def _check_parsed(y, path):
    assert y.names and all(isinstance(n, str) and n.strip() for n in y.names)
    assert y.channels in (None, 1, 3)
    assert y.splits["train"] or y.splits["val"]
    assert all(p.is_absolute() for v in y.splits.values() for p in v)


@SETTINGS
@given(
    st.one_of(st.text(max_size=200), yaml_doc.map(lambda d: yaml.safe_dump(d, allow_unicode=True)))
)
def test_yaml_reader_errors_clearly_or_parses(tmp_path_factory, text):
    path = tmp_path_factory.getbasetemp() / "data.yaml"
    try:
        y = parse_dataset_yaml(text, path)
    except DataError as exc:
        assert str(exc).startswith(f"{path}: ") and len(str(exc).splitlines()) == 1
        return
    _check_parsed(y, path)
    data = yaml.safe_load(text)
    names = data.get("names")
    if isinstance(names, list):
        assert list(y.names) == names
    elif isinstance(names, dict):
        assert list(y.names) == [names[i] for i in range(len(names))]


def test_yaml_reader_known_answers(tmp_path):
    y = parse_dataset_yaml(
        "path: ds\ntrain: [a/images, b/images]\nval: v\nnames: {1: sky, 0: cloud}\n"
        "nc: 2\nchannels: 1\ndownload: https://x\n",
        tmp_path / "d.yaml",
    )
    assert y.names == ("cloud", "sky") and y.channels == 1
    assert y.splits["train"] == [tmp_path / "ds/a/images", tmp_path / "ds/b/images"]
    for bad, msg in [
        ("names: {0: a, 2: b}\ntrain: t", "without gaps"),
        ("names: [a]\nnc: 2\ntrain: t", "nc is 2"),
        ("names: [a]\nchannels: 4\ntrain: t", "channels must be 1 or 3"),
        ("names: [a]", "neither train nor val"),
        ("names: [a, 3]\ntrain: t", r"names\[1\]"),
        ("train: t", "names missing"),
        ("names: [a]\ntrain: [t, 5]", "train must be a path"),
        ("names: [a\ntrain: t", "line 2: invalid YAML"),
    ]:
        try:
            parse_dataset_yaml(bad, tmp_path / "d.yaml")
        except DataError as exc:
            assert re.search(msg, str(exc)), (bad, str(exc))
        else:
            raise AssertionError(f"accepted {bad!r}")
