"""Worker-side pieces: each run's own peak memory, one-line errors, per-process sessions."""

from __future__ import annotations

import numpy as np
import pytest

from skysense.campaign.task import one_line, worker_segmenter
from skysense.core.errors import DataError
from skysense.inference.recording import peak_rss_mb, reset_peak_rss


def test_peak_memory_restarts_for_each_run():
    big = np.ones(40_000_000)  # 320 MB
    big[::4096] = 2.0
    high = peak_rss_mb()
    del big
    if not reset_peak_rss():
        pytest.skip("this kernel cannot reset the peak (no /proc/self/clear_refs)")
    assert peak_rss_mb() < high - 200


def test_errors_are_one_line():
    assert one_line(DataError("bad\nfile", "x/clip.yaml")) == "x/clip.yaml: bad file"
    assert one_line(ValueError("a\n  b")) == "ValueError: a b"


def test_a_worker_opens_one_session_per_model():
    a = worker_segmenter("classical", None, 1)
    assert worker_segmenter("classical", None, 1) is a


def test_importing_the_campaign_code_pulls_in_neither_torch_nor_dask():
    """Dask is imported when a cluster is opened, torch never (the runs are runtime code)."""
    import json
    import subprocess
    import sys

    code = ("import json, sys, skysense.campaign, skysense.engine, skysense.commands.campaign\n"
            "print(json.dumps([m for m in ('torch', 'distributed', 'dask') if m in sys.modules]))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout.strip().splitlines()[-1]) == []
