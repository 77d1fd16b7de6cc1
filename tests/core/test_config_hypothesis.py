"""Property tests (Hypothesis) over the config and scenario readers (issue 25, part 5b).

Any YAML-able value (null, bools, ints up to far beyond int64, floats with NaN and ±inf,
strings, lists, mappings) put at any key of a config gives either a valid object or one
ConfigError line that names the key: never another exception, a second line or a hang.
"""

from __future__ import annotations

import dataclasses
import math
import re
import resource
import time
import types
import typing
from pathlib import Path
from typing import Annotated, Any

import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from skysense.core.checks import field_hints, field_label
from skysense.core.config import load_config, parse_config, read_yaml
from skysense.core.errors import ConfigError, SkysenseError
from skysense.core.paths import config_path

#: the slowest a single config may take to build or refuse, s (it takes microseconds)
SLOW_S = 1.0
#: the most the process's peak memory may grow while one config is built or refused, KiB
#: (it takes kilobytes; the peak resident size is read, cheaper than tracing allocations)
ALLOC_BUDGET_KIB = 64 * 1024
#: deterministic examples (the same every run, nothing stored), as tests/formats does
SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])

_scalars = (
    st.none()
    | st.booleans()
    | st.integers()
    | st.sampled_from([0, -1, 1, 2**31, 2**63, -(2**63) - 1])
    # beyond float range, and beyond the 4300 digits Python will print
    | st.sampled_from([400, 5000]).map(lambda digits: 10**digits)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from([0.0, -0.0, 1e-300, 1e300, float("nan"), float("inf"), float("-inf")])
    | st.text(max_size=12)
)
#: what YAML can hold: scalars, short lists and small mappings of them, nested once
VALUES = st.recursive(
    _scalars,
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=3)
    ),
    max_leaves=8,
)


def _leaf_keys(cls: type, prefix: str = "") -> list[str]:
    """Every dotted key of a config tree (nested dataclasses opened, lists of them not)."""
    keys = []
    for name, tp in field_hints(cls).items():
        if dataclasses.is_dataclass(tp):
            keys += _leaf_keys(tp, f"{prefix}{name}.")
        keys.append(f"{prefix}{name}")
    return keys


def _cases() -> list[tuple[str, type, dict]]:
    """(id, class, a valid base mapping) for each config the readers load."""
    from skysense.datasets.augment_config import AugmentConfig
    from skysense.inference.classical import ClassicalConfig
    from skysense.inference.config import PipelineConfig
    from skysense.sim.scenario import Scenario
    from skysense.training.config import ModelConfig, TrainConfig

    def shipped(rel: str) -> dict:
        return read_yaml(config_path(rel))

    return [
        ("pipeline", PipelineConfig, shipped("pipeline/default.yaml")),
        ("train", TrainConfig, shipped("train/ci.yaml")),
        ("model", ModelConfig, shipped("model/n.yaml")),
        ("augment", AugmentConfig, shipped("augment/default.yaml")),
        ("scenario", Scenario, shipped("scenarios/paper-approach-flightlike.yaml")),
        ("classical", ClassicalConfig, {}),
    ]


CASES = _cases()


def _names_the_key(message: str, key: str) -> bool:
    """The message names the key: its full path, or (a rule across fields, a list item) the
    field itself or its section."""
    parts = key.split(".")
    return key in message or parts[-1] in message or parts[0] in message


def _check_one(cls: type, base: dict, key: str, value: Any) -> None:
    peak0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    try:
        obj = parse_config(base, cls, source="c.yaml", overrides={key: value})
    except ConfigError as exc:
        text = str(exc)
        assert "\n" not in text, text
        assert text.startswith("c.yaml: "), text
        assert _names_the_key(text, key), (key, text)
    else:
        assert isinstance(obj, cls)
    seconds = time.perf_counter() - t0
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak0
    assert seconds < SLOW_S and grown < ALLOC_BUDGET_KIB, (key, seconds, grown)


