"""``skysense campaign``: many runs (clips x configs x models x seeds) on Dask, compared."""

from __future__ import annotations

from pathlib import Path

import click

from skysense.commands._common import COUNT, SEED, THREADS


def _split(values: tuple[str, ...]) -> tuple[str, ...] | None:
    """Repeated and comma-separated option values as one tuple (None when not given)."""
    out = tuple(v.strip() for item in values for v in item.split(",") if v.strip())
    return out or None


@click.command("campaign")
@click.argument("sources", nargs=-1)
@click.option("--out", required=True, type=click.Path(path_type=Path, file_okay=False),
              help="Campaign folder: runs/NAME/, summary.csv/.json, report.html.")
@click.option("--config", "configs", multiple=True, metavar="NAME|YAML",
              help="Pipeline config(s), repeatable or comma-separated [default: the file's, "
              "else default].")
@click.option("--model", "models", multiple=True, metavar="M",
              help="Mask source(s): FILE.onnx, shipped, classical or truth (the clip's masks) "
              "[default: the file's, else shipped].")
@click.option("--seed", "seeds", multiple=True, type=SEED, help="Seed(s) of RANSAC [default: 0].")
@click.option("--max-frames", type=COUNT, default=None,
              help="Stop every run after this many frames.")
@click.option("--threads", type=THREADS, default=None,
              help="onnxruntime / OpenCV threads per worker process [default: 1].")
@click.option("--no-report", is_flag=True, default=None,
              help="No plots and report.html per run (the comparison page is still built).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run on an existing Dask cluster (tcp://HOST:8786) instead of a local one.")
@click.option("--workers", type=COUNT, default=None,
              help="Worker processes of the local cluster [default: one per core].")
@click.option("--force", is_flag=True, help="Run every run again, even finished ones.")
@click.option("--dry-run", is_flag=True, help="List the runs and what would run; run nothing.")
def campaign(
    sources: tuple[str, ...],
    out: Path,
    configs: tuple[str, ...],
    models: tuple[str, ...],
    seeds: tuple[int, ...],
    max_frames: int | None,
    threads: int | None,
    no_report: bool | None,
    scheduler: str | None,
    workers: int | None,
    force: bool,
    dry_run: bool,
) -> None:
    """Run every combination of clips, configs, overrides, models and seeds, and compare.

    SOURCES is a campaign file (.yaml; docs/campaigns.md has its keys), clip folders or globs,
    or both (clips given here replace the file's). Each run is a normal `skysense run` folder
    under OUT/runs/, built aside and swapped in whole; OUT/summary.csv and summary.json hold
    every run's parameters and metrics, OUT/report.html compares them (sortable). A run that
    fails on bad input is recorded with its error and the others go on (exit code 1 at the
    end). Running it again skips runs whose clip, config and model did not change.

    The runs go to a local Dask cluster (one single-threaded worker process per core) or, with
    --scheduler, to an existing one; clips, models and OUT must then be on storage that every
    worker mounts at the same path.

    \b
    Examples:
      skysense campaign flights/* --model truth --config paper,default --out runs/flights
      skysense campaign ablation.yaml --out runs/ablation
      skysense campaign ablation.yaml --out runs/ablation --scheduler tcp://head:8786
      skysense campaign ablation.yaml --out runs/ablation --dry-run
      skysense report runs/ablation
    """
    from skysense.campaign import load_campaign, run_campaign
    from skysense.campaign.driver import plan

    files = [s for s in sources if s.lower().endswith((".yaml", ".yml"))]
    clips = tuple(s for s in sources if s not in files)
    if len(files) > 1:
        raise click.UsageError(f"one campaign file at a time, got {len(files)}: {files}")
    if not files and not clips:
        raise click.UsageError("give a campaign file or clip folders")
    cli = {"clips": clips or None, "configs": _split(configs), "models": _split(models),
           "seeds": seeds or None, "max_frames": max_frames, "threads": threads,
           "report": False if no_report else None}
    camp = load_campaign(files[0] if files else None, cli)
    if dry_run:
        _rows, todo = plan(camp, out, force)
        names = {t.spec.name for t in todo}
        for spec in camp.runs:
            click.echo(f"{'run  ' if spec.name in names else 'reuse'} {spec.name}")
        click.echo(f"{len(camp.runs)} runs, {len(todo)} to run")
        return
    result = run_campaign(camp, out, scheduler=scheduler, workers=workers, force=force,
                          echo=lambda line: click.echo(line, err=True))
    c = result.counts
    click.echo(f"{result.folder}: {c['ok']} of {c['runs']} runs ok ({c['reused']} earlier), "
               f"{c['failed']} failed, {result.wall_s:.0f} s; comparison: {result.page}")
    if c["failed"]:
        for r in result.rows:
            if r.get("status") != "ok":
                click.echo(f"failed: {r['run']}: {r.get('error')}", err=True)
        raise click.exceptions.Exit(1)
