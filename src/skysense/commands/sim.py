"""``skysense sim``: render still datasets and labelled cloud-approach clips."""

from __future__ import annotations

import click

from skysense.commands._common import (
    COUNT,
    FRACTION_OPEN,
    POSITIVE,
    SEED,
    SIZE,
    FiniteFloat,
    OptionInt,
    progress,
)

#: a frame rate, Hz (the scenario's own bound)
FPS = FiniteFloat(0.0, 1000.0, low_open=True)

#: render on a Dask cluster (skysense.engine); the files are those of a local render
SCHEDULER = click.option(
    "--scheduler", default=None, metavar="ADDRESS",
    help="Render on the Dask cluster at ADDRESS (tcp://HOST:8786) instead of local processes; "
    "OUT must be on storage every worker mounts at the same path. Same files as locally.")


@click.group("sim")
def sim() -> None:
    """Render synthetic cloud data: still datasets and labelled clips.

    \b
    Examples:
      skysense sim dataset --out synth --n 200 --size 640x480 --seed 1
      skysense sim dataset --out wide --n 1300 --size 640x480 --styles all
      skysense sim clip --scenario paper-approach --speed-kt 250 --out clip250
      skysense sim styles
    """


@sim.command("dataset")
@click.option(
    "--out", required=True, type=click.Path(file_okay=False), help="Dataset root to write."
)
@click.option("--n", "n", default=100, show_default=True, type=COUNT, help="Number of images.")
@click.option(
    "--size", default="800x600", show_default=True, type=SIZE, help="Image size WIDTHxHEIGHT."
)
@click.option(
    "--seed", default=0, show_default=True, type=SEED,
    help="Seed; equal seeds give identical files."
)
@click.option(
    "--val-frac", default=0.3, show_default=True, type=FRACTION_OPEN,
    help="Share of images in val/."
)
@click.option(
    "--channels",
    default=3,
    show_default=True,
    type=OptionInt(1, 3),
    help="3 for colour (BGR PNG), 1 for grayscale (infrared-like).",
)
@click.option(
    "--workers", default=None, type=COUNT, help="Processes [default: all cores]."
)
@click.option(
    "--styles",
    default=None,
    metavar="NAMES",
    help="Comma-separated styles or groups the images are drawn from, or 'all' (list: "
    "skysense sim styles) [default: cumulus, the original look; with --hold-out: all].",
)
@click.option(
    "--val-styles",
    default=None,
    metavar="NAMES",
    help="Styles for the val split only [default: those of --styles].",
)
@click.option(
    "--hold-out",
    default=None,
    metavar="NAME",
    help="Leave-one-style-out: train on --styles without NAME, validate on NAME alone.",
)
@SCHEDULER
def dataset_cmd(
    out: str,
    n: int,
    size: tuple[int, int],
    seed: int,
    val_frac: float,
    channels: int,
    workers: int | None,
    styles: str | None,
    val_styles: str | None,
    hold_out: str | None,
    scheduler: str | None,
) -> None:
    """Render random airborne stills with exact masks, in the MLAD-C layout.

    Writes OUT/{train,val}/{images,labels,masks} and OUT/dataset.yaml: YOLO segmentation
    polygons (normalised) traced from each cloud's instance mask, and 0/255 masks of the
    same clouds. The folder is written aside and moved into place when complete; an
    earlier dataset at OUT is replaced. OUT/styles.csv records each image's style, ground
    and effects. Without --styles the images are exactly those of the original renderer.

    \b
    Examples:
      skysense sim dataset --out synth --n 40 --size 640x480 --seed 1
      skysense sim dataset --out synth-ir --n 200 --channels 1 --seed 2
      skysense sim dataset --out wide --n 1300 --styles all --seed 1
      skysense sim dataset --out rough --n 200 --styles clouds,sea,snow,sensor
      skysense sim dataset --out loso-towering --n 1300 --hold-out towering
      skysense sim dataset --out xval --n 400 --styles cumulus,puffy --val-styles backlit
      skysense sim dataset --out /shared/synth --n 100000 --scheduler tcp://head:8786
    """
    from skysense.sim import render_dataset
    from skysense.sim.styles import hold_out as split_styles

    if hold_out is not None:
        if val_styles is not None:
            raise click.UsageError("--hold-out and --val-styles exclude each other")
        styles, val_styles = split_styles(styles or "all", hold_out)
    from skysense.engine.mapping import render_on

    with render_on(scheduler, out):
        summary = render_dataset(
            out,
            n,
            size=size,
            seed=seed,
            val_frac=val_frac,
            channels=channels,
            workers=workers,
            progress=_bar("images"),
            styles=styles,
            val_styles=val_styles,
        )
    click.echo(
        f"wrote {summary.train} train + {summary.val} val images, {summary.instances} cloud "
        f"polygons to {summary.root}"
    )


