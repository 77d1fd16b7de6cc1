"""Published sky photograph sets (SWIMSEG, SWINySEG, HYTA) as layouts, mask values and
grouped splits, on small stand-ins written here (no third-party photograph is used)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from skysense.cli import main
from skysense.core.errors import DataError
from skysense.datasets import (
    check_dataset,
    convert_dataset,
    group_split_indices,
    open_dataset,
    parse_dataset_yaml,
    parse_metadata,
    resolve_layout,
    split_dataset,
)
from skysense.metrics import SegmentationEvaluator, pixel_counts

HEADER = "Number,Date,Time,Fnumber,ShutterSpeed,ISO,Elevation,Azimuth"
#: the stand-in's days: 0001-0003 on one day, 0004-0005 on a second, 0006 on a third.
DATES = ["20131023", "20131023", "20131023", "20140625", "20140625", "20150429"]


def _write(path: Path, img: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), img)
    return path


def _gt(seed: int, size: int = 32) -> np.ndarray:
    """A 0/255 GT map with one rectangle of cloud (at least 16 px, so it is an instance)."""
    rng = np.random.default_rng(seed)
    m = np.zeros((size, size), np.uint8)
    y, x = rng.integers(0, size // 2, 2)
    m[y : y + 8, x : x + 10] = 255
    return m


def _swimseg(root: Path, n: int = 6, dates: list[str] = DATES) -> Path:
    """SWIMSEG as published: images/NNNN.png, GTmaps/NNNN_GT.png, metadata.csv."""
    rows = [HEADER]
    for i in range(n):
        stem = f"{i + 1:04d}"
        _write(root / "images" / f"{stem}.png", np.full((32, 32, 3), 40 * i, np.uint8))
        _write(root / "GTmaps" / f"{stem}_GT.png", _gt(i))
        rows.append(f"{stem},{dates[i]},1114{i:02d},9,1,200,36,247")
    (root / "metadata.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    return root


def test_swimseg_layout_pairs_gt_maps_by_stem_and_keeps_each_metadata_row(tmp_path):
    root = _swimseg(tmp_path / "swimseg")
    layout = resolve_layout(root)
    assert layout.kind == "gtmaps" and layout.problems == [] and layout.unsplit
    entries = layout.entries()
    assert [e.stem for e in entries] == ["0001", "0002", "0003", "0004", "0005", "0006"]
    assert all(e.mask == root / "GTmaps" / f"{e.stem}_GT.png" for e in entries)
    assert [e.meta["Date"] for e in entries] == DATES
    assert entries[3].meta["Time"] == "111403"

    ds = open_dataset(root, "all")
    for s in ds:
        gt = cv2.imread(str(s.mask_path), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(s.cloud_mask, gt == 255)
        assert s.ignore is None and s.extra["meta"]["Number"] == s.extra["stem"]
    # no split on disk: split on the fly like a pair folder (70:30 of 6 is 4:2)
    assert len(open_dataset(root, "train")) == 4 and len(open_dataset(root, "val")) == 2


def test_swinyseg_day_and_night_stems_pair_with_their_own_maps(tmp_path):
    root = tmp_path / "swinyseg"
    day, night = _gt(1), _gt(2)
    _write(root / "images" / "d0001.jpg", np.full((32, 32, 3), 200, np.uint8))
    _write(root / "images" / "n0001.jpg", np.full((32, 32, 3), 20, np.uint8))
    _write(root / "GTmaps" / "d0001_GT.png", day)
    _write(root / "GTmaps" / "n0001_GT.png", night)
    got = {s.extra["stem"]: s.cloud_mask for s in open_dataset(root, "all")}
    assert sorted(got) == ["d0001", "n0001"]
    np.testing.assert_array_equal(got["d0001"], day > 0)
    np.testing.assert_array_equal(got["n0001"], night > 0)


def test_hyta_reads_2gt_jpeg_maps_and_notes_that_3gt_is_not_read(tmp_path):
    root = tmp_path / "HYTA"
    _write(root / "images" / "B1.jpg", np.full((32, 32, 3), 120, np.uint8))
    gt = _gt(3)
    _write(root / "2GT" / "B1_GT.jpg", gt)  # lossy: values near 0 and 255, thresholded
    _write(root / "3GT" / "B1_3GT.png", (gt // 255 * 126).astype(np.uint8))
    layout = resolve_layout(root)
    assert layout.kind == "gtmaps" and layout.entries()[0].mask.name == "B1_GT.jpg"
    assert any("3GT" in n and "not read" in n for n in layout.notes)
    s = open_dataset(root, "all")[0]
    assert (s.cloud_mask == (gt > 0)).mean() > 0.98  # a JPEG edge may blur a pixel or two


@pytest.mark.parametrize("folder", ["GT", "2GT", "GTmaps"])
def test_every_published_gt_folder_name_is_found(tmp_path, folder):
    root = tmp_path / "set"
    _write(root / "images" / "a.png", np.zeros((32, 32, 3), np.uint8))
    _write(root / folder / "a_GT.png", _gt(0))
    assert resolve_layout(root).kind == "gtmaps" and check_dataset(root) == []


def test_a_masks_folder_makes_it_a_pair_folder_not_a_gt_set(tmp_path):
    root = _swimseg(tmp_path / "both", n=2)
    _write(root / "masks" / "0001.png", _gt(5))
    _write(root / "masks" / "0002.png", _gt(6))
    layout = resolve_layout(root)
    assert layout.kind == "pairs" and layout.entries()[0].mask.parent.name == "masks"


def _problems(root: Path) -> list[str]:
    return [str(p) for p in check_dataset(root)]


def test_check_names_each_broken_file_of_a_gt_set(tmp_path):
    root = _swimseg(tmp_path / "broken", n=4, dates=DATES[:4])
    (root / "GTmaps" / "0002_GT.png").unlink()  # image without its map
    _write(root / "GTmaps" / "0009_GT.png", _gt(9))  # map without its image
    _write(root / "GTmaps" / "0003_GT.png", np.zeros((16, 32), np.uint8))  # wrong size
    probs = _problems(root)
    assert any(p.startswith(str(root / "images" / "0002.png")) and "without GT map" in p
               for p in probs)
    assert f"{root / 'GTmaps' / '0009_GT.png'}: GT map without image" in probs
    assert any(p.startswith(str(root / "GTmaps" / "0003_GT.png")) and "32x16" in p
               and "0003.png is 32x32" in p for p in probs)
    assert len(probs) == 3


def test_check_reports_a_metadata_csv_that_does_not_parse_with_its_line(tmp_path):
    root = _swimseg(tmp_path / "meta", n=3, dates=DATES[:3])
    meta = root / "metadata.csv"
    lines = meta.read_text().splitlines()
    lines[2] = "0002,20131023"  # short row, line 3
    lines.append("0042,20131023,111406,9,1,200,36,247")  # a row naming no image, line 5
    meta.write_text("\n".join(lines) + "\n")
    probs = _problems(root)
    assert f"{meta}:3: 2 fields but the header has 8 ({HEADER})" in probs
    assert any(p.startswith(f"{meta}:5: row names no image") and "'0042'" in p for p in probs)
    # the set still opens; the image of the bad row has no metadata
    ds = open_dataset(root, "all")
    assert "meta" not in ds[1].extra and ds[0].extra["meta"]["Date"] == "20131023"


def test_metadata_rows_pair_by_number_and_duplicates_are_problems(tmp_path):
    meta = parse_metadata("Number,Date\n1,20131023\n2,20131024\n2,20131025\n", "m.csv")
    assert [str(p) for p in meta.problems] == ["m.csv:4: Number '2' also on line 3"]
    root = _swimseg(tmp_path / "unpadded", n=2, dates=DATES[:2])
    (root / "metadata.csv").write_text("Number,Date\n1,20131023\n2,20140625\n")
    assert [e.meta["Date"] for e in resolve_layout(root).entries()] == ["20131023", "20140625"]
    assert parse_metadata("", "e.csv").problems[0].message.startswith("empty")


# -------------------------------------------------------------------------- mask values
#: a 4x4 mask: 255 cloud (a 2x2 block), 128 ignored (four pixels), 0 sky.
RAW = np.array(
    [[255, 255, 0, 0], [255, 255, 0, 128], [0, 0, 0, 128], [128, 128, 0, 0]], np.uint8
)
PRED = np.array([[1, 0, 0, 0], [1, 0, 1, 1], [0, 0, 0, 1], [1, 0, 0, 0]], bool)


def _pair_folder(root: Path, raw: np.ndarray = RAW) -> Path:
    _write(root / "images" / "x.png", np.zeros((*raw.shape, 3), np.uint8))
    _write(root / "masks" / "x.png", raw)
    return root


def test_pixel_counts_by_hand():
    """PRED has 6 pixels. With 128 ignored: kept pred (0,0), (1,0), (1,2); the truth kept is
    the 2x2 block; tp = (0,0), (1,0); fp = (1,2); fn = (0,1), (1,1). With nothing ignored
    and 128 counted as cloud (nonzero), the truth has 8 pixels: tp 5, fp 1 ((1,2)), fn 3."""
    ignore = RAW == 128
    assert pixel_counts(PRED, RAW == 255, ignore) == (2, 1, 2)
    assert pixel_counts(PRED, RAW != 0) == (5, 1, 3)
    assert pixel_counts(PRED, RAW == 255) == (2, 4, 2)
    with pytest.raises(ValueError, match="ignore has shape"):
        pixel_counts(PRED, RAW == 255, ignore[:3])


@pytest.mark.parametrize(
    ("kwargs", "cloud", "ignored"),
    [
        ({}, RAW != 0, None),
        ({"ignore_value": 128}, RAW == 255, RAW == 128),
        ({"cloud_value": 128}, RAW == 128, None),
        ({"cloud_value": 128, "ignore_value": 255}, RAW == 128, RAW == 255),
    ],
    ids=["nonzero", "ignore128", "cloud128", "cloud128-ignore255"],
)
def test_open_dataset_applies_cloud_and_ignore_values(tmp_path, kwargs, cloud, ignored):
    s = open_dataset(_pair_folder(tmp_path / "p"), "all", min_area=1, **kwargs)[0]
    np.testing.assert_array_equal(s.cloud_mask, cloud)
    if ignored is None:
        assert s.ignore is None
    else:
        np.testing.assert_array_equal(s.ignore, ignored)
        assert not (s.masks & s.ignore).any()  # ignored pixels are in no instance


def test_evaluator_leaves_ignored_pixels_out_of_the_pixel_counts(tmp_path):
    root = _pair_folder(tmp_path / "p")
    pred = SimpleNamespace(masks=PRED[None], scores=np.array([0.9]), classes=np.array([0]),
                           boxes=np.array([[0.0, 0.0, 3.0, 3.0]]))
    got = {}
    for name, kwargs in (("ignore", {"ignore_value": 128}), ("plain", {})):
        ev = SegmentationEvaluator({0: "cloud"})
        ev.process(open_dataset(root, "all", min_area=1, **kwargs)[0], pred)
        got[name] = ev.evaluate()
    # tp 2, fp 1, fn 2 (test_pixel_counts_by_hand)
    assert got["ignore"]["pixel_precision"] == pytest.approx(2 / 3)
    assert got["ignore"]["pixel_recall"] == pytest.approx(0.5)
    assert got["ignore"]["pixel_iou"] == pytest.approx(2 / 5)
    # tp 5, fp 1, fn 3 when 128 is plain cloud
    assert got["plain"]["pixel_precision"] == pytest.approx(5 / 6)
    # a ground truth without an ignore attribute still fits the Protocol
    ev = SegmentationEvaluator()
    ev.process(SimpleNamespace(masks=(RAW == 255)[None], classes=np.array([0])), pred)
    assert ev.evaluate()["pixel_recall"] == pytest.approx(0.5)


def test_dataset_yaml_mask_values_reach_every_sample(tmp_path):
    root = tmp_path / "y"
    _write(root / "train" / "images" / "x.png", np.zeros((4, 4, 3), np.uint8))
    _write(root / "train" / "masks" / "x.png", RAW)
    (root / "dataset.yaml").write_text("train: train/images\nnames: [cloud]\nignore_value: 128\n")
    s = open_dataset(root, "train", min_area=1)[0]
    assert int(s.ignore.sum()) == 4 and int(s.cloud_mask.sum()) == 4
    with pytest.raises(DataError, match=r"dataset\.yaml: ignore_value is 128 here, but "
                                        r"ignore_value=0 was passed"):
        open_dataset(root, "train", ignore_value=0)


def test_ignored_pixels_are_cut_out_of_label_instances_too(tmp_path):
    root = _pair_folder(tmp_path / "p")
    (root / "labels").mkdir()
    (root / "labels" / "x.txt").write_text("0 0 0 1 0 1 1 0 1\n")  # the whole 4x4 image
    plain, cut = (open_dataset(root, "all", **kw)[0] for kw in ({}, {"ignore_value": 128}))
    assert int(plain.masks.sum()) == 16 and plain.ignore is None
    assert int(cut.masks.sum()) == 12 and not (cut.masks & cut.ignore).any()


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("cloud_value: -1", "cloud_value must be an integer in 0..65535, got -1"),
        ("ignore_value: 70000", "ignore_value must be an integer in 0..65535, got 70000"),
        ("ignore_value: '128'", "ignore_value must be an integer in 0..65535, got '128'"),
        ("cloud_value: true", "cloud_value must be an integer in 0..65535, got True"),
        ("cloud_value: 255\nignore_value: 255", "cloud_value and ignore_value are both 255"),
        ("ignor_value: 3", "unknown key 'ignor_value', did you mean 'ignore_value'?"),
    ],
)
def test_bad_mask_values_in_a_yaml_are_one_line_naming_key_and_file(line, message):
    with pytest.raises(DataError) as err:
        parse_dataset_yaml(f"train: train/images\nnames: [cloud]\n{line}\n", "/d/data.yaml")
    assert str(err.value).startswith(f"/d/data.yaml: {message}")
    assert "\n" not in str(err.value)


def test_bad_mask_values_passed_or_unfit_for_the_mask_are_refused(tmp_path):
    root = _pair_folder(tmp_path / "p")
    with pytest.raises(DataError, match=r"ignore_value must be an integer in 0\.\.65535, got -1"):
        open_dataset(root, "all", ignore_value=-1)
    with pytest.raises(DataError, match=r"x\.png: cloud_value is 300 but this mask is 8-bit"):
        open_dataset(root, "all", cloud_value=300)[0]
    hyta = tmp_path / "h"
    _write(hyta / "images" / "B1.jpg", np.zeros((32, 32, 3), np.uint8))
    _write(hyta / "2GT" / "B1_GT.jpg", _gt(1))
    with pytest.raises(DataError, match=r"B1_GT\.jpg: ignore_value needs a lossless mask"):
        open_dataset(hyta, "all", ignore_value=128)[0]


def test_convert_to_masks_keeps_the_ignore_region(tmp_path):
    raw = np.kron(RAW, np.ones((3, 3), np.uint8))  # a 36-px cloud: above convert's min_area
    raw[raw == 128] = 50  # the source ignores 50; skysense writes its ignored pixels as 128
    out = convert_dataset(_pair_folder(tmp_path / "p", raw), tmp_path / "m", "masks",
                          val_frac=0.0, ignore_value=50)
    assert "ignore_value: 128" in (out / "dataset.yaml").read_text()
    written = cv2.imread(str(out / "train" / "masks" / "x.png"), cv2.IMREAD_UNCHANGED)
    assert sorted(np.unique(written)) == [0, 128, 255]
    s = open_dataset(out, "train")[0]
    np.testing.assert_array_equal(s.ignore, raw == 50)
    np.testing.assert_array_equal(s.cloud_mask, raw == 255)


# -------------------------------------------------------------------------- grouped split
def _follows_the_rule(groups, is_val, val_frac, seed) -> bool:
    """The docstring's rule: sorted groups, permuted by seed, taken whole until the target."""
    distinct = sorted(set(groups))
    target = round(len(groups) * val_frac)
    chosen, taken = set(), 0
    for i in np.random.default_rng(seed).permutation(len(distinct)):
        if taken >= target:
            break
        chosen.add(distinct[i])
        taken += groups.count(distinct[i])
    return list(is_val) == [g in chosen for g in groups]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_group_split_keeps_groups_whole_and_follows_its_rule(seed):
    groups = [("a",)] * 5 + [("b",)] * 1 + [("c",)] * 3 + [("d",)] * 2 + [("e",)] * 4
    is_val = group_split_indices(groups, 0.3, seed)
    assert is_val.dtype == bool and is_val.shape == (15,)
    for g in set(groups):
        assert len({bool(v) for v, h in zip(is_val, groups, strict=True) if h == g}) == 1
    assert is_val.sum() >= round(15 * 0.3)
    assert _follows_the_rule(groups, is_val, 0.3, seed)
    shuffled = groups[::-1]  # the file order does not matter: same groups go to val
    again = group_split_indices(shuffled, 0.3, seed)
    assert {g for g, v in zip(shuffled, again, strict=True) if v} == {
        g for g, v in zip(groups, is_val, strict=True) if v}
    assert not group_split_indices(groups, 0.0, seed).any()
    assert group_split_indices(groups, 1.0, seed).all()


