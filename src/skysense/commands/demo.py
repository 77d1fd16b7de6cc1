"""``skysense demo``: the whole idea in one command, offline, in minutes on a laptop.

Renders a ``paper-approach`` clip (or reuses the one already in ``--out``), segments it with
the small model shipped in the package (or one trained from scratch with ``--train``), runs
the estimation pipeline and writes the run folder with its report.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from skysense.commands._common import SIZE, FiniteFloat, OptionInt, conf_option, progress
from skysense.core.paths import SHIPPED_MODEL

__all__ = ["SHIPPED_MODEL", "demo", "headline"]


def _clip_matches(clip_dir: Path, settings: dict) -> bool:
    """Whether ``clip_dir`` already holds the demo clip for these settings (the cache)."""
    stamp = clip_dir / "demo.json"
    if not stamp.is_file() or not (clip_dir / "clip.yaml").is_file():
        return False
    try:
        return json.loads(stamp.read_text()) == settings
    except (OSError, json.JSONDecodeError):
        return False


def _render_clip(clip_dir: Path, settings: dict) -> None:
    from skysense.sim import load_scenario, render_clip

    scenario = load_scenario(
        "paper-approach",
        speed_kt=settings["speed_kt"],
        size=tuple(settings["size"]),
        max_frames=settings["max_frames"],
    )
    render_clip(scenario, clip_dir, progress=progress)
    (clip_dir / "demo.json").write_text(json.dumps(settings))


def _train_model(out: Path, n_images: int, minutes: float) -> Path:
    """Render a dataset (or reuse the one rendered into ``out`` before), train the shipped
    model's recipe (configs/train/demo.yaml) on it for ``minutes`` and export it; returns the
    ONNX path."""
    from skysense.core.paths import config_path
    from skysense.export.onnx_export import export_onnx
    from skysense.sim import render_dataset
    from skysense.training.config import load_train_config
    from skysense.training.trainer import train

    data = out / "dataset"
    if (data / "dataset.yaml").is_file():
        click.echo(f"using the rendered dataset {data}", err=True)
    else:
        click.echo(f"rendering {n_images} training images into {data}", err=True)
        render_dataset(data, n_images, size=(640, 480), seed=1, progress=progress)
    cfg = load_train_config(
        config_path("train/demo.yaml"),
        overrides={"time_budget_min": minutes, "max_images": 0},
    )
    result = train(cfg, data=data, out=out / "train", resume=(out / "train" / "last.pt").is_file())
    onnx_path = out / "model.onnx"
    export_onnx(result.last, onnx_path)
    return onnx_path


@click.command("demo")
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("demo-out"),
    show_default=True,
    help="Folder for the clip, the run and (with --train) the dataset and model.",
)
@click.option(
    "--train",
    "do_train",
    is_flag=True,
    help="First train a model from scratch on a freshly rendered dataset (the long way).",
)
@click.option(
    "--train-minutes",
    type=FiniteFloat(0.1),
    default=10.0,
    show_default=True,
    help="Training time (the epoch in which it runs out is the last).",
)
@click.option(
    "--train-images",
    type=OptionInt(20),
    default=400,
    show_default=True,
    help="Images to render for training (a dataset already in --out is reused).",
)
@click.option("--speed-kt", type=click.Choice(["70", "250"]), default="250", show_default=True)
@click.option(
    "--model",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="An ONNX model to use instead of the shipped one.",
)
@conf_option
@click.option(
    "--config",
    "config_name",
    default="default",
    show_default=True,
    help="Pipeline configuration: 'default', 'paper' or a YAML path.",
)
@click.option("--size", type=SIZE, default="800x600", show_default=True, help="Clip frame size.")
@click.option(
    "--max-frames",
    type=OptionInt(2),
    default=None,
    help="Cut the clip short (default: until the clouds leave the view).",
)
def demo(
    out: Path,
    do_train: bool,
    train_minutes: float,
    train_images: int,
    speed_kt: str,
    model: Path | None,
    conf: float | None,
    config_name: str,
    size: tuple[int, int],
    max_frames: int | None,
) -> None:
    """Render a cloud approach, segment it, estimate where the clouds are, write a report.

    \b
    Examples:
      skysense demo
      skysense demo --out demo-out --speed-kt 70
      skysense demo --train --train-minutes 15
    """
    import numpy as np

    from skysense.formats import read_clip
    from skysense.formats.run import REPORT_FILE
    from skysense.inference import load_pipeline_config
    from skysense.inference.runner import run_clip
    from skysense.inference.sources import open_segmenter
    from skysense.report import build_report

    out.mkdir(parents=True, exist_ok=True)
    config = load_pipeline_config(config_name)  # fail on a bad config before any work
    if do_train:
        model = _train_model(out, train_images, train_minutes)
    segmenter = open_segmenter(model, conf)  # the shipped model when model is None
    model = segmenter.path
    settings = {"speed_kt": float(speed_kt), "size": list(size), "max_frames": max_frames}
    clip_dir = out / f"clip-{speed_kt}kt"
    if _clip_matches(clip_dir, settings):
        click.echo(f"using the cached clip {clip_dir}", err=True)
    else:
        _render_clip(clip_dir, settings)
    run_dir = out / f"run-{speed_kt}kt"
    result = run_clip(
        read_clip(clip_dir),
        run_dir,
        config,
        segmenter=segmenter,
        mask_source="model",
        rng=np.random.default_rng(0),
        finish=build_report,
    )
    click.echo(headline(result.metrics, model, run_dir / REPORT_FILE, segmenter.conf_note))


def headline(m: dict, model: Path, report: Path, conf_note: str = "") -> str:
    """The few lines a new user reads first: where the clouds were found, and how fast."""

    def km(v: float | None) -> str:
        return "never" if v is None else f"{v / 1000:.1f} km"

    def pct(v: float | None) -> str:
        return "n/a" if v is None else f"{100 * v:.1f} %"

    rt = m.get("realtime_factor")
    return "\n".join(
        [
            f"model: {model}" + (f", {conf_note}" if conf_note else ""),
            f"first occupied cell inside a cloud volume at {km(m.get('first_inside_m'))} "
            "from the nearest cloud centre",
            f"occupied cells inside the cloud volumes closer than 7 km: "
            f"{pct(m.get('inside_share_lt7km'))}",
            f"real-time factor: {'n/a' if rt is None else f'{rt:.2f}'} (below 1 keeps up)",
            f"report: {report}",
        ]
    )
