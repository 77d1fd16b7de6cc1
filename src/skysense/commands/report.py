"""``skysense report``: rebuild a run's plots and report.html from its files."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("report")
@click.argument("run_dir", type=click.Path(path_type=Path))
def report(run_dir: Path) -> None:
    """Rebuild RUN_DIR/plots/*.png and RUN_DIR/report.html from the run's files.

    Reads config.yaml, iterations.csv, metrics.json and grid.npz only, so a run copied from
    another machine (or an older version) can be re-plotted.

    \b
    Examples:
      skysense report runs/c250
    """
    from skysense.report import build_report

    page = build_report(run_dir)
    click.echo(str(page))
