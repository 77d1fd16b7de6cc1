"""``skysense report``: rebuild a run's plots and report.html from its files."""

from __future__ import annotations

from pathlib import Path

import click

from skysense.commands.bags import BAG_OUT, write_bag


@click.command("report")
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option("--bag", type=BAG_OUT, default=None,
              help="Also write the run as a ROS 2 bag (as skysense run --bag-out).")
def report(run_dir: Path, bag: Path | None) -> None:
    """Rebuild RUN_DIR/plots/*.png and RUN_DIR/report.html from the run's files.

    Reads config.yaml, iterations.csv, metrics.json and grid.npz only (and samples.npz for
    --bag), so a run copied from another machine (or an older version) can be re-plotted.

    \b
    Examples:
      skysense report runs/c250
      skysense report runs/c250 --bag runs/c250-bag
    """
    from skysense.report import build_report

    page = build_report(run_dir)
    click.echo(str(page))
    if bag is not None:
        write_bag(run_dir, bag)
