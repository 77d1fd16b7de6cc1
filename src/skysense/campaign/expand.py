"""Cross a campaign file's axes into runs, each with a stable, readable folder name.

Names are built from the run's parameters alone (``CLIP__CONFIG[__VARIANT]__MODEL__sSEED``),
never from its position in the file, so re-running an edited campaign finds its earlier runs.
Every pipeline config is loaded here, on the submitting machine, so a bad key stops the
campaign before anything runs.
"""

from __future__ import annotations

import glob
import itertools
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skysense.campaign.spec import (
    MODEL_WORDS,
    CampaignFile,
    RunOptions,
    config_entry,
    parse_campaign,
    read_campaign_file,
    variant_of,
)
from skysense.core.errors import ConfigError
from skysense.inference.config import PipelineConfig, load_pipeline_config, resolve_config_path
from skysense.inference.grid import check_grid_budget


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: its folder name and the parameters of its ``skysense run``."""

    name: str
    clip: str  #: absolute clip folder
    clip_label: str
    config: str  #: a shipped config name or an absolute YAML path
    config_label: str
    variant: str  #: the ``overrides:`` entry's label ("" when the campaign has none)
    overrides: tuple[tuple[str, Any], ...]  #: dotted keys, the config entry's then the variant's
    model: str  #: truth, shipped, classical or an absolute .onnx path
    model_label: str
    seed: int

    def params(self) -> dict[str, Any]:
        """The parameters as a summary row has them."""
        return {
            "run": self.name,
            "clip": self.clip_label,
            "clip_path": self.clip,
            "config": self.config_label,
            "config_source": self.config,
            "variant": self.variant,
            "overrides": dict(self.overrides),
            "model": self.model_label,
            "model_source": self.model,
            "seed": self.seed,
        }


@dataclass(frozen=True)
class Campaign:
    """A campaign ready to run: its runs in file order, their configs and the shared options."""

    name: str
    source: Path | None
    runs: tuple[RunSpec, ...]
    configs: dict[str, PipelineConfig]  #: run name -> its resolved pipeline config
    options: RunOptions


def slug(text: str) -> str:
    """A folder-name-safe form of a label (letters, digits, ``.``, ``_``, ``-``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "-", str(text)).strip("-.") or "x"


def resolve_clips(patterns: tuple[str, ...], base: Path, source: str) -> list[Path]:
    """Clip folders from paths and globs (a glob keeps only folders with a clip.yaml)."""
    out: list[Path] = []
    for i, pat in enumerate(patterns):
        full = Path(pat).expanduser()
        full = full if full.is_absolute() else base / full
        if glob.has_magic(str(pat)):
            found = [Path(p) for p in sorted(glob.glob(str(full)))]
            found = [p for p in found if (p / "clip.yaml").is_file()]
            if not found:
                raise ConfigError(f"clips[{i}]: {pat!r} matches no clip folder", source)
        elif not full.is_dir():
            raise ConfigError(f"clips[{i}]: clip folder {pat!r} not found", source)
        else:
            found = [full]
        out += [p.resolve() for p in found]
    return list(dict.fromkeys(out))


def clip_labels(clips: list[Path]) -> dict[Path, str]:
    """Each clip's label: its folder name, with parent folders added until labels differ."""
    labels = {c: c.name for c in clips}
    depth = 1
    while len(set(labels.values())) < len(labels) and depth < 64:
        depth += 1
        seen: dict[str, int] = {}
        for lab in labels.values():
            seen[lab] = seen.get(lab, 0) + 1
        labels = {
            c: "-".join(c.parts[-depth:]) if seen[lab] > 1 else lab for c, lab in labels.items()
        }
    return {c: slug(lab) for c, lab in labels.items()}


def resolve_model(item: str, base: Path, where: str, source: str) -> tuple[str, str]:
    """A ``models:`` item as (what the run opens, its label)."""
    if item in MODEL_WORDS:
        return item, item
    p = Path(item).expanduser()
    p = p if p.is_absolute() else base / p
    if not p.is_file():
        raise ConfigError(f"{where}: model file {item!r} not found (or give one of: "
                          f"{', '.join(MODEL_WORDS)})", source)
    return str(p.resolve()), slug(p.stem)


