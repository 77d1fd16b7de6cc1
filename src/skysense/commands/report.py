"""``skysense report``: rebuild a run's plots and report.html, or a campaign's comparison page."""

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

    Reads config.yaml, iterations.csv, metrics.json, grid.npz and views.npz (the frame
    pictures, views/*.jpg) only (and samples.npz for --bag), so a run copied from another
    machine (or an older version) can be re-plotted.
    On a campaign folder (skysense campaign) it rebuilds the comparison page,
    CAMPAIGN/report.html, from summary.json and the runs' iterations.csv.

    \b
    Examples:
      skysense report runs/c250
      skysense report runs/c250 --bag runs/c250-bag
      skysense report runs/ablation          # a campaign folder
    """
    from skysense.report import build_report

    if (run_dir / "summary.json").is_file() and not (run_dir / "metrics.json").is_file():
        from skysense.campaign import read_summary
        from skysense.report.campaign_page import build_campaign_page

        if bag is not None:
            raise click.UsageError("--bag applies to a run folder, not to a campaign")
        click.echo(str(build_campaign_page(run_dir, read_summary(run_dir))))
        return

    from skysense.core.errors import DataError
    from skysense.core.files import staged_folder
    from skysense.formats.run import METRICS_FILE, REPORT_FILE
    from skysense.report.page import check_run_folder

    check_run_folder(run_dir)
    staged = None
    try:
        with staged_folder(run_dir, METRICS_FILE, "run", keep=True) as staged:
            build_report(staged)  # in a copy of the run (hard links), swapped in whole
    except DataError as exc:  # a broken file is named where it is, not in the copy
        if staged is None or exc.path is None or not exc.path.is_relative_to(staged):
            raise
        raise DataError(exc.message, run_dir / exc.path.relative_to(staged)) from exc
    click.echo(str(run_dir / REPORT_FILE))
    if bag is not None:
        write_bag(run_dir, bag)
