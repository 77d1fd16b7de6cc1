"""Training samples: fitted before augmentation, cached, and rectangular inputs."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from skysense.core.errors import ConfigError
from skysense.datasets import AugmentConfig, TransformSpec, build_augmenter, open_dataset
from skysense.training.config import TrainConfig
from skysense.training.data import TrainDataset, encode_sample, fit_to_input


@pytest.fixture(scope="module")
def samples(toy_rgb: Path) -> list:
    ds = open_dataset(toy_rgb, "train")
    return [ds[i] for i in range(6)]


@pytest.mark.parametrize(
    ("imgsz", "fitted_hw", "gain"), [(64, (48, 64), 0.5), ((64, 96), (64, 85), 2 / 3)]
)
def test_fitting_first_gives_the_same_input_as_letterboxing_the_file(
    samples, imgsz, fitted_hw, gain
) -> None:
    for s in samples:
        assert s.image.shape[:2] == (96, 128)
        direct = encode_sample(s, imgsz, 3)
        fitted, scale = fit_to_input(s, imgsz)
        assert fitted.image.shape[:2] == fitted_hw and scale == pytest.approx(gain)
        via = encode_sample(fitted, imgsz, 3)
        assert torch.equal(direct["image"], via["image"])
        assert torch.equal(direct["masks"], via["masks"])
        assert torch.equal(direct["boxes"], via["boxes"])


def test_rectangular_input_is_not_padded_for_a_matching_aspect(samples) -> None:
    item = encode_sample(samples[0], (96, 128), 3)
    assert item["image"].shape == (3, 96, 128) and item["masks"].shape[1:] == (96, 128)
    assert (item["image"] != 114).any(dim=0).float().mean() > 0.99  # no letterbox bars
    x1, y1, x2, y2 = item["boxes"].T
    assert bool((x2 <= 128).all() and (y2 <= 96).all() and (x1 < x2).all() and (y1 < y2).all())


def test_cached_items_are_the_items(samples) -> None:
    aug = build_augmenter(
        AugmentConfig(
            transforms=(
                TransformSpec("HorizontalFlip", 0.5),
                TransformSpec("Affine", 1.0, {"scale": [0.9, 1.2], "rotate": [-5, 5]}),
            )
        )
    )
    plain = TrainDataset(samples, 64, 3, aug, seed=3)
    cached = TrainDataset(samples, 64, 3, aug, seed=3, cache=True)
    for epoch in (0, 1):
        plain.set_epoch(epoch)
        cached.set_epoch(epoch)
        for i in range(len(samples)):
            a, b = plain[i], cached[i]
            for key in ("image", "masks", "boxes", "classes"):
                assert torch.equal(a[key], b[key]), (epoch, i, key)
    assert len(cached.cache) == len(samples)
    plain.set_epoch(0)
    first = plain[1]["image"]
    plain.set_epoch(1)
    assert not torch.equal(first, plain[1]["image"])  # the augmentation changes per epoch


def test_min_area_is_kept_in_the_files_pixels(samples) -> None:
    aug = build_augmenter(
        AugmentConfig(transforms=(TransformSpec("HorizontalFlip", 1.0),), min_area=40.0)
    )
    s = samples[0]
    areas = s.masks.reshape(len(s.masks), -1).sum(1)
    ds = TrainDataset([s], 64, 3, aug)
    kept = len(ds[0]["classes"])
    # the 40 px² threshold of the recipe becomes 10 px² at half size: the same clouds survive
    assert kept == int((areas >= 40).sum())


def test_imgsz_must_be_multiples_of_32() -> None:
    assert TrainConfig(imgsz=(288, 384)).input_shape == (288, 384)
    assert TrainConfig(imgsz=320).input_shape == (320, 320)
    with pytest.raises(ConfigError, match="multiples of 32"):
        TrainConfig(imgsz=(300, 384))
