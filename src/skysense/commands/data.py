"""``skysense data``: check, convert, split and augment segmentation datasets (and check clips)."""

from __future__ import annotations

from pathlib import Path

import click

from skysense.commands._common import COUNT, FRACTION, SEED, THREADS, OptionInt, progress
from skysense.commands.bags import export_bag_cmd, import_bag_cmd

_VALUE_RANGE = OptionInt(0, 65535)
_cloud_value = click.option(
    "--cloud-value", type=_VALUE_RANGE, default=None,
    help="Mask value that is cloud (default: nonzero), for a dataset without yaml.",
)
_ignore_value = click.option(
    "--ignore-value", type=_VALUE_RANGE, default=None,
    help="Mask value that counts in no metric, for a dataset without yaml.",
)


@click.group("data")
def data() -> None:
    """Check, convert, split and augment cloud segmentation datasets.

    \b
    Layouts: MLAD-C (a dataset yaml with train/ and val/, each with images/, labels/,
    masks/), full_hd_mladc / MLSD-C pair folders (images/ + masks/), COCO instance JSON
    (annotations/instances_{train,val}.json beside images/), the sky photograph sets as
    published (SWIMSEG, SWINSEG, SWINySEG: images/ + GTmaps/ + metadata.csv; HYTA:
    images/ + 2GT/), and clips.
    Flight recordings (ROS bags) become clips with import-bag, and clips bags with export-bag.

    \b
    Examples:
      skysense data check MLAD-C/augmented_mladc/mladc.yaml
      skysense data check clip250
      skysense data convert MLAD-C/full_hd_mladc --out full_hd_yolo --to yolo
      skysense data convert synth --out synth_coco --to coco
      skysense data convert synth_coco --out synth_back --to masks
      skysense data split MLSD-C --out mlsdc_split --val-frac 0.3 --seed 0
      skysense data split swimseg --out swimseg_by_day --group-by Date --link
      skysense data augment synth --out synth_aug --copies 2
      skysense data import-bag flight.bag --out clip-flight
    """


@data.command("check")
@click.argument("path", type=click.Path(path_type=Path))
@click.option("--workers", type=THREADS, default=4, show_default=True,
              help="Image decoding threads.")
@_cloud_value
@_ignore_value
def check(path: Path, workers: int, cloud_value: int | None, ignore_value: int | None) -> None:
    """Check a dataset (folder or yaml) or a clip; list every problem, one per line.

    Exits 1 when anything is wrong (the problems and their count on stderr), 0 with a
    summary (images, instances, cloud pixel fraction, sizes) on stdout when all is well.

    \b
    Examples:
      skysense data check MLAD-C/augmented_mladc/mladc.yaml
      skysense data check full_hd_mladc
      skysense data check swimseg
      skysense data check fisheye_pairs --ignore-value 128
      skysense data check clip250
    """
    from skysense.datasets.check import inspect_dataset
    from skysense.datasets.clips import clip_summary, is_clip_path

    if is_clip_path(path):
        from skysense.formats.clip import inspect_clip

        clip, problems = inspect_clip(path, decode=True)
        summary = clip_summary(clip) if clip is not None else []
    else:
        report = inspect_dataset(
            path,
            progress=lambda it, total: progress(it, total=total, desc="check", unit="img"),
            workers=workers,
            cloud_value=cloud_value,
            ignore_value=ignore_value,
        )
        problems, summary = report.problems, report.summary_lines()
    for p in problems:  # problems are diagnostics: stderr; stdout keeps only the summary
        click.echo(str(p), err=True)
    if problems:
        click.echo(f"{len(problems)} problem(s) in {path}", err=True)
        raise click.exceptions.Exit(1)
    click.echo(f"{path}: OK")
    for line in summary:
        click.echo(f"  {line}")


@data.command("convert")
@click.argument("src", type=click.Path(exists=True, path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path), help="New dataset folder.")
@click.option(
    "--to",
    "to",
    required=True,
    type=click.Choice(["yolo", "masks", "coco"]),
    help="yolo: images + labels; masks: images + 0/255 masks; coco: instance JSON (RLE).",
)
@click.option("--val-frac", type=FRACTION, default=0.3, show_default=True,
              help="Split of a pair-folder source.")
@click.option("--seed", type=SEED, default=0, show_default=True,
              help="Split seed of a pair-folder source.")
