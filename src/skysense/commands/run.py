"""``skysense run``: cloud position estimation over a clip, written as a run folder."""

from __future__ import annotations

from pathlib import Path

import click

from skysense.commands._common import COUNT, POSITIVE, SEED, THREADS, Vector3, conf_option
from skysense.commands.bags import BAG_OUT, write_bag

#: a wind at flight level, m/s: the strongest jet streams blow at about 100 m/s
WIND = Vector3(limit=150.0, names="N,E,D")


@click.command("run")
@click.option(
    "--clip",
    "clip_dir",
    required=True,
    type=click.Path(path_type=Path),
    help="Clip folder (clip.yaml, meta.csv, frames/, optional masks/ and truth.yaml).",
)
@click.option(
    "--model",
    default=None,
    help="Segmentation model (.onnx), or 'classical' for the non-learned baseline "
    "(default: the model shipped in the package).",
)
@click.option(
    "--mask-source",
    type=click.Choice(["model", "truth"]),
    default=None,
    help="'truth' uses the clip's masks/ instead of a model (default: model).",
)
@conf_option
@click.option(
    "--config",
    "config_path",
    default="default",
    show_default=True,
    help="Pipeline YAML, or 'paper' / 'default' for the shipped ones.",
)
@click.option("--baseline-m", type=POSITIVE, default=None, help="Override sampling.baseline_m.")
@click.option(
    "--wind-ned",
    type=WIND,
    default=None,
    metavar="N,E,D",
    help="Known wind at flight level, m/s (north, east, down; each within ±150): removed "
    "from cloud motion.",
)
@click.option("--out", required=True, type=click.Path(path_type=Path),
              help="Run folder to write: new, empty, or an earlier run (replaced whole, at the "
                   "end; any other folder is refused).")
@click.option("--max-frames", type=COUNT, default=None, help="Stop after this many frames.")
@click.option("--threads", type=THREADS, default=None,
              help="threads for onnxruntime, OpenCV and BLAS (default: all cores); a run "
              "with N threads computes what a campaign worker with threads: N does.")
@click.option(
    "--no-report",
    is_flag=True,
    help="Skip plots, views/*.jpg and report.html (build later with skysense report).",
)
@click.option("--seed", type=SEED, default=0, show_default=True, help="Seeds RANSAC.")
@click.option(
    "--bag-out",
    type=BAG_OUT,
    default=None,
    help="Also write the run as a ROS 2 bag (Octomap, OccupancyGrid, PointCloud2 per sample).",
)
def run(
    clip_dir: Path,
    model: str | None,
    mask_source: str | None,
    conf: float | None,
    config_path: str,
    baseline_m: float | None,
    out: Path,
    max_frames: int | None,
    wind_ned: tuple[float, float, float] | None,
    threads: int | None,
    no_report: bool,
    seed: int,
    bag_out: Path | None,
) -> None:
    """Estimate cloud positions over a clip into occupancy grids, and report.

    Writes RUN/config.yaml, iterations.csv (one row per sample frame), metrics.json,
    grid.npz, grid.bt / grid.ot (OctoMap, ENU axes), plots/*.png and report.html. The run
    is built beside RUN and swapped in whole when it is complete: a run that fails or is
    killed leaves the earlier RUN as it was.

    \b
    Examples:
      skysense run --clip clip250 --out runs/c250          # the shipped model
      skysense run --clip clip250 --mask-source truth --out runs/truth
      skysense run --clip clip70 --model model.onnx --config paper --baseline-m 50 --out runs/p70
      skysense run --clip clip250 --model model.onnx --conf 0.4 --out runs/c250-strict
      skysense report runs/c250
    """
    import numpy as np

    from skysense.formats import read_clip
    from skysense.inference.config import load_pipeline_config, resolve_config_path
    from skysense.inference.grid import check_grid_budget
    from skysense.inference.runner import run_clip

    source = mask_source or "model"
    if source == "truth" and model is not None:
        raise click.UsageError("--model and --mask-source truth exclude each other")
    if conf is not None and (source == "truth" or model == "classical"):
        raise click.UsageError("--conf applies to an ONNX model, not to "
                               f"{'--mask-source truth' if source == 'truth' else 'classical'}")
    overrides: dict = {}
    if baseline_m is not None:
        overrides["sampling.baseline_m"] = baseline_m
    if wind_ned is not None:
        overrides["wind.remove"], overrides["wind.ned_ms"] = True, list(wind_ned)
    config = load_pipeline_config(config_path, overrides=overrides)
    check_grid_budget(config.grid, resolve_config_path(config_path))  # names the yaml
    if threads is not None:  # the same numbers as a campaign worker with these threads
        from skysense.inference.threads import limit_threads

        limit_threads(threads)
    clip = read_clip(clip_dir)
    segmenter = _segmenter(model, conf, threads) if source == "model" else None
    finish = None
    if not no_report:
        from skysense.report import build_report

        finish = build_report
    result = run_clip(
        clip,
        out,
        config,
        segmenter=segmenter,
        mask_source=source,
        rng=np.random.default_rng(seed),
        max_frames=max_frames,
        finish=finish,
    )
    m = result.metrics
    click.echo(
        f"{out}: {m['sample_frames']} sample frames, {m['frames_skipped']} frames skipped, "
        f"median iteration {_fmt(m.get('iteration_ms_median'), 'ms')}, "
        f"inside share <7 km {_fmt(m.get('inside_share_lt7km'), '')}, "
        f"first inside {_fmt(m.get('first_inside_m'), 'm')}"
    )
    if bag_out is not None:
        write_bag(out, bag_out)


def _segmenter(model: str | None, conf: float | None, threads: int | None):
    """The ``--model`` segmenter (the shipped one by default), said on stderr."""
    from skysense.inference.sources import open_segmenter

    seg = open_segmenter(model, conf, threads)
    if model == "classical":
        click.echo("model: classical", err=True)
    else:
        click.echo(f"model: {seg.path}{' (shipped)' if model is None else ''}, {seg.conf_note}",
                   err=True)
    return seg


def _fmt(v: float | None, unit: str) -> str:
    if v is None:
        return "n/a"
    return f"{v:.0f} {unit}".strip() if unit else f"{v:.3f}"
