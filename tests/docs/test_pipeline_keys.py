"""docs/runtime.md's key tables are the pipeline's configuration: every key of PipelineConfig
is there once, nothing else is, and the paper / default columns are the values of the
shipped files (so a changed default or a new switch fails here until the page says it)."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from skysense.core.paths import known_configs
from skysense.inference.config import load_pipeline_config

PAGE = Path(__file__).resolve().parents[2] / "docs" / "runtime.md"
#: the page's value columns, one per shipped configs/pipeline/*.yaml
CONFIGS = ("paper", "default")


def _leaves(cfg: object, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            out.update(_leaves(value, f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = value
    return out


def _cell(value: object) -> str:
    """A value as the table writes it: on/off, – for None, lists in brackets, whole floats of
    100 and more without their .0."""
    if isinstance(value, bool):
        return "on" if value else "off"
    if value is None:
        return "–"
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_cell(v) for v in value) + "]"
    if isinstance(value, float) and value.is_integer() and abs(value) >= 100:
        return str(int(value))
    return str(value)


def _table_rows() -> dict[str, list[str]]:
    rows: dict[str, list[str]] = {}
    for line in PAGE.read_text(encoding="utf-8").splitlines():
        m = re.match(r"\| `([a-z0-9_.]+)` \|" + r" ([^|]*) \|" * len(CONFIGS), line)
        if m:
            assert m.group(1) not in rows, f"{m.group(1)} twice in {PAGE.name}"
            rows[m.group(1)] = [m.group(i + 2).strip() for i in range(len(CONFIGS))]
    return rows


def test_the_columns_are_the_shipped_configs() -> None:
    """A config added to or removed from configs/pipeline/ needs its column here and on the page."""
    assert sorted(known_configs("pipeline")) == sorted(CONFIGS)
    header = "| key | " + " | ".join(CONFIGS) + " | what it does |"
    assert PAGE.read_text(encoding="utf-8").count(header) >= 10  # one table per section


def test_every_key_once_and_no_other() -> None:
    keys = set(_leaves(load_pipeline_config("paper")))
    assert len(keys) > 70
    assert set(_table_rows()) == keys


@pytest.mark.parametrize("column", range(len(CONFIGS)), ids=CONFIGS)
def test_values_are_the_shipped_files(column: int) -> None:
    values = _leaves(load_pipeline_config(CONFIGS[column]))
    rows = _table_rows()
    wrong = {k: (rows[k][column], _cell(v)) for k, v in values.items()
             if rows[k][column] != _cell(v)}
    assert wrong == {}, f"{CONFIGS[column]}.yaml: (page, file) {wrong}"


def test_cell_formatting_by_hand() -> None:
    assert [_cell(True), _cell(None), _cell(200.0), _cell(0.3), _cell(("raw", "blur"))] == [
        "on", "–", "200", "0.3", "[raw, blur]"]
