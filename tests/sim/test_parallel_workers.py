"""How many worker processes a render starts: never more than the work pays for."""

from __future__ import annotations

import os

from skysense.sim.clip import frame_seconds
from skysense.sim.dataset import still_seconds
from skysense.sim.parallel import SPAWN_S, parallel_map, workers_for


def test_workers_are_capped_by_cores_items_and_work() -> None:
    assert workers_for(None, 4, 10) == 4  # no estimate: the cores
    assert workers_for(None, 4, 2) == 2  # never more processes than items
    assert workers_for(None, 4, 0) == 1
    # SPAWN_S = 1.5 s per worker: 2.9 s of work pays for one, 3.0 s for two, 100 s for all four
    assert SPAWN_S == 1.5
    assert workers_for(2.9, 4, 100) == 1
    assert workers_for(3.0, 4, 100) == 2
    assert workers_for(100.0, 4, 100) == 4
    assert workers_for(0.0, 8, 100) == 1


def test_the_estimates_grow_with_the_pixels() -> None:
    # 8 stills at 160x120: 8 * (0.1 + 2.6e-6 * 19200) = 1.2 s, one process
    assert abs(8 * still_seconds((160, 120)) - 1.199) < 1e-3
    # 400 stills at 640x480: 400 * (0.1 + 2.6e-6 * 307200) = 359 s, every core
    assert workers_for(400 * still_seconds((640, 480)), 16, 400) == 16
    # 8 frames at 320x240: 8 * (0.02 + 0.7e-6 * 76800) = 0.59 s
    assert abs(8 * frame_seconds((320, 240)) - 0.590) < 1e-3


def _pid(_: int) -> int:
    return os.getpid()


def test_a_small_job_runs_in_this_process() -> None:
    assert set(parallel_map(_pid, list(range(4)), 2, work_s=0.5)) == {os.getpid()}
