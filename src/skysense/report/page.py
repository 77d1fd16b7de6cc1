"""Build a run's plots and its one-file report.html from the run folder (DESIGN.md "Runs").

The page embeds every image as base64 and holds no scripts or external links, so it opens
from disk in any browser, on a machine without a server or network.
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path

import numpy as np

from skysense.core.errors import DataError
from skysense.core.files import open_atomic, write_text_atomic
from skysense.formats.run import (
    CONFIG_FILE,
    GRID_FILE,
    ITERATIONS_FILE,
    METRICS_FILE,
    PLOTS_DIR,
    REPORT_FILE,
    read_grid_npz,
    read_iterations_csv,
    read_metrics_json,
)
from skysense.report.captions import caption
from skysense.report.frame_views import write_frame_views

SUMMARY_KEYS = (
    ("frames", "frames", ""),
    ("frames_skipped", "frames skipped", ""),
    ("sample_frames", "sample frames", ""),
    ("speed_kt", "mean speed", "kt"),
    ("critical_distance_m", "critical distance (eqs. 1–2)", "m"),
    ("reliable_from_m", "reliable (> 90 % inside) from", "m"),
    ("margin_m", "margin before critical distance", "m"),
    ("first_inside_m", "first occupied cell inside truth at", "m"),
    ("inside_share_lt7km", "inside share < 7 km", "%"),
    ("inside_share_gt11km", "inside share > 11 km", "%"),
    ("outliers_gt1km_share", "outliers over 1 km from truth", "%"),
    ("iteration_ms_median", "iteration time, median", "ms"),
    ("iteration_ms_p95", "iteration time, p95", "ms"),
    ("sample_interval_ms_median", "time between sample frames", "ms"),
    ("realtime_factor", "real-time factor", ""),
    ("peak_rss_mb", "peak memory", "MB"),
)


def _fmt(v: object, unit: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if unit == "%":
        return f"{100 * float(v):.1f} %"
    if isinstance(v, float):
        return f"{v:,.2f} {unit}".strip() if abs(v) < 10 else f"{v:,.0f} {unit}".strip()
    return f"{v} {unit}".strip()


def _snapshots(grid: dict[str, np.ndarray]) -> list[dict[str, np.ndarray]]:
    n = int(grid.get("n_snapshots", np.array(0)))
    out = []
    for i in range(n):
        pre = f"snap{i}_"
        out.append({k[len(pre) :]: v for k, v in grid.items() if k.startswith(pre)})
    return out


def make_plots(run_dir: Path) -> list[Path]:
    """Draw every figure of a run into RUN/plots/*.png; returns the files in page order."""
    from skysense.report import plots

    rows = read_iterations_csv(run_dir / ITERATIONS_FILE)
    grid = read_grid_npz(run_dir / GRID_FILE)
    cell_m = float(grid["cell_m"])
    occ = float(grid.get("occupied_threshold", np.array(0.5)))
    snaps = _snapshots(grid)
    out_dir = run_dir / PLOTS_DIR
    out_dir.mkdir(exist_ok=True)
    figs: list[tuple[str, object]] = []
    if snaps:
        # the radar at the snapshot nearest 8 km (the paper's figure 11b), else the fullest one
        dists = np.array([float(s["dist_m"]) for s in snaps])
        cells = np.array([len(np.asarray(s["keys3d"])) for s in snaps])
        if np.isfinite(dists).any() and cells.max() > 0:
            score = np.where(cells > 0, np.abs(np.nan_to_num(dists, nan=1e12) - 8000.0), 1e13)
            pick = int(np.argmin(score))
        else:
            pick = int(np.argmax(cells))
        s = snaps[pick]
        figs.append(
            (
                "fig03a_radar",
                plots.radar_figure(
                    s["p2d"],
                    s["state2d"],
                    s["k0"],
                    cell_m,
                    s["aircraft_ne"],
                    float(s["heading_rad"]),
                    occ,
                    title=f"2D grid, {s['label']} (frame {int(s['frame'])})",
                ),
            )
        )
    figs.append(("fig08_features", plots.features_figure(rows)))
    figs.append(("fig09_losses", plots.losses_figure(rows)))
    figs.append(("fig10_inside_outside", plots.inside_outside_figure(rows)))
    figs.append(("fig12_outliers", plots.outliers_figure(rows)))
    if plots.has_column(rows, "wind_n_ms"):  # a wind was removed: given or estimated
        figs.append(("figw_wind", plots.wind_figure(rows)))
    if snaps:
        figs.append(
            (
                "fig11_snapshots3d",
                plots.snapshots_figure(snaps, cell_m, grid.get("truth_lo"), grid.get("truth_hi")),
            )
        )
    import matplotlib.pyplot as plt

    paths = []
    for name, fig in figs:
        p = out_dir / f"{name}.png"
        with open_atomic(p, "wb") as fh:
            fig.savefig(fh, dpi=90, format="png")
        plt.close(fig)
        paths.append(p)
    return paths


def check_run_folder(run_dir: str | Path) -> None:
    """Raise DataError unless ``run_dir`` holds the files a report is built from."""
    for name in (ITERATIONS_FILE, METRICS_FILE, GRID_FILE):
        if not (Path(run_dir) / name).is_file():
            raise DataError(f"not a run folder: {name} missing", run_dir)


def build_report(run_dir: str | Path) -> Path:
    """Rebuild RUN/plots/*.png, RUN/views/*.jpg and RUN/report.html from the run's files.

    Returns the page.
    """
    run_dir = Path(run_dir)
    check_run_folder(run_dir)
    metrics = read_metrics_json(run_dir / METRICS_FILE)
    pngs = make_plots(run_dir)
    views = write_frame_views(run_dir)
    config_text = (
        (run_dir / CONFIG_FILE).read_text(encoding="utf-8")
        if (run_dir / CONFIG_FILE).is_file()
        else ""
    )
    rows = "\n".join(
        f"<tr><th>{html.escape(label)}</th>"
        f"<td>{html.escape(_fmt(metrics.get(key), unit))}</td></tr>"
        for key, label, unit in SUMMARY_KEYS
    )
    verdict = ""
    if metrics.get("critical_distance_m") is not None and metrics.get("has_truth"):
        ok = metrics.get("reliable_before_critical")
        margin = metrics.get("margin_m")
        verdict = (
            f"<p class='{'ok' if ok else 'bad'}'>A reliable estimate (over 90 % of occupied cells "
            f"inside the truth) {'existed' if ok else 'did not exist'} before the critical "
            f"distance of {_fmt(metrics['critical_distance_m'], 'm')} at "
            f"{_fmt(metrics.get('speed_kt'), 'kt')}"
            f"{'' if margin is None else ', margin ' + _fmt(margin, 'm')}.</p>"
        )
    imgs = []
    for p in pngs:
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        imgs.append(
            f"<figure><img alt='{html.escape(p.stem)}' src='data:image/png;base64,{data}'>"
            f"<figcaption>{html.escape(caption(p.stem))}</figcaption></figure>"
        )
    frames = []
    for p in views:
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        label = p.stem.split("_", 1)[-1].replace("_", " ")
        frames.append(
            f"<figure><img alt='frame at {html.escape(label)}' "
            f"src='data:image/jpeg;base64,{data}'><figcaption>{html.escape(label)}: cloud mask "
            "(blue outline), feature tracks over their last views (yellow), tracked features "
            "(green), points triangulated at this frame (red)</figcaption></figure>"
        )
    frames_html = f"<h2>Frames</h2>\n{''.join(frames)}" if frames else ""
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>skysense run {html.escape(run_dir.name)}</title>
<style>
body {{ font-family: sans-serif; margin: 2em; max-width: 1100px; }}
table {{ border-collapse: collapse; }}
th, td {{ padding: 3px 10px; border-bottom: 1px solid #ddd; text-align: left; }}
img {{ max-width: 100%; }} figure {{ margin: 1.5em 0; }}
pre {{ background: #f4f4f4; padding: 1em; font-size: 85%; }}
.ok {{ color: #176e17; font-weight: bold; }} .bad {{ color: #a11; font-weight: bold; }}
</style></head><body>
<h1>Cloud position estimation: {html.escape(run_dir.name)}</h1>
{verdict}
<h2>Summary</h2>
<table>{rows}</table>
{frames_html}
<h2>Figures</h2>
{"".join(imgs)}
<h2>Configuration</h2>
<pre>{html.escape(config_text)}</pre>
</body></html>
"""
    out = run_dir / REPORT_FILE
    write_text_atomic(out, page)
    return out
