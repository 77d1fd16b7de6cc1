"""A YAML alias bomb is refused in milliseconds wherever skysense reads YAML.

Ten levels of ten aliases each load instantly with ``yaml.safe_load`` (aliases share nodes),
but the config checker walking the result met 10^10 items (59 s, 2.9 GB before the fix).
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import yaml

from skysense.core.config import read_yaml
from skysense.core.errors import ConfigError, SkysenseError
from skysense.core.yamlsafe import safe_load_bounded


def bomb(levels: int = 10, key: str = "a") -> str:
    lines = [f"{key}0: &{key}0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, levels):
        lines.append(f"{key}{i}: &{key}{i} [" + ", ".join([f"*{key}{i - 1}"] * 10) + "]")
    return "\n".join(lines) + "\n"


def test_bomb_is_refused_and_small_aliases_pass() -> None:
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="alias bomb"):
        safe_load_bounded(bomb())
    assert time.perf_counter() - t0 < 1.0
    text = "base: &b {x: 1, y: [1, 2]}\nother: *b\n"
    assert safe_load_bounded(text) == yaml.safe_load(text)
    with pytest.raises(ConfigError, match="recursive"):
        safe_load_bounded("a: &a [1, *a]\n")


@pytest.mark.parametrize("where", ["pipeline config", "clip.yaml", "dataset yaml"])
def test_every_yaml_reader_refuses_it(where: str, tmp_path: Path, tiny_clip, capsys) -> None:
    from skysense.cli import main

    t0 = time.perf_counter()
    if where == "pipeline config":
        cfg = tmp_path / "p.yaml"
        cfg.write_text(bomb())
        with pytest.raises(SkysenseError, match="alias bomb"):
            read_yaml(cfg)
        clip = tiny_clip(tmp_path / "clip")
        rc = main(["run", "--clip", str(clip), "--mask-source", "truth", "--config", str(cfg),
                   "--out", str(tmp_path / "run")])
    elif where == "clip.yaml":
        clip = tiny_clip(tmp_path / "clip")
        (clip / "clip.yaml").write_text((clip / "clip.yaml").read_text() + bomb(key="z"))
        rc = main(["data", "check", str(clip)])
    else:
        from skysense.datasets import make_toy_dataset

        root = make_toy_dataset(tmp_path / "toy", 2, 1, size=(64, 48))
        (root / "dataset.yaml").write_text((root / "dataset.yaml").read_text() + bomb())
        rc = main(["data", "check", str(root)])
    out = capsys.readouterr()
    assert rc == 1 and "alias bomb" in out.out + out.err, out
    assert time.perf_counter() - t0 < 10.0
