"""The campaign file: which clips, pipeline configs, overrides, models and seeds to cross.

A campaign file is YAML checked as strictly as any skysense config (an unknown key is an error
with "did you mean"). Its axes are crossed into runs by ``skysense.campaign.expand``::

    name: ablation                 # optional; default: the file's stem
    clips: [flights/*, extra/clip250]   # folders or globs, relative to this file
    configs:                       # shipped names, YAML paths, or {config, label, overrides}
      - paper
      - {config: default, label: default-nomerge, overrides: {filters.merge_duplicates_px: 0}}
    overrides:                     # an axis of override sets (label optional)
      - {label: b50, sampling.baseline_m: 50}
      - {sampling.baseline_m: 200}
    models: [truth, shipped, classical, my-model.onnx]
    seeds: [0, 1]
    max_frames: null               # options shared by every run
    conf: null
    threads: 1                     # onnxruntime / OpenCV threads per worker process
    report: true                   # plots and report.html in every run folder

With ``groups:`` (a list of mappings of the five axes) the runs are the union of each group's
product instead, and the top-level axes are what a group takes where it names none.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from skysense.core.config import parse_config, read_yaml
from skysense.core.errors import ConfigError

AXES = ("clips", "configs", "overrides", "models", "seeds")
#: mask sources that are not model files
MODEL_WORDS = ("truth", "shipped", "classical")


@dataclass(frozen=True)
class Axes:
    """One product of runs; an axis left None is taken from the campaign's top level."""

    clips: tuple[str, ...] | None = None
    configs: tuple[Any, ...] | None = None
    overrides: tuple[dict[str, Any], ...] | None = None
    models: tuple[str, ...] | None = None
    seeds: tuple[int, ...] | None = None


@dataclass(frozen=True)
class CampaignFile:
    """The campaign file as written (paths not yet resolved)."""

    name: str | None = None
    clips: tuple[str, ...] = ()
    configs: tuple[Any, ...] = ("default",)
    overrides: tuple[dict[str, Any], ...] = ({},)
    models: tuple[str, ...] = ("shipped",)
    seeds: tuple[int, ...] = (0,)
    max_frames: int | None = None
    conf: float | None = None
    threads: int = 1
    report: bool = True
    groups: tuple[Axes, ...] = ()

    def products(self) -> list[Axes]:
        """The run sets: each group with the top level's axes filled in, or the top level."""
        top = Axes(**{a: getattr(self, a) for a in AXES})
        if not self.groups:
            return [top]
        return [
            replace(g, **{a: getattr(top, a) for a in AXES if getattr(g, a) is None})
            for g in self.groups
        ]


@dataclass(frozen=True)
class ConfigEntry:
    """One ``configs:`` item given as a mapping."""

    config: str = "default"
    label: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class RunOptions:
    """What every run of a campaign shares (DESIGN.md "Campaigns")."""

    max_frames: int | None = None
    conf: float | None = None
    threads: int = 1
    report: bool = True


def parse_campaign(data: Any, source: str, cli: dict[str, Any] | None = None) -> CampaignFile:
    """Check a campaign mapping; ``cli`` replaces axes and options everywhere (command line).

    Raises:
        ConfigError: unknown key, wrong type, empty axis or impossible option, naming
            ``source``.
    """
    data = {} if data is None else data
    camp = parse_config(data, CampaignFile, source=source)
    forced = {k: v for k, v in (cli or {}).items() if v is not None}
    if forced:
        axes = {k: tuple(v) for k, v in forced.items() if k in AXES}
        opts = {k: v for k, v in forced.items() if k not in AXES}
        groups = tuple(
            replace(g, **{a: v for a, v in axes.items() if getattr(g, a) is not None})
            for g in camp.groups
        )
        camp = replace(camp, **axes, **opts, groups=groups)
    for i, axes_ in enumerate(camp.products()):
        where = f"groups[{i}]." if camp.groups else ""
        for a in AXES:
            if not getattr(axes_, a):
                hint = " (give clip folders or globs)" if a == "clips" else ""
                raise ConfigError(f"'{where}{a}' is empty{hint}", source)
    if camp.threads < 1:
        raise ConfigError(f"'threads' must be at least 1, got {camp.threads}", source)
    if camp.max_frames is not None and camp.max_frames < 1:
        raise ConfigError(f"'max_frames' must be at least 1, got {camp.max_frames}", source)
    if camp.conf is not None and not 0.0 < camp.conf < 1.0:
        raise ConfigError(f"'conf' must be in (0, 1), got {camp.conf}", source)
    return camp


def read_campaign_file(path: str | Path, cli: dict[str, Any] | None = None) -> CampaignFile:
    """Read and check a campaign YAML file (see ``parse_campaign``)."""
    return parse_campaign(read_yaml(path), str(path), cli)


def config_entry(item: Any, where: str, source: str) -> ConfigEntry:
    """A ``configs:`` item (a name, a path or a mapping) as a ConfigEntry."""
    if isinstance(item, str):
        return ConfigEntry(config=item)
    if isinstance(item, dict):
        try:
            return parse_config(item, ConfigEntry, source=source)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc.message}", source) from None
    raise ConfigError(f"{where}: expected a config name, a path or a mapping, got {item!r}", source)


def variant_of(item: dict[str, Any], where: str, source: str) -> tuple[str, dict[str, Any]]:
    """An ``overrides:`` item as (label, dotted overrides); the label is made when not given."""
    ov = {k: v for k, v in item.items() if k != "label"}
    for k in ov:
        if "." not in str(k):
            raise ConfigError(
                f"{where}: '{k}' is not a dotted config key (such as sampling.baseline_m)", source
            )
    label = item.get("label")
    if label is None:
        label = "-".join(f"{str(k).split('.')[-1]}{_short(v)}" for k, v in ov.items())
    elif not isinstance(label, str) or not label:
        raise ConfigError(f"{where}: 'label' must be a non-empty string, got {label!r}", source)
    return label, ov


def _short(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)
