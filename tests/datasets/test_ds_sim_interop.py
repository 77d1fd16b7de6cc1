"""Datasets written by ``skysense sim dataset`` pass the check and load, colour and grayscale."""

from __future__ import annotations

import numpy as np
import pytest

from skysense.datasets import check_dataset, open_dataset, read_mask


@pytest.mark.parametrize("channels", [3, 1])
def test_sim_dataset_checks_clean_and_loads(tmp_path, channels):
    sim = pytest.importorskip("skysense.sim.dataset")
    summary = sim.render_dataset(
        tmp_path / "sim", 4, size=(96, 72), seed=2, channels=channels, workers=1
    )
    assert check_dataset(summary.root) == []
    ds = open_dataset(summary.root, "all")
    assert len(ds) == 4 and ds.channels == channels
    instances = 0
    for s in ds:
        assert s.image.ndim == (3 if channels == 3 else 2)
        stored = read_mask(s.mask_path)
        union = s.cloud_mask
        if stored.any():  # the label polygons (simplified by the renderer) match its mask
            assert (stored & union).sum() / (stored | union).sum() > 0.9
        instances += len(s.masks)
    assert instances == summary.instances
    assert np.all([len(p) >= 3 for s in ds for p in s.polygons])
