"""Value checks declared on config fields: one message shape from a file and from Python.

The cases of issue 25 (an empty pipeline file ran on the defaults; ``grid.cell_m: .inf`` and
``grid.extent_m: -5`` ran to an empty result; ``heading_deg: .nan`` ended in a ValueError) and
the rules of ``core.checks``: every float finite unless ``AllowInf``, bool never a number, ints
within int64, ``dataclasses.replace`` checked like construction.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import pytest

from skysense.core.checks import (
    AllowInf,
    Ge,
    Gt,
    Interval,
    Le,
    Len,
    OneOf,
    checked,
    describe,
)
from skysense.core.config import load_config, parse_config
from skysense.core.errors import ConfigError
from skysense.core.paths import known_configs
from skysense.inference.config import (
    FeaturesConfig,
    GridConfig,
    TrackingConfig,
    load_pipeline_config,
)


def _yaml(tmp_path: Path, text: str, name: str = "p.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# --- the cases -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("grid: {cell_m: .inf}\n", "grid.cell_m must be > 0 and finite, got inf"),
        ("grid: {extent_m: -5}\n", "grid.extent_m must be > 0 and finite, got -5.0"),
        ("grid: {gain: 0}\n", "grid.gain must be in (0, 1], got 0.0"),
        ("grid: {occupied: 1.0}\n", "grid.occupied must be in (0, 1), got 1.0"),
        ("sampling: {baseline_m: .nan}\n", "sampling.baseline_m must be > 0 and finite, got nan"),
        ("tracking: {max_tracks: true}\n", "tracking.max_tracks must be an integer, got True"),
        ("cluster: {eps_m: '300'}\n", "cluster.eps_m must be a number, got '300'"),
        ("wind: {ned_ms: [0, .inf, 0]}\n", "wind.ned_ms[1] must be in [-100, 100], got inf"),
        (
            "wind: {estimate: {min_views: 2}}\n",
            "wind.estimate.min_views must be in [3, 10000], got 2",
        ),
        (
            "plausibility: {min_height_above_terrain_m: -1}\n",
            "plausibility.min_height_above_terrain_m must be in [0, 10000), got -1.0",
        ),
        (
            "features: {images: [raw, clahee]}\n",
            "features.images[1] must be one of 'raw', 'clahe', 'blur', got 'clahee'; "
            "did you mean 'clahe'?",
        ),
        ("features: {detectors: []}\n", "features.detectors must have at least 1 item, got 0"),
        ("features: {blur_ksize: 4}\n", "features.blur_ksize must be odd, got 4"),
        (
            "features: {max_per_frame: 100000000000000000000000}\n",
            "features.max_per_frame must be in [1, 1000000], got 100000000000000000000000",
        ),
        (
            "adjustment: {position_sigma_m: 0}\n",
            "adjustment.position_sigma_m must be > 0 and finite, got 0.0",
        ),
    ],
)
def test_a_pipeline_value_out_of_range_is_one_line_naming_file_and_key(
    tmp_path: Path, text: str, message: str
) -> None:
    p = _yaml(tmp_path, "name: mine\n" + text)
    with pytest.raises(ConfigError) as err:
        load_pipeline_config(p)
    assert str(err.value) == f"{p}: {message}"


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n", "{}\n", "~\n"])
def test_an_empty_pipeline_file_is_an_error_not_the_paper(tmp_path: Path, text: str) -> None:
    p = _yaml(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_pipeline_config(p)
    shipped = ", ".join(known_configs("pipeline"))  # default, flight, paper
    assert str(err.value) == (
        f"{p}: empty config file (give at least one key, or use the paper config: --config paper; "
        f"shipped: {shipped})"
    )
    assert "\n" not in str(err.value)


def test_an_empty_training_recipe_and_model_file_are_errors(tmp_path: Path) -> None:
    from skysense.training.config import TrainConfig, load_train_config

    p = _yaml(tmp_path, "# nothing yet\n", "train.yaml")
    with pytest.raises(ConfigError, match=r"train\.yaml: empty config file .*--config ci"):
        load_train_config(p)
    with pytest.raises(ConfigError, match=r"empty config file \(give at least one key\)$"):
        load_config(p, TrainConfig)


def test_a_scenario_with_a_nan_heading_names_the_key(tmp_path: Path) -> None:
    from skysense.sim.scenario import load_scenario

    p = _yaml(
        tmp_path,
        "heading_deg: .nan\nclouds: [{name: a, size_m: [500, 500, 500]}]\n",
        "s.yaml",
    )
    with pytest.raises(ConfigError) as err:
        load_scenario(p)
    assert str(err.value) == f"{p}: heading_deg must be in [-360, 360], got nan"
    with pytest.raises(ConfigError, match=r"paper-approach\.yaml: seed must be >= 0, got -1$"):
        load_scenario("paper-approach", seed=-1)  # numpy refuses negative seeds


def test_values_yaml_itself_cannot_build_are_one_line(tmp_path: Path) -> None:
    """Python refuses to read ints of over 4300 digits; YAML refuses a 13th month."""
    p = _yaml(tmp_path, "grid: {cell_m: " + "9" * 5000 + "}\n")
    with pytest.raises(ConfigError) as err:
        load_pipeline_config(p)
    assert str(err.value) == (
        f"{p}: invalid YAML value (Exceeds the limit (4300 digits) for integer string conversion)"
    )
    p = _yaml(tmp_path, "grid: {cell_m: 2026-13-45}\n")
    with pytest.raises(ConfigError, match=r"invalid YAML value \(month must be in 1\.\.12\)$"):
        load_pipeline_config(p)
    # from Python such an int is refused by its range, and shown by its size
    with pytest.raises(ConfigError, match=r"\[1, 1000000\], got an integer of 16610 bits$"):
        GridConfig(full_evidence_points=10**5000)


def test_unknown_keys_still_get_did_you_mean(tmp_path: Path) -> None:
    p = _yaml(tmp_path, "grid: {cel_m: 300}\n")
    with pytest.raises(ConfigError, match=r"unknown key 'grid\.cel_m'; did you mean 'cell_m'"):
        load_pipeline_config(p)


# --- construction from Python ----------------------------------------------------------------


def test_python_construction_and_replace_are_checked_like_a_file() -> None:
    with pytest.raises(ConfigError, match=r"^grid\.cell_m must be > 0 and finite, got -1$"):
        GridConfig(cell_m=-1)
    grid = dataclasses.replace(GridConfig(), cell_m=150)
    assert grid.cell_m == 150 and grid.gain == 0.25
    with pytest.raises(ConfigError, match=r"^grid\.decay must be in \[0, 1\], got 1\.5$"):
        dataclasses.replace(grid, decay=1.5)
    with pytest.raises(ConfigError, match=r"^tracking\.lk_levels must be an integer, got 2\.0$"):
        TrackingConfig(lk_levels=2.0)
    with pytest.raises(ConfigError, match=r"^tracking\.max_tracks must be an integer, got True$"):
        TrackingConfig(max_tracks=True)
    with pytest.raises(ConfigError, match=r"features\.images\[0\] must be one of"):
        FeaturesConfig(images=("sobel",))
    import numpy as np

    # numpy scalars are numbers (shapes and sums are often numpy ints and floats)
    assert GridConfig(cell_m=np.float32(100.0), full_evidence_points=np.int64(5)).cell_m == 100.0


def test_bag_options_are_named_as_their_command_line_options() -> None:
    from skysense.bags.conventions import Conventions
    from skysense.bags.plan import ImportOptions

    with pytest.raises(ConfigError, match=r"^--max-gap must be > 0 and finite, got inf$"):
        ImportOptions(max_gap_s=math.inf)
    with pytest.raises(ConfigError, match=r"^--fps must be in \(0, 1000\], got nan$"):
        ImportOptions(fps=math.nan)
    with pytest.raises(ConfigError, match=r"--stamps must be .*did you mean 'log'\?$"):
        ImportOptions(stamps="logs")
    with pytest.raises(ConfigError, match="exclude each other"):  # a rule across fields
        ImportOptions(every=2, fps=5.0)
    with pytest.raises(ConfigError, match=r"^world frame must be one of 'ned', 'enu', got 'nue'"):
        Conventions("nue")


# --- the vocabulary --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("meta", "words"),
    [
        ([Gt(0)], "> 0 and finite"),
        ([Ge(0)], ">= 0 and finite"),
        ([Le(5)], "<= 5 and finite"),
        ([Interval(gt=0, le=1)], "in (0, 1]"),
        ([Interval(ge=-90, le=90)], "in [-90, 90]"),
        ([Interval(ge=0, lt=0.5)], "in [0, 0.5)"),
        ([], "a finite number"),
        ([Ge(0), AllowInf], ">= 0"),
    ],
)
def test_describe_words_for_each_bound_shape(meta: list, words: str) -> None:
    allow = AllowInf in meta
    assert describe(meta, finite=not allow) == words


@dataclass(frozen=True)
@checked("limits")
class _Limits:
    horizon_m: Annotated[float, Ge(0), AllowInf] = math.inf
    ratio: float = 0.5
    mode: Annotated[str, OneOf("fast", "slow")] = "fast"
    names: Annotated[tuple[str, ...], Len(1, 2)] = ("a",)


@dataclass(frozen=True)
class _Holder:
    limits: _Limits = field(default_factory=_Limits)


def test_allow_inf_lets_inf_through_but_never_nan() -> None:
    assert _Limits().horizon_m == math.inf
    got = parse_config({"limits": {"horizon_m": float("inf")}}, _Holder, source="h.yaml")
    assert got.limits.horizon_m == math.inf
    with pytest.raises(ConfigError, match=r"^h\.yaml: limits\.horizon_m must be >= 0, got nan$"):
        parse_config({"limits": {"horizon_m": float("nan")}}, _Holder, source="h.yaml")
    # a float without AllowInf refuses both
    with pytest.raises(ConfigError, match=r"^limits\.ratio must be a finite number, got inf$"):
        _Limits(ratio=math.inf)
    with pytest.raises(ConfigError, match=r"limits\.ratio must be a finite number, got -inf$"):
        parse_config({"limits": {"ratio": float("-inf")}}, _Holder, source="h.yaml")
    with pytest.raises(ConfigError, match=r"limits\.names must have 1 to 2 items, got 3$"):
        _Limits(names=("a", "b", "c"))
    with pytest.raises(ConfigError, match=r"did you mean 'slow'\?$"):
        _Limits(mode="slo")


def test_checked_above_dataclass_is_refused_at_import() -> None:
    with pytest.raises(TypeError, match="below @dataclass"):

        @checked("x")
        @dataclass(frozen=True)
        class _Wrong:
            a: float = 1.0
