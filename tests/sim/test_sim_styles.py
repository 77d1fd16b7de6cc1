"""Style selection: parsing, leave-one-style-out splits, balanced recipes, styles.csv, the CLI."""

from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from skysense.cli import main
from skysense.core.errors import ConfigError
from skysense.geometry import Camera
from skysense.sim import render, render_dataset, sample_still
from skysense.sim.dataset import STYLE_COLUMNS, split_indices
from skysense.sim.sampling import View, WorldConfig, random_view_pose, sample_world
from skysense.sim.styles import (
    CLOUD_STYLES,
    GROUNDS,
    SCENE_EFFECTS,
    SENSOR_EFFECTS,
    Recipe,
    StyleSet,
    hold_out,
    parse_styles,
    plan_recipes,
)


def _rows(root: Path) -> list[dict]:
    with (root / "styles.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def test_parse_expands_groups_orders_canonically_and_round_trips():
    assert parse_styles(None) == parse_styles("cumulus") == StyleSet()
    assert parse_styles("cumulus").is_default
    s = parse_styles(" sea, NOISE ,puffy,sea")
    assert s == StyleSet(("puffy",), ("sea",), ("noise",))
    assert parse_styles(s.names) == s and s.names == "puffy,sea,noise"
    everything = parse_styles("all")
    assert everything.clouds == CLOUD_STYLES and everything.grounds == GROUNDS
    assert set(everything.effects) == set(SCENE_EFFECTS + SENSOR_EFFECTS)
    # effects alone keep the default cloud style and ground
    assert parse_styles("sensor") == StyleSet(effects=SENSOR_EFFECTS)


@pytest.mark.parametrize(
    ("text", "needle"),
    [("cumulus,towring", "'towering'"), ("fog", "'fog'"), (" , ", "no style")],
)
def test_bad_selection_is_one_clear_error(text, needle):
    with pytest.raises(ConfigError) as err:
        parse_styles(text)
    msg = str(err.value)
    assert needle in msg and msg.startswith("--styles:") and "\n" not in msg


def test_hold_out_per_kind():
    train, val = hold_out("all", "towering")
    assert "towering" not in train.clouds and len(train.clouds) == len(CLOUD_STYLES) - 1
    assert val.clouds == ("towering",)
    assert train.grounds == val.grounds == GROUNDS and train.effects == val.effects
    train, val = hold_out("puffy,backlit,sea,snow", "sea")
    assert (train.grounds, val.grounds) == (("snow",), ("sea",))
    assert train.clouds == val.clouds == ("puffy", "backlit")
    train, val = hold_out("puffy,noise,jpeg", "noise")
    assert (train.effects, val.effects) == (("jpeg",), ("noise", "jpeg"))
    with pytest.raises(ConfigError, match="only cloud style"):
        hold_out("cumulus", "cumulus")
    with pytest.raises(ConfigError, match="not among"):
        hold_out("puffy,backlit", "towering")


def test_recipes_are_balanced_within_each_split():
    splits = split_indices(23, 0.3, seed=3)  # 16 train, 7 val
    train, val = hold_out("puffy,backlit,towering,sea,snow,roll", "towering")
    recipes = plan_recipes(splits, train, val, seed=3)
    by_split = {s: [r for r, sp in zip(recipes, splits, strict=True) if sp == s] for s in splits}
    assert Counter(r.cloud for r in by_split["train"]) == {"puffy": 8, "backlit": 8}
    assert Counter(r.ground for r in by_split["train"]) == {"sea": 8, "snow": 8}
    assert {r.cloud for r in by_split["val"]} == {"towering"}
    assert all(r.effects == ("roll",) for r in recipes)
    # 7 val images over 2 grounds: 4 and 3
    assert sorted(Counter(r.ground for r in by_split["val"]).values()) == [3, 4]
    assert plan_recipes(splits, train, val, seed=3) == recipes
    assert plan_recipes(splits, train, val, seed=4) != recipes


def _original_sample_still(seed: int, index: int, size: tuple[int, int]):
    """``dataset.sample_still`` as it was before styles (commit 5a62c69), for comparison."""
    rng = np.random.default_rng([seed, index])
    w, h = size
    camera = Camera.from_fov(w, h, rng.uniform(40.0, 75.0))
    pose, alt_agl, _ = random_view_pose(rng, camera)
    world = sample_world(rng, WorldConfig(), View(camera, pose, ground_d=alt_agl))
    return render(world, camera, pose, 0.0)


def test_default_recipe_is_the_original_renderer_image_for_image():
    for i in range(3):
        ref = _original_sample_still(8, i, (80, 60))
        r, info = sample_still(8, i, (80, 60))
        assert np.array_equal(r.image, ref.image) and np.array_equal(r.instances, ref.instances)
        assert (info["style"], info["ground"], info["effects"]) == ("cumulus", "farmland", ())


def test_default_dataset_matches_the_original_output(tmp_path: Path):
    """Mask sizes and image means of a default dataset, recorded with the renderer before
    styles existed (commit 5a62c69; byte-identical files on this project's machine). A
    tolerance absorbs last-bit differences of sin/exp between CPUs; a change in what the
    default draws or shades moves these by far more."""
    import cv2

    root = tmp_path / "d"
    render_dataset(root, 6, size=(96, 72), seed=4, val_frac=0.3, workers=1)
    recorded = {
        "000000": ("train", 2118, 168.600),
        "000001": ("train", 3889, 184.281),
        "000002": ("train", 4058, 104.435),
        "000003": ("val", 1492, 168.207),
        "000004": ("val", 300, 187.800),
        "000005": ("train", 5461, 188.611),
    }
    for stem, (split, px, mean) in recorded.items():
        mask = cv2.imread(str(root / split / "masks" / f"{stem}.png"), cv2.IMREAD_GRAYSCALE)
        image = cv2.imread(str(root / split / "images" / f"{stem}.png"))
        assert abs(int((mask > 0).sum()) - px) <= max(3, px // 200), stem
        assert abs(float(image.mean()) - mean) < 0.1, stem
    rows = _rows(root)
    assert [r["stem"] for r in rows] == sorted(recorded)
    assert {(r["style"], r["ground"], r["effects"], r["roll_deg"]) for r in rows} == {
        ("cumulus", "farmland", "", "0.00")
    }


def test_styles_csv_records_what_each_image_got(tmp_path: Path):
    root = tmp_path / "s"
    summary = render_dataset(
        root, 8, size=(64, 48), seed=2, val_frac=0.25, workers=1,
        styles="puffy,towering,sea,roll", val_styles="backlit,snow",
    )  # fmt: skip
    rows = _rows(root)
    assert list(rows[0]) == list(STYLE_COLUMNS)
    assert [r["stem"] for r in rows] == [f"{i:06d}" for i in range(8)]
    for r in rows:
        assert (root / r["split"] / "images" / f"{r['stem']}.png").is_file()
    train = [r for r in rows if r["split"] == "train"]
    val = [r for r in rows if r["split"] == "val"]
    assert (len(train), len(val)) == (summary.train, summary.val) == (6, 2)
    assert Counter(r["style"] for r in train) == {"puffy": 3, "towering": 3}
    assert {r["ground"] for r in train} == {"sea"}
    assert {r["effects"] for r in train} == {"roll"} and {r["effects"] for r in val} == {""}
    assert all(0 < abs(float(r["roll_deg"])) <= 45 for r in train)
    # val: its own styles, and no roll (the effects come from the val selection too)
    assert {(r["style"], r["ground"], r["roll_deg"]) for r in val} == {("backlit", "snow", "0.00")}
    # backlit's sun is low and within about 40 degrees of the view direction
    for r in val:
        assert 0.0 <= float(r["sun_elevation_deg"]) <= 18.0 and float(r["sun_angle_deg"]) < 70


def test_cli_unknown_style_exits_1_naming_it_and_writes_nothing(tmp_path: Path, capsys):
    out = tmp_path / "x"
    args = ["sim", "dataset", "--out", str(out), "--n", "2", "--size", "64x48"]
    assert main([*args, "--styles", "puffy,cirrostratus"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'cirrostratus'" in err[0] and "--styles" in err[0]
    assert main([*args, "--val-styles", "sea,nope"]) == 1
    assert "--val-styles" in capsys.readouterr().err
    assert main([*args, "--hold-out", "sunset"]) == 1
    assert "'sunset'" in capsys.readouterr().err
    assert main([*args, "--hold-out", "puffy", "--val-styles", "puffy"]) == 2
    assert not out.exists()


def test_cli_hold_out_renders_val_from_the_held_out_style(tmp_path: Path):
    out = tmp_path / "loso"
    args = ["sim", "dataset", "--out", str(out), "--n", "6", "--size", "64x48", "--workers", "1"]
    assert main([*args, "--styles", "puffy,stratocumulus", "--hold-out", "stratocumulus"]) == 0
    rows = _rows(out)
    assert {r["style"] for r in rows if r["split"] == "train"} == {"puffy"}
    assert {r["style"] for r in rows if r["split"] == "val"} == {"stratocumulus"}


def test_recipe_default_flag_and_validation():
    assert Recipe().is_default and not Recipe("puffy").is_default
    assert not Recipe(effects=("noise",)).is_default
    with pytest.raises(ConfigError, match="'sea' is not a cloud style"):
        Recipe("sea")
    with pytest.raises(ConfigError, match="'puffy' is not an effect style"):
        Recipe(effects=("puffy",))