@_cloud_value
@_ignore_value
def convert(
    src: Path,
    out: Path,
    to: str,
    val_frac: float,
    seed: int,
    cloud_value: int | None,
    ignore_value: int | None,
) -> None:
    """Convert a dataset between layouts, or export COCO instance JSON.

    \b
    Examples:
      skysense data convert full_hd_mladc --out full_hd_yolo --to yolo
      skysense data convert synth --out synth_coco --to coco
    """
    from skysense.datasets.convert import convert_dataset

    convert_dataset(
        src,
        out,
        to,
        val_frac=val_frac,
        seed=seed,
        progress=lambda it, total, desc: progress(it, total=total, desc=desc, unit="img"),
        cloud_value=cloud_value,
        ignore_value=ignore_value,
    )
    click.echo(f"wrote {out}")


@data.command("split")
@click.argument("src", type=click.Path(exists=True, path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path), help="New dataset folder.")
@click.option("--val-frac", type=FRACTION, default=0.3, show_default=True, help="Validation share.")
@click.option("--seed", type=SEED, default=0, show_default=True, help="Split seed.")
@click.option("--link", is_flag=True, help="Symlink the files instead of copying them.")
@click.option(
    "--group-by",
    "group_by",
    default=None,
    help="Comma-separated metadata.csv columns (e.g. Date): a group never straddles train and "
    "val. Groups are permuted by --seed and taken whole into val until it holds "
    "round(n * val-frac) images.",
)
@_cloud_value
@_ignore_value
def split(
    src: Path,
    out: Path,
    val_frac: float,
    seed: int,
    link: bool,
    group_by: str | None,
    cloud_value: int | None,
    ignore_value: int | None,
) -> None:
    """Write a deterministic train/val split (default 70:30) as a new dataset.

    \b
    Examples:
      skysense data split full_hd_mladc --out full_hd_split
      skysense data split full_hd_mladc --out fhd_80_20 --val-frac 0.2 --seed 1 --link
      skysense data split swimseg --out swimseg_by_day --group-by Date --val-frac 0.3 --seed 0
    """
    from skysense.datasets.split import split_dataset

    columns = None
    if group_by is not None:
        columns = [c.strip() for c in group_by.split(",") if c.strip()]
        if not columns:
            raise click.BadParameter("name at least one metadata.csv column",
                                     param_hint="--group-by")
    out_path = split_dataset(
        src,
        out,
        val_frac=val_frac,
        seed=seed,
        link=link,
        progress=lambda it, total, desc: progress(it, total=total, desc=desc, unit="img"),
        group_by=columns,
        cloud_value=cloud_value,
        ignore_value=ignore_value,
    )
    n_train = sum(1 for _ in (out_path / "train" / "images").iterdir())
    n_val = sum(1 for _ in (out_path / "val" / "images").iterdir())
    share = n_val / (n_train + n_val) if n_train + n_val else 0.0
    click.echo(f"wrote {out}: train {n_train}, val {n_val} ({share:.1%} val)")


@data.command("augment")
@click.argument("src", type=click.Path(exists=True, path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path), help="New dataset folder.")
@click.option(
    "--config",
    "config",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="Augmentation recipe (default: configs/augment/default.yaml).",
)
@click.option("--copies", type=COUNT, default=1, show_default=True,
              help="Augmented versions per image.")
@click.option("--seed", type=SEED, default=0, show_default=True,
              help="Seed; a rerun writes the same files.")
@click.option(
    "--splits",
    default="train",
    show_default=True,
    help="Comma-separated splits to augment; the others are copied unchanged.",
)
@click.option("--no-originals", is_flag=True, help="Leave the original images out.")
def augment(
    src: Path,
    out: Path,
    config: Path | None,
    copies: int,
    seed: int,
    splits: str,
    no_originals: bool,
) -> None:
    """Write an augmented copy of a dataset in the same layout (offline augmentation).

    \b
    Examples:
      skysense data augment synth --out synth_aug --copies 4
      skysense data augment synth --out synth_aug --config configs/augment/default.yaml --seed 3
    """
    from skysense.datasets.augment import augment_dataset
    from skysense.datasets.augment_config import load_augment_config

    cfg = load_augment_config(config)
    augment_dataset(
        src,
        out,
        cfg,
        copies=copies,
        seed=seed,
        splits=tuple(s.strip() for s in splits.split(",") if s.strip()),
        keep_originals=not no_originals,
        progress=lambda it, total, desc: progress(it, total=total, desc=desc, unit="img"),
    )
    click.echo(f"wrote {out}")


data.add_command(import_bag_cmd)
data.add_command(export_bag_cmd)
