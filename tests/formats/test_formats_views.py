"""RUN/views.npz: the data of the report's frame pictures, written and read back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from skysense.core.errors import DataError
from skysense.formats.run import (
    FrameView,
    encode_frame,
    read_views_npz,
    views_arrays,
    write_npz_atomic,
    write_views_npz,
)


def _views() -> list[FrameView]:
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (30, 41, 3), np.uint8)
    mask = rng.uniform(size=(30, 41)) > 0.5  # 1230 px: not a multiple of 8
    tracks = [rng.uniform(0, 40, (v, n, 2)).astype(np.float32) for v, n in ((3, 5), (1, 2), (4, 0))]
    return [
        FrameView(
            "8.0 km",
            "frame 3: 8.0 km",
            encode_frame(image),
            mask,
            tracks,
            rng.uniform(0, 30, (7, 2)),
        ),
        FrameView("end", "", encode_frame(image[..., 0]), None, [], np.zeros((0, 2))),
    ]


def test_views_round_trip(tmp_path: Path) -> None:
    views = _views()
    write_views_npz(tmp_path / "views.npz", views)
    back = read_views_npz(tmp_path / "views.npz")
    assert len(back) == 2
    for a, b in zip(views, back, strict=True):
        assert (a.label, a.caption, a.jpeg) == (b.label, b.caption, b.jpeg)
        assert (a.mask is None) == (b.mask is None)
        if a.mask is not None:
            assert b.mask.dtype == bool and np.array_equal(a.mask, b.mask)
        assert len(a.tracks) == len(b.tracks)
        for ta, tb in zip(a.tracks, b.tracks, strict=True):
            assert tb.dtype == np.float32 and tb.shape == ta.shape and np.array_equal(ta, tb)
        assert np.array_equal(a.points_px, b.points_px)
    assert back[0].image().shape == (30, 41, 3) and back[1].image().shape == (30, 41)
    write_views_npz(tmp_path / "none.npz", [])
    assert read_views_npz(tmp_path / "none.npz") == []


@pytest.mark.parametrize(
    "change",
    [
        lambda a: a.pop("n_views"),
        lambda a: a.update(view0_mask_bits=a["view0_mask_bits"][:-1]),
        lambda a: a.update(view0_track_px=a["view0_track_px"][:-1]),
        lambda a: a.update(view1_jpeg=np.zeros(10, np.uint8)),
        lambda a: a.update(n_views=np.array(3)),
    ],
    ids=["no-count", "short-mask", "short-tracks", "not-jpeg", "count-too-high"],
)
def test_a_malformed_views_file_is_one_line_data_error(tmp_path: Path, change) -> None:
    arrays = views_arrays(_views())
    change(arrays)
    p = tmp_path / "views.npz"
    write_npz_atomic(p, arrays)
    with pytest.raises(DataError) as exc:
        read_views_npz(p)
    msg = str(exc.value)
    assert "\n" not in msg and "views.npz" in msg and "not a views file" in msg


@pytest.mark.parametrize(
    "content", [b"", b"not a zip", b"PK\x03\x04broken"], ids=["empty", "text", "broken-zip"]
)
def test_a_file_that_is_not_an_npz_is_one_line_data_error(tmp_path: Path, content) -> None:
    p = tmp_path / "views.npz"
    p.write_bytes(content)
    with pytest.raises(DataError, match="not a views file") as exc:
        read_views_npz(p)
    assert "\n" not in str(exc.value)
    with pytest.raises(DataError, match="missing"):
        read_views_npz(tmp_path / "missing.npz")
