"""The campaign folder's summary: every run's parameters, status and metrics.json, one row each.

``summary.json`` keeps each row's metrics as a mapping (and a failed run's traceback when the
failure was a bug); ``summary.csv`` flattens the same rows, the parameters first, then
DESIGN.md's metrics keys, then the rest. Both are rewritten atomically as runs finish, so an
interrupted campaign still has a summary, with ``pending`` for the runs it did not reach.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

from skysense.campaign.task import RUN_INFO_FILE
from skysense.core.errors import DataError
from skysense.core.files import jsonable, write_json_atomic, write_text_atomic
from skysense.formats.run import METRICS_FILE, METRICS_KEYS, REPORT_FILE, read_metrics_json

SUMMARY_JSON = "summary.json"
SUMMARY_CSV = "summary.csv"
RUNS_DIR = "runs"
#: summary.csv's first columns (then the metrics)
PARAM_COLUMNS = (
    "run", "status", "error", "clip", "config", "variant", "overrides", "model", "seed",
    "wall_s", "worker", "reused", "input_hash", "clip_path", "config_source", "model_source",
)


def finished_row(run_dir: Path, input_hash: str, want_report: bool) -> dict | None:
    """The row of a run finished earlier with the same inputs, or None if it must run."""
    info_path, metrics_path = run_dir / RUN_INFO_FILE, run_dir / METRICS_FILE
    if not (info_path.is_file() and metrics_path.is_file()):
        return None
    if want_report and not (run_dir / REPORT_FILE).is_file():
        return None
    try:
        info = json.loads(info_path.read_text(encoding="utf-8"))
        metrics = read_metrics_json(metrics_path)
    except (OSError, ValueError, DataError):
        return None
    if not isinstance(info, dict) or info.get("input_hash") != input_hash:
        return None
    return {**info, "status": "ok", "error": "", "reused": True, "metrics": metrics}


def pending_row(params: dict, input_hash: str) -> dict:
    """The row of a run not finished yet."""
    return {**params, "input_hash": input_hash, "status": "pending", "error": ""}


def metric_columns(rows: list[dict]) -> list[str]:
    """DESIGN.md's metrics keys, then every other key any row has, sorted."""
    extra = sorted({k for r in rows for k in (r.get("metrics") or {})} - set(METRICS_KEYS))
    return [*METRICS_KEYS, *extra]


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (dict, list)):
        return json.dumps(jsonable(v), sort_keys=True)
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def summary_csv_text(rows: list[dict]) -> str:
    """summary.csv: one line per run, parameters then metrics (empty where missing)."""
    cols = metric_columns(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*PARAM_COLUMNS, *cols])
    for r in rows:
        m = r.get("metrics") or {}
        w.writerow([_cell(r.get(c)) for c in PARAM_COLUMNS] + [_cell(m.get(c)) for c in cols])
    return buf.getvalue()


def counts(rows: list[dict]) -> dict[str, int]:
    """Runs per status (ok, failed, pending) and how many of the ok ones were reused."""
    out = {"runs": len(rows), "ok": 0, "failed": 0, "pending": 0, "reused": 0}
    for r in rows:
        out[r.get("status", "pending")] = out.get(r.get("status", "pending"), 0) + 1
        out["reused"] += bool(r.get("reused"))
    return out


def write_summary(folder: Path, name: str, rows: list[dict], wall_s: float | None = None) -> dict:
    """Write summary.json and summary.csv into the campaign folder (atomically); the data."""
    data = {"format": "skysense-campaign-summary/1", "campaign": name, "counts": counts(rows),
            "wall_s": wall_s, "runs_dir": RUNS_DIR, "runs": rows}
    write_json_atomic(folder / SUMMARY_JSON, data)
    write_text_atomic(folder / SUMMARY_CSV, summary_csv_text(rows))
    return data


def read_summary(folder: str | Path) -> dict:
    """Read a campaign folder's summary.json.

    Raises:
        DataError: missing or unreadable (the folder is not a campaign folder).
    """
    p = Path(folder) / SUMMARY_JSON
    if not p.is_file():
        raise DataError(f"not a campaign folder: {SUMMARY_JSON} missing", folder)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DataError(f"cannot read: {exc}", p) from exc
    if not isinstance(data, dict) or not isinstance(data.get("runs"), list):
        raise DataError("not a campaign summary (no 'runs' list)", p)
    return data
