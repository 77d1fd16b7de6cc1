"""The classical baseline: finds bright textured blobs on a sky gradient, rejects plain sky and
ground-like detail, in colour and grayscale."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from skysense.core.errors import ConfigError, ShapeError
from skysense.datasets.toy import make_toy_sample
from skysense.inference.classical import ClassicalConfig, ClassicalSegmenter, cloudiness_map


def sky(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    """A BGR sky: deep blue at the top to pale blue at the horizon, with sensor noise."""
    y = np.linspace(0, 1, h, dtype=np.float32)[:, None, None] * np.ones((1, w, 1), np.float32)
    bgr = np.concatenate([210 - 50 * y, 140 - 10 * y, 60 + 60 * y], axis=2)
    return np.clip(bgr + rng.normal(0, 3, bgr.shape), 0, 255).astype(np.uint8)


def blob_mask(h: int, w: int, rng: np.random.Generator, cx: float, cy: float,
              r: float) -> np.ndarray:
    """A lumpy blob: a union of discs around (cx, cy)."""
    m = np.zeros((h, w), np.uint8)
    cv2.circle(m, (round(cx), round(cy)), round(r), 1, -1)
    for _ in range(6):
        a = rng.uniform(0, 2 * np.pi)
        cv2.circle(m, (round(cx + 0.7 * r * np.cos(a)), round(cy + 0.6 * r * np.sin(a))),
                   round(r * rng.uniform(0.4, 0.7)), 1, -1)
    return m.astype(bool)


def paint_cloud(img: np.ndarray, mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """White-grey cloud with a strong billowy texture and a soft, 3-px feathered edge."""
    h, w = mask.shape
    tex = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 3.0)
    tex = tex / (tex.std() + 1e-6)
    cloud = np.clip(215 + 18 * tex, 0, 255)[..., None] * np.array([1.0, 0.99, 0.97], np.float32)
    alpha = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 1.0)[..., None]
    return np.clip(alpha * cloud + (1 - alpha) * img, 0, 255).astype(np.uint8)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


@pytest.fixture
def cloudy():
    rng = np.random.default_rng(4)
    h, w = 240, 320
    m1 = blob_mask(h, w, rng, 90, 80, 40)
    m2 = blob_mask(h, w, rng, 230, 150, 30)
    img = paint_cloud(sky(h, w, rng), m1 | m2, rng)
    return img, m1, m2


def test_finds_textured_blobs_on_sky_gradient(cloudy) -> None:
    img, m1, m2 = cloudy
    out = ClassicalSegmenter()(img)
    assert iou(out.cloud_mask, m1 | m2) > 0.9
    assert len(out) == 2  # two components, two instances
    ious = sorted(max(iou(p, g) for p in out.masks) for g in (m1, m2))
    assert ious[0] > 0.85
    assert np.all((out.scores > 0.5) & (out.scores <= 1.0))
    assert out.masks.shape == (2, *img.shape[:2]) and out.boxes.shape == (2, 4)
    x1, _, _, y2 = out.boxes[np.argmax([iou(p, m1) for p in out.masks])]
    ys, xs = np.nonzero(m1)
    assert abs(x1 - xs.min()) <= 3 and abs(y2 - ys.max() - 1) <= 3


def test_rejects_plain_sky() -> None:
    rng = np.random.default_rng(1)
    for h, w in ((240, 320), (96, 128)):
        out = ClassicalSegmenter()(sky(h, w, rng))
        assert len(out) == 0 and not out.cloud_mask.any()


def test_rejects_bright_ground_like_detail(cloudy) -> None:
    """A bright achromatic patch full of fine detail (rooftops, snow and rock) is not cloud."""
    img, m1, _ = cloudy
    rng = np.random.default_rng(9)
    img = img.copy()
    ground = np.clip(rng.normal(180, 60, (60, 320)), 0, 255).astype(np.uint8)
    img[180:, :, :] = ground[..., None]
    out = ClassicalSegmenter()(img)
    assert not out.cloud_mask[190:, :].any()
    no_detail_cue = ClassicalSegmenter(ClassicalConfig(max_detail=1.0))(img)
    assert no_detail_cue.cloud_mask[190:, :].mean() > 0.5  # it is the detail cue that rejects it
    assert iou(out.cloud_mask, m1) > 0.85  # the first cloud (above the ground) is still found


def test_grayscale(cloudy) -> None:
    img, m1, m2 = cloudy
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    for image in (gray, gray[..., None], cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)):
        out = ClassicalSegmenter()(image)
        assert iou(out.cloud_mask, m1 | m2) > 0.85
    rng = np.random.default_rng(2)
    plain = cv2.cvtColor(sky(240, 320, rng), cv2.COLOR_BGR2GRAY)
    assert len(ClassicalSegmenter()(plain)) == 0


def test_gray_stored_as_bgr_has_no_colour_cue() -> None:
    g = np.full((20, 30), 100, np.uint8)
    c, b = cloudiness_map(cv2.cvtColor(g, cv2.COLOR_GRAY2BGR))
    assert np.allclose(c, 100 / 255) and np.allclose(b, c)


def test_toy_samples(tmp_path) -> None:
    rng = np.random.default_rng(0)
    seg = ClassicalSegmenter()
    for channels in (3, 1):
        img, _, masks = make_toy_sample(rng, (160, 120), channels)
        out = seg(img)
        assert iou(out.cloud_mask, masks.any(0)) > 0.9
        assert len(out) == len(masks)


def test_large_image_is_downscaled_and_mapped_back(cloudy) -> None:
    img, m1, m2 = cloudy
    big = cv2.resize(img, (1280, 960), interpolation=cv2.INTER_LINEAR)
    gt = cv2.resize((m1 | m2).astype(np.uint8), (1280, 960), interpolation=cv2.INTER_NEAREST) > 0
    out = ClassicalSegmenter(ClassicalConfig(max_side=512))(big)
    assert out.masks.shape[1:] == (960, 1280)
    assert iou(out.cloud_mask, gt) > 0.85


def test_bad_input() -> None:
    with pytest.raises(ShapeError):
        ClassicalSegmenter()(np.zeros((4, 5, 2), np.uint8))
    with pytest.raises(ConfigError):
        ClassicalConfig(min_cloudiness=1.5)
