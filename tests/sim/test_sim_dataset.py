"""Still datasets: MLAD-C layout, labels that agree with masks, identical files for a seed."""

from __future__ import annotations

import hashlib
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from skysense.cli import main
from skysense.datasets.polygons import denormalize_polygon, polygons_to_mask
from skysense.sim import render_dataset


def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("ds") / "synth"
    summary = render_dataset(root, 10, size=(128, 96), seed=4, val_frac=0.3, workers=1)
    assert (summary.train, summary.val) == (7, 3)
    return root


def test_layout_is_mladc(dataset: Path):
    meta = yaml.safe_load((dataset / "dataset.yaml").read_text())
    assert meta["train"] == "train/images" and meta["val"] == "val/images"
    assert list(meta["names"].values()) == ["cloud"]
    for split, n in (("train", 7), ("val", 3)):
        stems = {p.stem for p in (dataset / split / "images").glob("*.png")}
        assert len(stems) == n
        assert stems == {p.stem for p in (dataset / split / "labels").glob("*.txt")}
        assert stems == {p.stem for p in (dataset / split / "masks").glob("*.png")}


def test_polygons_and_masks_describe_the_same_clouds(dataset: Path):
    labelled = 0
    for label in sorted(dataset.glob("*/labels/*.txt")):
        mask = (
            cv2.imread(str(label.parents[1] / "masks" / f"{label.stem}.png"), cv2.IMREAD_GRAYSCALE)
            > 0
        )
        h, w = mask.shape
        polys = []
        for line in label.read_text().splitlines():
            vals = line.split()
            assert vals[0] == "0" and len(vals) >= 7 and len(vals) % 2 == 1
            xy = np.array(vals[1:], dtype=float).reshape(-1, 2)
            assert np.all((xy >= 0) & (xy <= 1))
            polys.append(denormalize_polygon(xy, w, h))
        filled = polygons_to_mask(polys, h, w)
        if mask.sum() == 0:
            assert not polys
            continue
        labelled += 1
        iou = (filled & mask).sum() / (filled | mask).sum()
        assert iou > 0.85, f"{label}: polygons vs mask IoU {iou:.3f}"
    assert labelled >= 6


def test_same_seed_same_bytes_any_worker_count(tmp_path: Path, dataset: Path, monkeypatch):
    from skysense.sim import parallel

    # 10 small stills are too little work to start a worker for (sim.parallel.workers_for):
    # make workers free, so that two processes really render them
    monkeypatch.setattr(parallel, "SPAWN_S", 1e-9)
    spawned = []
    real_pool = parallel.ProcessPoolExecutor
    monkeypatch.setattr(parallel, "ProcessPoolExecutor",
                        lambda n, **kw: spawned.append(n) or real_pool(n, **kw))
    again = tmp_path / "again"
    render_dataset(again, 10, size=(128, 96), seed=4, val_frac=0.3, workers=2)
    assert spawned == [2]
    assert _digest(again) == _digest(dataset)
    other = tmp_path / "other"
    render_dataset(other, 10, size=(128, 96), seed=5, val_frac=0.3, workers=1)
    assert _digest(other) != _digest(dataset)


def test_grayscale_option(tmp_path: Path):
    root = tmp_path / "ir"
    assert (
        main(
            [
                "sim",
                "dataset",
                "--out",
                str(root),
                "--n",
                "3",
                "--size",
                "64x48",
                "--seed",
                "1",
                "--channels",
                "1",
                "--workers",
                "1",
            ]
        )
        == 0
    )
    img = cv2.imread(str(next(root.glob("*/images/*.png"))), cv2.IMREAD_UNCHANGED)
    assert img.ndim == 2 and img.shape == (48, 64)
    assert yaml.safe_load((root / "dataset.yaml").read_text())["channels"] == 1


def test_bad_options_exit_1_and_write_nothing(tmp_path: Path, capsys):
    assert main(["sim", "dataset", "--out", str(tmp_path / "a"), "--n", "0"]) == 2  # usage
    assert (
        main(["sim", "dataset", "--out", str(tmp_path / "a"), "--n", "2", "--val-frac", "1.5"]) == 2
    )
    assert "--val-frac" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