@sim.command("styles")
def styles_cmd() -> None:
    """List the styles, grounds, effects and groups that --styles accepts.

    Each image gets one cloud style and one ground (balanced over those selected in its
    split) and each selected sensor effect with probability 0.35 (sun and roll: always).

    \b
    Examples:
      skysense sim styles
    """
    from skysense.sim.styles import describe_styles

    for line in describe_styles():
        click.echo(line)


@sim.command("clip")
@click.option(
    "--out", required=True, type=click.Path(file_okay=False), help="Clip folder to write."
)
@click.option(
    "--scenario",
    default="paper-approach",
    show_default=True,
    help="Scenario name (configs/scenarios/NAME.yaml) or a YAML path.",
)
@click.option(
    "--speed-kt", type=POSITIVE, default=None,
    help="Ground speed in knots [default: the scenario's]."
)
@click.option("--fps", type=FPS, default=None, help="Frame rate [default: the scenario's].")
@click.option(
    "--size", type=SIZE, default=None, help="Image size WIDTHxHEIGHT [default: the scenario's]."
)
@click.option("--max-frames", type=COUNT, default=None, help="Stop after this many frames.")
@click.option("--seed", type=SEED, default=None, help="World seed [default: the scenario's].")
@click.option(
    "--workers", default=None, type=COUNT, help="Processes [default: all cores]."
)
@SCHEDULER
def clip_cmd(
    out: str,
    scenario: str,
    speed_kt: float | None,
    fps: float | None,
    size: tuple[int, int] | None,
    max_frames: int | None,
    seed: int | None,
    workers: int | None,
    scheduler: str | None,
) -> None:
    """Render a cloud-approach clip with poses, masks and ground-truth volumes.

    Writes OUT/clip.yaml, frames/, masks/, meta.csv and truth.yaml (DESIGN.md "Clips").
    The scenario is checked before anything is rendered.

    \b
    Examples:
      skysense sim clip --scenario paper-approach --speed-kt 250 --out clip250
      skysense sim clip --scenario paper-approach --speed-kt 70 --max-frames 600 --out clip70
      skysense sim clip --scenario my-scenario.yaml --size 400x300 --out small
      skysense sim clip --out /shared/clip250 --speed-kt 250 --scheduler tcp://head:8786
    """
    from skysense.sim import load_scenario, render_clip

    s = load_scenario(
        scenario, speed_kt=speed_kt, fps=fps, size=size, max_frames=max_frames, seed=seed
    )
    from skysense.engine.mapping import render_on

    with render_on(scheduler, out):
        summary = render_clip(s, out, workers=workers, progress=_bar("frames"))
    click.echo(
        f"wrote {summary.frames} frames ({summary.duration_s:.1f} s at {s.speed_kt:g} kt) to "
        f"{summary.root}"
    )


def _bar(unit: str):
    def wrap(it, total, desc):
        return progress(it, total=total, desc=desc, unit=unit)

    return wrap
