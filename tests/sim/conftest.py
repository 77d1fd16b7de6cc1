"""Shared fixtures for the sim tests: small, fast scenarios."""

from __future__ import annotations

import pytest

from skysense.sim import load_scenario


@pytest.fixture(scope="session")
def small_paper():
    """paper-approach at 160x120 and 250 kt, 6 frames starting 60 s into the approach."""
    return load_scenario("paper-approach", speed_kt=250, size=[160, 120], max_frames=6)
