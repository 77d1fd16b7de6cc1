"""docs/formats.md's meta.csv table gives the ranges `data check` enforces
(skysense.formats.ranges.META_RANGES), for every range-checked column."""

from __future__ import annotations

import re
from pathlib import Path

from skysense.formats.ranges import META_RANGES

PAGE = Path(__file__).resolve().parents[2] / "docs" / "formats.md"


def test_meta_csv_ranges_are_the_checked_ones() -> None:
    rows = dict(re.findall(r"^\| `(\w+)` \| [^|]+ \| (-?[\d.]+ to -?[\d.]+) \|",
                           PAGE.read_text(encoding="utf-8"), re.M))
    page = {k: tuple(float(v) for v in r.split(" to ")) for k, r in rows.items()}
    assert page == {k: tuple(map(float, v)) for k, v in META_RANGES.items()}