def test_split_by_date_keeps_each_day_on_one_side_and_repeats(tmp_path):
    root = _swimseg(tmp_path / "swimseg")
    sides = []
    for k in range(2):
        out = split_dataset(root, tmp_path / f"out{k}", val_frac=0.3, seed=0, link=True,
                            group_by=["Date"])
        assert (out / "metadata.csv").is_file() and check_dataset(out) == []
        days: dict[str, set[str]] = {}
        for e in resolve_layout(out).entries():
            assert e.mask.name == f"{e.stem}.png"  # the GT map is renamed to pair again
            days.setdefault(e.meta["Date"], set()).add(e.split)
        assert all(len(s) == 1 for s in days.values())
        sides.append(days)
    assert sides[0] == sides[1]
    val_days = [d for d, s in sides[0].items() if s == {"val"}]
    assert sum(DATES.count(d) for d in val_days) >= 2  # round(6 * 0.3)


def test_split_group_by_errors_name_metadata_csv(tmp_path):
    root = _swimseg(tmp_path / "s", n=3, dates=DATES[:3])
    with pytest.raises(DataError) as err:
        split_dataset(root, tmp_path / "o1", group_by=["Dat"])
    assert str(err.value) == (f"{root / 'metadata.csv'}: unknown column 'Dat' to group by; the "
                              f"columns are {HEADER.replace(',', ', ')}")
    meta = root / "metadata.csv"
    meta.write_text("\n".join(meta.read_text().splitlines()[:3]) + "\n")  # 0003 has no row
    with pytest.raises(DataError, match=r"metadata\.csv: 0003\.png has no row"):
        split_dataset(root, tmp_path / "o2", group_by=["Date"])
    meta.unlink()
    with pytest.raises(DataError, match=r"--group-by needs a metadata\.csv here"):
        split_dataset(root, tmp_path / "o3", group_by=["Date"])
    assert not any((tmp_path / f"o{k}").exists() for k in (1, 2, 3))


def test_cli_split_by_date_and_an_unknown_column(tmp_path, capsys):
    root = _swimseg(tmp_path / "s")
    assert main(["data", "split", str(root), "--out", str(tmp_path / "o"), "--group-by",
                 "Date,Time", "--seed", "0"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert main(["data", "split", str(root), "--out", str(tmp_path / "o2"), "--group-by",
                 "Day"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "metadata.csv: unknown column 'Day'" in err[0] and "Date" in err[0]
    assert main(["data", "check", str(root)]) == 0
    assert "layout: gtmaps" in capsys.readouterr().out
