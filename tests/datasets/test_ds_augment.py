"""Augmentation: image, masks and polygons stay together; seeded; strict; offline output atomic."""

from __future__ import annotations

import subprocess
import sys

import cv2
import numpy as np
import pytest

from skysense.cli import main
from skysense.core.errors import ConfigError, DataError
from skysense.datasets import (
    AugmentConfig,
    Sample,
    TransformSpec,
    build_augmenter,
    check_dataset,
    load_augment_config,
    open_dataset,
)
from skysense.datasets.polygons import polygons_to_mask

GEOMETRIC = AugmentConfig(
    transforms=(
        TransformSpec("HorizontalFlip", 0.5),
        TransformSpec(
            "Affine",
            1.0,
            {"scale": [0.8, 1.3], "rotate": [-10, 10], "translate_percent": [-0.1, 0.1]},
        ),
        TransformSpec("RandomBrightnessContrast", 0.5),
        TransformSpec("MotionBlur", 0.3, {"blur_limit": [3, 5]}),
    )
)


def _shape_sample(channels=3):
    """A white ellipse and a white square on a dark sky: the image itself shows the truth."""
    h, w = 120, 160
    img = np.full((h, w, 3), 40, np.uint8)
    m1 = np.zeros((h, w), np.uint8)
    cv2.ellipse(m1, (55, 60), (30, 18), 20, 0, 360, 1, -1)
    m2 = np.zeros((h, w), np.uint8)
    cv2.rectangle(m2, (100, 30), (135, 70), 1, -1)
    img[(m1 | m2) > 0] = 230
    if channels == 1:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    masks = np.stack([m1, m2]).astype(bool)
    return Sample(image=img, masks=masks, polygons=[], classes=np.array([0, 1]))


@pytest.mark.parametrize("channels", [3, 1])
def test_masks_stay_on_the_shapes(channels):
    aug = build_augmenter(GEOMETRIC)
    sample = _shape_sample(channels)
    before = sample.image.copy()
    for seed in range(12):
        out = aug(sample, np.random.default_rng(seed))
        assert out.image.dtype == np.uint8 and out.image.ndim == (3 if channels == 3 else 2)
        gray = out.image if channels == 1 else cv2.cvtColor(out.image, cv2.COLOR_BGR2GRAY)
        bright = gray > 135
        union = out.cloud_mask
        inter = (bright & union).sum()
        assert inter / (bright | union).sum() > 0.9, seed  # the mask still covers the shape
        assert set(out.classes.tolist()) <= {0, 1} and len(out.polygons) == len(out.masks)
        for p, m in zip(out.polygons, out.masks, strict=True):  # polygons follow the masks
            assert np.array_equal(polygons_to_mask([p], *m.shape), m)
    assert np.array_equal(sample.image, before)  # the input is not modified


def test_default_recipe_loads_and_keeps_alignment_in_a_loose_sense():
    cfg = load_augment_config()
    assert {t.name for t in cfg.transforms} >= {
        "RandomFog",
        "RandomSunFlare",
        "MotionBlur",
        "ImageCompression",
        "Affine",
        "HorizontalFlip",
    }
    aug = build_augmenter(cfg)
    sample = _shape_sample()
    for seed in range(8):
        out = aug(sample, np.random.default_rng(seed))
        gray = cv2.cvtColor(out.image, cv2.COLOR_BGR2GRAY).astype(float)
        inside = out.cloud_mask
        assert inside.any() and gray[inside].mean() > gray[~inside].mean() + 40


def test_same_generator_state_same_output():
    aug = build_augmenter(load_augment_config())
    s = _shape_sample()
    a, b = aug(s, np.random.default_rng(4)), aug(s, np.random.default_rng(4))
    assert np.array_equal(a.image, b.image) and np.array_equal(a.masks, b.masks)
    outs = [aug(s, np.random.default_rng(k)).image for k in range(5)]
    assert len({o.tobytes() for o in outs}) == 5


