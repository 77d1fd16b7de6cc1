"""Our Ultralytics-definition metrics against ultralytics' own functions (where it is installed).

ultralytics is a dev-only dependency (AGPL, imports torch): the runtime never imports it; this
test only calls its numpy metric functions and its matcher on the same inputs as ours.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from skysense.metrics import IOU_THRESHOLDS, ap_per_class, match_predictions

ul_metrics = pytest.importorskip("ultralytics.utils.metrics")
torch = pytest.importorskip("torch")


def _random_flags(rng: np.random.Generator, n: int = 400, nc: int = 3):
    conf = rng.uniform(0.001, 1.0, n)
    quality = np.clip(conf + rng.normal(0, 0.3, n), 0, 1)
    tp = quality[:, None] > np.linspace(0.3, 0.9, 10)[None, :]  # harder thresholds, fewer TPs
    pred_cls = rng.integers(0, nc, n)
    target_cls = rng.integers(0, nc + 1, 300)  # class nc has ground truth and no detection
    return tp, conf, pred_cls, target_cls


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ap_per_class_matches_ultralytics(seed: int) -> None:
    tp, conf, pred_cls, target_cls = _random_flags(np.random.default_rng(seed))
    ours = ap_per_class(tp, conf, pred_cls, target_cls)
    ref = ul_metrics.ap_per_class(tp, conf, pred_cls, target_cls)
    _, _, p, r, f1, ap, classes = ref[:7]
    np.testing.assert_array_equal(ours.classes, classes)
    np.testing.assert_allclose(ours.ap, ap, atol=1e-12)
    np.testing.assert_allclose(ours.precision, p, atol=1e-12)
    np.testing.assert_allclose(ours.recall, r, atol=1e-12)
    np.testing.assert_allclose(ours.f1, f1, atol=1e-12)
    scored = len(classes) - 1  # the last class has no detection
    np.testing.assert_allclose(ours.pr_curve[:scored], ref[11][:scored], atol=1e-12)
    assert ours.map50() == pytest.approx(ap[:, 0].mean()) and ours.ap[-1].max() == 0.0


def test_matching_matches_ultralytics() -> None:
    from ultralytics.engine.validator import BaseValidator

    rng = np.random.default_rng(3)
    for _ in range(20):
        n, m = int(rng.integers(1, 15)), int(rng.integers(1, 10))
        iou = rng.uniform(0, 1, (n, m)) ** 0.5
        pc, gc = rng.integers(0, 2, n), rng.integers(0, 2, m)
        ours = match_predictions(iou, pc, gc, IOU_THRESHOLDS)
        host = SimpleNamespace(iouv=torch.linspace(0.5, 0.95, 10))
        ref = BaseValidator.match_predictions(host, torch.from_numpy(pc), torch.from_numpy(gc),
                                              torch.from_numpy(iou.T.copy()))
        np.testing.assert_array_equal(ours, ref.numpy())
