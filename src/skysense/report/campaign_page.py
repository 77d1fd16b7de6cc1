"""The comparison page of a campaign: every run side by side in one sortable table.

One self-contained ``report.html`` in the campaign folder (no network, no external files;
a few lines of inline script sort and filter the table). Per run: its parameters, the inside
share against range as a sparkline on axes shared by all runs, the headline metrics shaded
by value with the best of each column in bold, a link to the run's own report, and the
one-line error of a failed run.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

from skysense.core.files import write_text_atomic
from skysense.formats.run import ITERATIONS_FILE, REPORT_FILE, read_iterations_csv
from skysense.report.sparkline import inside_series, sparkline_svg

PAGE_FILE = "report.html"
#: (metrics key, header, unit, scale, better: "max" / "min" / "", shade: "good" / "bad" / "")
COLUMNS = (
    ("inside_share_lt7km", "inside < 7 km", "%", 100.0, "max", "good"),
    ("inside_share_gt11km", "inside > 11 km", "%", 100.0, "max", "good"),
    ("first_inside_m", "first inside", "km", 1e-3, "max", ""),
    ("margin_m", "margin", "km", 1e-3, "max", ""),
    ("outliers_gt1km_share", "outliers > 1 km", "%", 100.0, "min", "bad"),
    ("iteration_ms_median", "it. median", "ms", 1.0, "min", ""),
    ("iteration_ms_p95", "it. p95", "ms", 1.0, "min", ""),
    ("realtime_factor", "real-time factor", "", 1.0, "min", ""),
    ("sample_frames", "samples", "", 1.0, "", ""),
    ("peak_rss_mb", "peak", "MB", 1.0, "min", ""),
)
PARAMS = (("clip", "clip"), ("config", "config"), ("variant", "overrides"),
          ("model", "model"), ("seed", "seed"))

STYLE = """
body { font-family: sans-serif; margin: 1.5em; font-size: 13px; color: #222; }
h1 { font-size: 20px; margin-bottom: .2em; } p.sub { color: #555; margin-top: 0; }
table { border-collapse: collapse; } caption { text-align: left; color: #555; padding: 4px 0; }
th, td { padding: 3px 7px; border-bottom: 1px solid #e2e2e2; text-align: right;
  white-space: nowrap; }
th { position: sticky; top: 0; background: #f3f5f8; cursor: pointer; user-select: none;
  border-bottom: 2px solid #bbb; vertical-align: bottom; }
th.txt, td.txt { text-align: left; } th .u { display: block; font-weight: normal; color: #666; }
th[aria-sort=ascending] .u::after { content: " \\25B2"; }
th[aria-sort=descending] .u::after { content: " \\25BC"; }
tr:hover td { background-color: #fffbe6; } td.best { font-weight: bold; }
td.err { color: #a11; white-space: normal; text-align: left; max-width: 28em; }
td.ok { color: #176e17; } tr.failed td.txt:first-child a, tr.failed td:first-child { color: #a11; }
input { font-size: 13px; padding: 3px 6px; width: 22em; margin: .4em 0 .8em; }
svg.spark { display: block; } svg .frame { fill: #fafafa; stroke: #ccc; }
svg .km { stroke: #aaa; stroke-dasharray: 2 2; stroke-width: .8; }
svg .share { fill: none; stroke: #1f6fb4; stroke-width: 1.4; } svg .end { fill: #1f6fb4; }
svg .none { fill: #999; font-size: 10px; text-anchor: middle; }
.legend { color: #555; max-width: 70em; }
"""

SCRIPT = """
const table = document.getElementById('runs');
const body = table.tBodies[0];
table.tHead.querySelectorAll('th').forEach((th, i) => th.addEventListener('click', () => {
  const asc = th.getAttribute('aria-sort') !== 'ascending';
  table.tHead.querySelectorAll('th').forEach(h => h.removeAttribute('aria-sort'));
  th.setAttribute('aria-sort', asc ? 'ascending' : 'descending');
  const key = r => { const c = r.cells[i]; const v = c.dataset.v;
    return v === undefined ? c.textContent.trim().toLowerCase() : (v === '' ? null : +v); };
  const rows = Array.from(body.rows);
  rows.sort((a, b) => { const x = key(a), y = key(b);
    if (x === null || y === null) return (x === null) - (y === null);
    return (x < y ? -1 : x > y ? 1 : 0) * (asc ? 1 : -1); });
  rows.forEach(r => body.appendChild(r));
}));
const m = location.hash.match(/^#sort=(-?)([\\w]+)$/);  // e.g. report.html#sort=-margin_m
if (m) { const th = table.tHead.querySelector(`th[data-key="${m[2]}"]`);
  if (th) { th.click(); if (m[1]) th.click(); } }
document.getElementById('filter').addEventListener('input', e => {
  const words = e.target.value.toLowerCase().split(/\\s+/).filter(Boolean);
  Array.from(body.rows).forEach(r => { const t = r.textContent.toLowerCase();
    r.hidden = !words.every(w => t.includes(w)); });
});
"""


def _num(v: object) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v) if math.isfinite(float(v)) else None


def _shown(v: float | None, unit: str, scale: float) -> str:
    if v is None:
        return "—"
    x = v * scale
    if unit == "%" or unit == "km":
        return f"{x:.1f}"
    return f"{x:.2f}" if abs(x) < 10 and x != int(x) else f"{x:.0f}"


def _mean(series: list[tuple[float, float]]) -> float | None:
    """The inside share over a run's sample frames (what the sparkline column sorts by)."""
    return sum(v for _d, v in series) / len(series) if series else None


def _best(rows: list[dict]) -> dict[str, float]:
    """Each column's best value over the ok runs (for bold)."""
    out = {}
    for key, _h, _u, _s, better, _sh in COLUMNS:
        vals = [_num((r.get("metrics") or {}).get(key)) for r in rows if r.get("status") == "ok"]
        vals = [v for v in vals if v is not None]
        if better and len(vals) > 1 and min(vals) != max(vals):
            out[key] = max(vals) if better == "max" else min(vals)
    return out


def _metric_cell(v: float | None, col: tuple, best: dict[str, float]) -> str:
    key, _h, unit, scale, _b, shade = col
    cls = " class='best'" if v is not None and best.get(key) == v else ""
    style = ""
    if v is not None and shade:
        a = min(max(v, 0.0), 1.0) * 0.45
        rgb = "46,160,67" if shade == "good" else "215,58,73"
        style = f" style='background-color: rgba({rgb},{a:.2f})'"
    data = "" if v is None else f"{v:.10g}"
    return f"<td data-v='{data}'{cls}{style}>{_shown(v, unit, scale)}</td>"


def _row_html(r: dict, runs_dir: Path, spark: str, spark_v: float | None,
              best: dict[str, float]) -> str:
    name = str(r.get("run", ""))
    m = r.get("metrics") or {}
    link = runs_dir / name / REPORT_FILE
    label = html.escape(name)
    if link.is_file():
        label = f"<a href='{html.escape(f'{runs_dir.name}/{name}/{REPORT_FILE}')}'>{label}</a>"
    cells = [f"<td class='txt'>{label}</td>"]
    for key, _ in PARAMS:
        v = r.get(key)
        if key == "seed":
            data = v if isinstance(v, int) else ""
            cells.append(f"<td data-v='{data}'>{html.escape(str(v))}</td>")
        else:
            cells.append(f"<td class='txt'>{html.escape(str(v or ''))}</td>")
    cells.append(f"<td class='txt' data-v='{'' if spark_v is None else f'{spark_v:.6g}'}'>"
                 f"{spark}</td>")
    cells += [_metric_cell(_num(m.get(c[0])), c, best) for c in COLUMNS]
    wall = _num(r.get("wall_s"))
    cells.append(f"<td data-v='{'' if wall is None else wall}'>{_shown(wall, 's', 1.0)}</td>")
    status = str(r.get("status", ""))
    if status == "ok":
        note = "ok (earlier)" if r.get("reused") else "ok"
        cells.append(f"<td class='txt ok'>{note}</td>")
    else:
        err = html.escape(str(r.get("error") or status))
        cells.append(f"<td class='err' title='{err}'>{html.escape(status)}: {err}</td>")
    return f"<tr class='{html.escape(status)}'>{''.join(cells)}</tr>"


def build_campaign_page(folder: str | Path, summary: dict) -> Path:
    """Write FOLDER/report.html from a campaign summary (``summary.json``'s content)."""
    folder = Path(folder)
    runs_dir = folder / str(summary.get("runs_dir", "runs"))
    rows = [r for r in summary.get("runs", []) if isinstance(r, dict)]
    series = {}
    for r in rows:
        p = runs_dir / str(r.get("run", "")) / ITERATIONS_FILE
        series[r.get("run")] = inside_series(read_iterations_csv(p)) if (
            r.get("status") == "ok" and p.is_file()) else []
    dists = [d for s in series.values() for d, _ in s]
    far = math.ceil(max(dists, default=15000.0) / 1000.0) * 1000.0
    near = min(math.floor(min(dists, default=0.0) / 1000.0) * 1000.0, far - 1000.0)
    best = _best(rows)
    body = "\n".join(
        _row_html(r, runs_dir, sparkline_svg(series[r.get("run")], far, near)
                  if r.get("status") == "ok" else "", _mean(series[r.get("run")]), best)
        for r in rows
    )
    heads = ["<th class='txt' data-key='run'>run<span class='u'>&nbsp;</span></th>"]
    heads += [f"<th class='{'' if k == 'seed' else 'txt'}' data-key='{k}'>{h}"
              "<span class='u'>&nbsp;</span></th>" for k, h in PARAMS]
    heads.append(f"<th class='txt' data-key='spark'>inside share vs range<span class='u'>"
                 f"{far / 1000:.0f} → {near / 1000:.0f} km</span></th>")
    heads += [f"<th data-key='{k}'>{html.escape(h)}<span class='u'>{u or '&nbsp;'}</span></th>"
              for k, h, u, *_ in COLUMNS]
    heads += ["<th data-key='wall_s'>wall<span class='u'>s</span></th>",
              "<th class='txt' data-key='status'>status<span class='u'>&nbsp;</span></th>"]
    c = summary.get("counts", {})
    name = html.escape(str(summary.get("campaign", folder.name)))
    wall = _num(summary.get("wall_s"))
    sub = (f"{c.get('runs', len(rows))} runs: {c.get('ok', 0)} ok ({c.get('reused', 0)} from an "
           f"earlier campaign run), {c.get('failed', 0)} failed, {c.get('pending', 0)} pending"
           + (f"; campaign wall time {wall:.0f} s" if wall is not None else "")
           + ". Data: <a href='summary.csv'>summary.csv</a>, "
           "<a href='summary.json'>summary.json</a>.")
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>skysense campaign {name}</title>
<style>{STYLE}</style></head><body>
<h1>Campaign: {name}</h1>
<p class="sub">{sub}</p>
<input id="filter" type="search" placeholder="filter runs (words: clip, config, model…)">
<table id="runs"><caption>Click a column to sort (or open this page as
report.html#sort=KEY, #sort=-KEY for descending); best value of each column in bold.</caption>
<thead><tr>{''.join(heads)}</tr></thead>
<tbody>
{body}
</tbody></table>
<p class="legend">inside share: occupied cells inside the truth volumes over all occupied cells,
per sample frame, against the distance to the nearest cloud centre (all runs on the same axes;
dashed: 11 and 7 km, and 90 %). inside &lt; 7 km / &gt; 11 km and outliers &gt; 1 km are pooled
over the sample frames in that range; first inside: distance when the first occupied cell
inside a truth volume appeared; margin: how far before the critical distance the estimate
became reliable (negative: late); real-time factor: median iteration over median time between
sample frames (under 1 is real time).</p>
<script>{SCRIPT}</script>
</body></html>
"""
    out = folder / PAGE_FILE
    write_text_atomic(out, page)
    return out