def _configs(items: tuple[Any, ...], base: Path, source: str) -> list[tuple[str, str, dict]]:
    """(config to load, label, overrides) per ``configs:`` item."""
    out = []
    for i, item in enumerate(items):
        e = config_entry(item, f"configs[{i}]", source)
        p = Path(e.config).expanduser()
        p = p if p.is_absolute() else base / p
        cfg = str(p.resolve()) if p.is_file() else e.config
        label = e.label or (Path(e.config).stem if cfg != e.config else e.config)
        out.append((cfg, label, dict(e.overrides)))
    return out


def _load(cfg: str, ov: dict, where: str, source: str, cache: dict) -> PipelineConfig:
    key = (cfg, repr(sorted(ov.items())))
    if key not in cache:
        try:
            cache[key] = load_pipeline_config(cfg, overrides=ov)
            check_grid_budget(cache[key].grid, resolve_config_path(cfg))  # before any run
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}", source) from None
    return cache[key]


def expand(camp: CampaignFile, base: Path, source: str) -> tuple[list[RunSpec], dict]:
    """The runs of every product, in file order, and each run's pipeline config."""
    specs: dict[str, RunSpec] = {}
    configs: dict[str, PipelineConfig] = {}
    cache: dict = {}
    for axes in camp.products():
        clips = resolve_clips(axes.clips or (), base, source)
        labels = clip_labels(clips)
        cfgs = _configs(axes.configs or (), base, source)
        variants = [variant_of(v, f"overrides[{j}]", source) for j, v in enumerate(axes.overrides)]
        models = [resolve_model(m, base, f"models[{k}]", source)
                  for k, m in enumerate(axes.models or ())]
        for clip, (cfg, clabel, cov), (vlabel, vov), (model, mlabel), seed in itertools.product(
            clips, cfgs, variants, models, axes.seeds or ()
        ):
            ov = {**cov, **vov}
            where = f"config {clabel!r}" + (f" with overrides {vlabel!r}" if vlabel else "")
            pc = _load(cfg, ov, where, source, cache)
            parts = [labels[clip], slug(clabel), *([slug(vlabel)] if vlabel else []),
                     mlabel, f"s{seed}"]
            spec = RunSpec("__".join(parts), str(clip), labels[clip], cfg, clabel, vlabel,
                           tuple(ov.items()), model, mlabel, int(seed))
            old = specs.get(spec.name)
            if old is not None and old != spec:
                raise ConfigError(f"two different runs get the folder name {spec.name!r}; "
                                  "give their configs or overrides distinct labels", source)
            specs[spec.name] = spec
            configs[spec.name] = pc
    return list(specs.values()), configs


def load_campaign(
    path: str | Path | None, cli: dict[str, Any] | None = None, base: Path | None = None
) -> Campaign:
    """A campaign from its file (paths relative to the file) and/or command-line axes.

    Args:
        path: the campaign YAML, or None for a campaign given on the command line alone.
        cli: axes and options that replace the file's (``clips``, ``configs``, ``models``,
            ``seeds``, ``max_frames``, ``threads``, ``report``...).
        base: what paths given in ``cli`` are relative to (default: the current folder).

    Raises:
        ConfigError: the file or an axis is invalid; the message names the file.
    """
    cli = dict(cli or {})
    here = (base or Path.cwd()).resolve()
    for key in ("models", "configs"):  # command-line paths are relative to the cwd
        if cli.get(key):
            cli[key] = tuple(_from_cwd(v, here) for v in cli[key])
    if cli.get("clips"):
        cli["clips"] = tuple(str(c) for c in resolve_clips(cli["clips"], here, "command line"))
    if path is not None:
        camp = read_campaign_file(path, cli)
        source, root = str(path), Path(path).resolve().parent
    else:
        camp = parse_campaign({}, "command line", cli)
        source, root = "command line", here
    runs, configs = expand(camp, root, source)
    name = camp.name or (Path(path).stem if path is not None else "campaign")
    opts = RunOptions(camp.max_frames, camp.conf, camp.threads, camp.report)
    return Campaign(name, None if path is None else Path(path), tuple(runs), configs, opts)


def _from_cwd(value: str, here: Path) -> str:
    """A command-line path made absolute; names (truth, default, ...) pass as given."""
    p = here / value
    return str(p.resolve()) if p.is_file() else value