@pytest.mark.parametrize(("cls", "base"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
@settings(max_examples=50, **SETTINGS)
@given(data=st.data())
def test_any_value_at_any_key_is_an_object_or_one_line_naming_it(
    cls: type, base: dict, data: st.DataObject
) -> None:
    key = data.draw(st.sampled_from(_leaf_keys(cls)), label="key")
    value = data.draw(VALUES, label="value")
    _check_one(cls, base, key, value)


@pytest.mark.parametrize(("cls", "base"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
@settings(max_examples=10, **SETTINGS)
@given(data=st.data())
def test_a_number_of_the_wrong_size_at_a_numeric_key(
    cls: type, base: dict, data: st.DataObject
) -> None:
    """Numbers are where the ranges are: draw only numbers (and lists of them) there."""
    numeric = [k for k in _leaf_keys(cls) if _is_numeric(cls, k)]
    key = data.draw(st.sampled_from(numeric), label="key")
    number = st.integers() | st.floats(allow_nan=True, allow_infinity=True)
    value = data.draw(number | st.lists(number, min_size=2, max_size=3), label="value")
    _check_one(cls, base, key, value)


def _is_numeric(cls: type, key: str) -> bool:
    tp: Any = cls
    for part in key.split("."):
        tp = field_hints(tp)[part]
        while typing.get_origin(tp) is typing.Annotated:
            tp = typing.get_args(tp)[0]
    text = str(tp)
    return "float" in text or "int" in text


@settings(max_examples=30, **SETTINGS)
@given(doc=VALUES)
def test_any_yaml_document_is_a_pipeline_or_one_line(tmp_path_factory, doc: Any) -> None:
    """A whole file of anything: a mapping of anything, a list, a bare scalar, nothing."""
    from skysense.inference.config import PipelineConfig

    p = Path(tmp_path_factory.mktemp("doc")) / "p.yaml"
    try:
        text = yaml.safe_dump(doc)
    except ValueError:  # an int PyYAML cannot print (test_declared_checks writes one by hand)
        assume(False)
    p.write_text(text)
    try:
        load_config(p, PipelineConfig)
    except SkysenseError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(f"{p}: ")


def test_the_properties_do_see_refusals_and_objects() -> None:
    """Not vacuous: a hand-picked bad and good value at one key go the two ways."""
    from skysense.inference.config import PipelineConfig

    base = read_yaml(config_path("pipeline/default.yaml"))
    with pytest.raises(ConfigError, match=r"^c\.yaml: grid\.cell_m must be > 0 and finite"):
        parse_config(base, PipelineConfig, source="c.yaml", overrides={"grid.cell_m": 10**400})
    ok = parse_config(base, PipelineConfig, source="c.yaml", overrides={"grid.cell_m": 10**3})
    assert ok.grid.cell_m == 1000.0
    assert "grid.cell_m" in _leaf_keys(PipelineConfig)
    assert "wind.estimate.min_views" in _leaf_keys(PipelineConfig)


# --- every config class, from Python ------------------------------------------------------


def _float_fields(cls: type) -> list[str]:
    """Names of the fields whose type is a float (possibly Annotated or optional)."""
    out = []
    for name, tp in field_hints(cls).items():
        arms = typing.get_args(tp) if typing.get_origin(tp) is types.UnionType else (tp,)
        bases = [typing.get_args(a)[0] if typing.get_origin(a) is Annotated else a for a in arms]
        if float in bases:
            out.append(name)
    return out


def _every_checked_config() -> list[tuple[type, dict]]:
    """Each config dataclass with the fields it needs (``required``)."""
    from skysense.bags.conventions import Conventions
    from skysense.bags.plan import ImportOptions
    from skysense.datasets.augment_config import AugmentConfig, TransformSpec
    from skysense.geometry.camera import Camera
    from skysense.inference import config as ic
    from skysense.inference.classical import ClassicalConfig
    from skysense.inference.wind_filter import WindEstimateConfig
    from skysense.sim import scenario as sc
    from skysense.sim.styles import Recipe
    from skysense.training.config import LossConfig, ModelConfig, TrainConfig

    cloud = sc.CloudSpec("a", (500.0, 500.0, 500.0))
    plain = [
        ic.SamplingConfig, ic.FeaturesConfig, ic.TrackingConfig, ic.FiltersConfig,
        ic.TriangulationConfig, ic.PlausibilityConfig, ic.ClusterConfig, ic.GridConfig,
        ic.WindConfig, ic.AdjustmentConfig, ic.PipelineConfig, WindEstimateConfig,
        ClassicalConfig, ModelConfig, LossConfig, TrainConfig, AugmentConfig, Conventions,
        ImportOptions, sc.Origin, sc.InsNoise, sc.CalibrationError, Recipe,
    ]
    return [(c, {}) for c in plain] + [
        (Camera, {"width": 64, "height": 48, "fx": 50.0, "fy": 50.0, "cx": 32.0, "cy": 24.0}),
        (TransformSpec, {"name": "HorizontalFlip"}),
        (sc.CloudSpec, {"name": "a", "size_m": (500.0, 500.0, 500.0)}),
        (sc.Scenario, {"clouds": (cloud,)}),
    ]


@pytest.mark.parametrize(
    ("cls", "required"), _every_checked_config(), ids=lambda c: getattr(c, "__name__", "")
)
def test_every_config_class_is_checked_and_refuses_nan_in_each_float(
    cls: type, required: dict
) -> None:
    """No float of any config may be NaN, from Python either (issue 25: 'every number')."""
    assert hasattr(cls, "__checked_section__"), f"{cls.__name__} has no @checked"
    cls(**required)  # its defaults are valid
    hints = field_hints(cls)
    for name in _float_fields(cls):
        label = re.escape(field_label(hints[name]) or name)
        with pytest.raises(ConfigError, match=rf"{label} must be .*, got nan$"):
            cls(**{**required, name: math.nan})


@pytest.mark.parametrize(
    ("cls", "required"), _every_checked_config(), ids=lambda c: getattr(c, "__name__", "")
)
@settings(max_examples=10, **SETTINGS)
@given(data=st.data())
def test_python_construction_with_any_value_is_an_object_or_one_line(
    cls: type, required: dict, data: st.DataObject
) -> None:
    """The same from Python (``@checked``): values of every kind at any field."""
    hints = field_hints(cls)
    name = data.draw(st.sampled_from(sorted(hints)), label="field")
    number = st.integers() | st.floats(allow_nan=True, allow_infinity=True)
    value = data.draw(VALUES | st.lists(number, min_size=1, max_size=5).map(tuple), label="value")
    try:
        cls(**{**required, name: value})
    except ConfigError as exc:
        text = str(exc)
        assert "\n" not in text, text
        label = field_label(hints[name]) or name
        # two rules name the value instead: an unknown transform, a name of no such style
        assert label in text or re.search(r"unknown transform|is not an? \w+ style", text), text
