"""The strict YAML config loader: unknown keys, wrong types and nesting are caught and named."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest

from skysense.core import ConfigError, check_range, check_shape, load_config, parse_config
from skysense.core.config import dump_config
from skysense.core.errors import ShapeError


@dataclass(frozen=True)
class Grid:
    cell_m: float = 300.0
    full_evidence_points: int = 20


@dataclass(frozen=True)
class Cfg:
    name: str
    grid: Grid = field(default_factory=Grid)
    baselines_m: tuple[float, ...] = (50.0,)
    mode: str | None = None
    enabled: bool = True


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "c.yaml"
    p.write_text(text)
    return p


def test_nested_values_and_int_to_float(tmp_path: Path) -> None:
    cfg = load_config(
        _write(tmp_path, "name: x\ngrid: {cell_m: 200}\nbaselines_m: [50, 200]\n"), Cfg
    )
    assert cfg.grid.cell_m == 200.0 and isinstance(cfg.grid.cell_m, float)
    assert cfg.grid.full_evidence_points == 20
    assert cfg.baselines_m == (50.0, 200.0)


def test_unknown_key_names_key_file_and_suggestion(tmp_path: Path) -> None:
    p = _write(tmp_path, "name: x\ngrid: {cel_m: 200}\n")
    with pytest.raises(ConfigError) as exc:
        load_config(p, Cfg)
    msg = str(exc.value)
    assert "grid.cel_m" in msg and str(p) in msg and "cell_m" in msg


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("name: 3\n", "name"),
        ("name: x\nenabled: 'yes'\n", "enabled"),
        ("name: x\ngrid: {full_evidence_points: 2.5}\n", "grid.full_evidence_points"),
        ("name: x\nbaselines_m: 50\n", "baselines_m"),
        ("name: x\ngrid: [1, 2]\n", "grid"),
    ],
    ids=["str", "bool", "int", "list", "mapping"],
)
def test_wrong_type_names_key(tmp_path: Path, text: str, key: str) -> None:
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config(_write(tmp_path, text), Cfg)


def test_missing_required_key_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="missing required key 'name'"):
        load_config(_write(tmp_path, "grid: {}\n"), Cfg)
    with pytest.raises(ConfigError, match="line 2"):
        load_config(_write(tmp_path, "name: x\n  bad: [\n"), Cfg)
    with pytest.raises(ConfigError, match="file not found"):
        load_config(tmp_path / "nope.yaml", Cfg)


def test_overrides_and_dump_round_trip(tmp_path: Path) -> None:
    cfg = parse_config({"name": "a"}, Cfg, overrides={"grid.cell_m": 100})
    assert cfg.grid.cell_m == 100.0
    again = load_config(_write(tmp_path, dump_config(cfg)), Cfg)
    assert again == cfg


def test_check_shape_and_range() -> None:
    import numpy as np

    check_shape(np.zeros((4, 2)), ["N", 2])
    check_shape(np.zeros((3, 4, 3)), ["*", 3])
    with pytest.raises(ShapeError, match=r"\(4, 3\)"):
        check_shape(np.zeros((4, 3)), ["N", 2], "pts")
    with pytest.raises(ShapeError):
        check_shape(np.zeros((3, 4)), ["N", "N"])
    with pytest.raises(ConfigError, match="speed"):
        check_range(-1, "speed", low=0, low_open=True)
    with pytest.raises(ConfigError, match="finite"):
        check_range(float("nan"), "x")


def test_the_package_carries_every_shipped_config() -> None:
    """src/skysense/configs links to configs/, so wheels and editable installs find them all."""
    from skysense.core.paths import PACKAGE_CONFIGS, REPO_CONFIGS

    shipped = sorted(p.relative_to(REPO_CONFIGS) for p in REPO_CONFIGS.rglob("*.yaml"))
    packed = sorted(p.relative_to(PACKAGE_CONFIGS) for p in PACKAGE_CONFIGS.rglob("*.yaml"))
    assert shipped and packed == shipped


def test_config_folders_are_listed_once(tmp_path, monkeypatch) -> None:
    from skysense.core.paths import config_dirs

    monkeypatch.chdir(tmp_path)
    dirs = config_dirs()
    assert dirs and len({d.resolve() for d in dirs}) == len(dirs)
