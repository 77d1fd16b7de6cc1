"""docs/formats.md's meta.csv table gives the ranges `data check` enforces
(skysense.formats.ranges.META_RANGES), for every range-checked column; docs/limits.md gives
the size limits core.limits enforces."""

from __future__ import annotations

import re
from pathlib import Path

from skysense.core import limits
from skysense.formats.ranges import META_RANGES

PAGE = Path(__file__).resolve().parents[2] / "docs" / "formats.md"
LIMITS = Path(__file__).resolve().parents[2] / "docs" / "limits.md"


def test_meta_csv_ranges_are_the_checked_ones() -> None:
    rows = dict(re.findall(r"^\| `(\w+)` \| [^|]+ \| (-?[\d.]+ to -?[\d.]+) \|",
                           PAGE.read_text(encoding="utf-8"), re.M))
    page = {k: tuple(float(v) for v in r.split(" to ")) for k, r in rows.items()}
    assert page == {k: tuple(map(float, v)) for k, v in META_RANGES.items()}


def test_limits_page_names_the_limits_and_defaults() -> None:
    text = " ".join(LIMITS.read_text(encoding="utf-8").split())
    assert f"`{limits.MAX_PIXELS_ENV}` pixels (default {limits.DEFAULT_MAX_PIXELS:,}" in text
    assert f"`{limits.MAX_BUFFER_ENV}` MiB (default {limits.DEFAULT_MAX_BUFFER_MB}" in text
