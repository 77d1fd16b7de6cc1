"""Synthetic cloud world, renderer, still datasets and labelled clips (DESIGN.md "sim").

Python API::

    from skysense.sim import load_scenario, render_clip, render_dataset
    s = load_scenario("paper-approach", speed_kt=250, max_frames=60)
    render_clip(s, "clip250")     # clip.yaml, frames/, masks/, meta.csv, truth.yaml
    render_dataset("synth", n=40, size=(640, 480), seed=1)   # MLAD-C layout + dataset.yaml

Lower level: ``sample_world(rng, WorldConfig(), View(...))`` or ``scenario_world(s)`` build a
World (all randomness happens there); ``render(world, camera, pose, t)`` is pure.
"""

from skysense.sim.clip import ClipSummary, meta_rows, render_clip
from skysense.sim.dataset import (
    CLASS_NAMES,
    MIN_AREA_PX,
    DatasetSummary,
    render_dataset,
    sample_still,
)
from skysense.sim.render import CLOUD_ALPHA, RenderResult, render
from skysense.sim.sampling import View, WorldConfig, sample_world, scenario_world
from skysense.sim.scenario import CloudSpec, Scenario, load_scenario, scenario_frame_times
from skysense.sim.styles import STYLE_INFO, Recipe, StyleSet, hold_out, parse_styles
from skysense.sim.world import World

__all__ = [
    "CLASS_NAMES",
    "CLOUD_ALPHA",
    "MIN_AREA_PX",
    "STYLE_INFO",
    "ClipSummary",
    "CloudSpec",
    "DatasetSummary",
    "Recipe",
    "RenderResult",
    "Scenario",
    "StyleSet",
    "View",
    "World",
    "WorldConfig",
    "hold_out",
    "load_scenario",
    "meta_rows",
    "parse_styles",
    "render",
    "render_clip",
    "render_dataset",
    "sample_still",
    "sample_world",
    "scenario_frame_times",
    "scenario_world",
]