def test_transforms_do_not_all_fire_together():
    """Each transform has its own seed: with p=0.5 the flips are not all in lock-step."""
    cfg = AugmentConfig(
        transforms=(
            TransformSpec("HorizontalFlip", 0.5),
            TransformSpec(
                "RandomBrightnessContrast",
                0.5,
                {"brightness_limit": [0.3, 0.3], "contrast_limit": [0, 0]},
            ),
        )
    )
    aug, s = build_augmenter(cfg), _shape_sample()
    combos = set()
    for k in range(40):
        out = aug(s, np.random.default_rng(k))
        flipped = out.masks[0][:, :80].sum() < out.masks[0][:, 80:].sum()
        brighter = out.image[0, 0, 0] > 40
        combos.add((bool(flipped), bool(brighter)))
    assert len(combos) == 4


def test_wrong_arguments_are_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"RandomFog.*fog_coef_lower"):
        build_augmenter(
            AugmentConfig(transforms=(TransformSpec("RandomFog", 1.0, {"fog_coef_lower": 0.1}),))
        )
    with pytest.raises(ConfigError, match="RandomGamma"):
        build_augmenter(
            AugmentConfig(
                transforms=(TransformSpec("RandomGamma", 1.0, {"gamma_limit": "bright"}),)
            )
        )
    bad = tmp_path / "aug.yaml"
    bad.write_text("transforms:\n  - name: ElasticTransform\n")
    with pytest.raises(ConfigError, match=r"aug\.yaml.*unknown transform 'ElasticTransform'"):
        load_augment_config(bad)
    bad.write_text("transform: []\n")
    with pytest.raises(ConfigError, match="did you mean 'transforms'"):
        load_augment_config(bad)


def test_offline_augment_is_complete_reproducible_and_checked(toy_gray, tmp_path, capsys):
    args = ["data", "augment", str(toy_gray), "--copies", "2", "--seed", "3"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    files_a = sorted(
        p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file()
    )
    files_b = sorted(
        p.relative_to(tmp_path / "b") for p in (tmp_path / "b").rglob("*") if p.is_file()
    )
    assert files_a == files_b
    assert all(
        (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes() for f in files_a
    )
    tr, va = open_dataset(tmp_path / "a", "train"), open_dataset(tmp_path / "a", "val")
    assert (len(tr), len(va)) == (6 * 3, 3) and tr.channels == 1  # originals + 2 copies; val copied
    assert check_dataset(tmp_path / "a") == []
    assert main([*args, "--seed", "4", "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "train" / "images" / "toy00000_aug0.png").read_bytes() != (
        tmp_path / "a" / "train" / "images" / "toy00000_aug0.png"
    ).read_bytes()


def test_offline_augment_leaves_nothing_on_error(toy, tmp_path):
    from skysense.datasets import augment_dataset

    sorted((toy / "train" / "images").iterdir())[-1].write_bytes(b"")
    with pytest.raises(DataError, match="empty file"):
        augment_dataset(toy, tmp_path / "out", load_augment_config(), copies=1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["toy"]  # no out, no staging folder


def test_import_stays_light():
    code = (
        "import sys, skysense.datasets as d; d.open_dataset; "
        "print('torch' in sys.modules, 'albumentations' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_no_instances_and_pickled_copies_behave_the_same():
    import pickle

    aug = build_augmenter(load_augment_config())
    copy = pickle.loads(pickle.dumps(aug))  # what a DataLoader worker gets
    empty = Sample(
        image=np.full((40, 50), 90, np.uint8),
        masks=np.zeros((0, 40, 50), bool),
        polygons=[],
        classes=np.zeros(0, np.int64),
    )
    a, b = aug(empty, np.random.default_rng(1)), copy(empty, np.random.default_rng(1))
    assert a.masks.shape == (0, 40, 50) and a.classes.shape == (0,) and a.image.shape == (40, 50)
    assert np.array_equal(a.image, b.image)
