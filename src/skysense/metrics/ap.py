"""Average precision and the precision / recall Ultralytics reports, from per-detection TP flags.

The input is what the matcher produces: for every detection of the dataset a row of TP flags
at the ten IoU thresholds, its confidence and class, plus the class of every ground-truth
instance. Two AP integrations are offered, because the two references disagree slightly:

* ``"ultralytics"`` (the default, what the paper's table 4 and ``yolo val`` report): sentinels
  (recall 0, precision 1) in front and (last recall, 0), (1, 0) behind, the precision envelope
  (monotone non-increasing from the right), linear interpolation at the 101 recall points
  0, 0.01, ..., 1 and the trapezoid rule over them (``reference/yolov8-seg-format.md`` 5.3;
  ultralytics 8.4.190 ``utils/metrics.py: compute_ap``).
* ``"coco"`` (pycocotools ``COCOeval.accumulate``): the envelope sampled as a step function, the
  precision of the first PR point whose recall is >= r for each of the 101 recall points r
  (0 beyond the largest recall), and their plain mean.

They differ by the linear interpolation between PR points (at most half a recall step,
1 / (2 n_gt), per precision drop) and by the trapezoid's half-weighted end points; with a few
dozen instances per class they agree to about 0.01, and ``tests/metrics`` checks both: ``coco``
against pycocotools to 1e-6, ``ultralytics`` against pycocotools to 0.01 and against
ultralytics itself where it is installed. Written here because neither library exposes a
numpy-only function for it (pycocotools works on its own annotation dicts, ultralytics is AGPL
and imports torch).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The ten IoU thresholds 0.50:0.05:0.95 (COCO and Ultralytics).
IOU_THRESHOLDS = np.linspace(0.5, 0.95, 10)
#: The 101 recall points both integrations sample.
RECALL_POINTS = np.linspace(0.0, 1.0, 101)
#: Confidence grid of the precision/recall/F1-confidence curves (Ultralytics: 1000 points).
CURVE_POINTS = np.linspace(0.0, 1.0, 1000)

AP_METHODS = ("ultralytics", "coco")

_trapezoid = getattr(np, "trapezoid", None) or np.trapz  # noqa: NPY201 (numpy < 2 has only trapz)


def _envelope(precision: np.ndarray) -> np.ndarray:
    """Precision made monotone non-increasing in recall: each value is the max to its right."""
    return np.maximum.accumulate(precision[::-1])[::-1]


def ap_ultralytics(recall: np.ndarray, precision: np.ndarray
                   ) -> tuple[float, np.ndarray, np.ndarray]:
    """AP as Ultralytics integrates it (101-point linear interpolation, trapezoid rule).

    Args:
        recall: (K,) cumulative recall of one class's detections in descending confidence.
        precision: (K,) cumulative precision at the same points.

    Returns:
        The AP, and the padded recall and precision envelope (for PR curves).
    """
    last = recall[-1] if len(recall) else 1.0
    # The curve falls to 0 right after the last recall reached, so unreached recall earns nothing.
    mrec = np.concatenate(([0.0], recall, [last, 1.0]))
    mpre = _envelope(np.concatenate(([1.0], precision, [0.0, 0.0])))
    values = np.interp(RECALL_POINTS, mrec, mpre)
    return float(_trapezoid(values, RECALL_POINTS)), mrec, mpre


def ap_coco(recall: np.ndarray, precision: np.ndarray) -> float:
    """AP as pycocotools' ``COCOeval.accumulate`` computes it (101 step samples, their mean).

    Args:
        recall: (K,) cumulative recall, non-decreasing.
        precision: (K,) cumulative precision at the same points.
    """
    if len(recall) == 0:
        return 0.0
    env = _envelope(np.asarray(precision, float))
    idx = np.searchsorted(recall, RECALL_POINTS, side="left")
    values = np.where(idx < len(env), env[np.minimum(idx, len(env) - 1)], 0.0)
    return float(values.mean())


def smooth_box(y: np.ndarray, fraction: float = 0.1) -> np.ndarray:
    """Box-filter smoothing with edge padding, the filter Ultralytics applies to the mean F1 curve.

    The filter has ``round(len * fraction * 2) // 2 + 1`` taps (odd), 101 for 1000 points.
    """
    taps = round(len(y) * fraction * 2) // 2 + 1
    pad = taps // 2
    padded = np.concatenate((np.full(pad, y[0]), y, np.full(pad, y[-1])))
    return np.convolve(padded, np.ones(taps) / taps, mode="valid")


@dataclass(frozen=True)
class APResult:
    """Per-class AP and the max-F1 operating point, as ``yolo val`` reports them.

    Attributes:
        classes: (C,) ids of the classes that have ground truth (only these are scored).
        n_targets: (C,) ground-truth instances per class.
        n_predictions: (C,) detections per class.
        ap: (C, T) AP per class and IoU threshold, Ultralytics integration.
        ap_coco: (C, T) the same with the pycocotools integration.
        precision, recall, f1: (C,) at the confidence where the smoothed class-mean F1 peaks
            (IoU 0.5 matches).
        conf_at_max_f1: that confidence.
        curve_x: (1000,) the grid of the curves below (confidence, or recall for ``pr_curve``).
        p_curve, r_curve, f1_curve: (C, 1000) precision, recall and F1 against confidence.
        pr_curve: (C, 1000) precision envelope against recall at IoU 0.5 (the PR plot).
    """

    classes: np.ndarray
    n_targets: np.ndarray
    n_predictions: np.ndarray
    ap: np.ndarray
    ap_coco: np.ndarray
    precision: np.ndarray
    recall: np.ndarray
    f1: np.ndarray
    conf_at_max_f1: float
    curve_x: np.ndarray
    p_curve: np.ndarray
    r_curve: np.ndarray
    f1_curve: np.ndarray
    pr_curve: np.ndarray

    @staticmethod
    def _mean(a: np.ndarray) -> float:
        return float(a.mean()) if a.size else 0.0

    @property
    def mp(self) -> float:
        """Class-mean precision at max F1 (0 without ground truth)."""
        return self._mean(self.precision)

    @property
    def mr(self) -> float:
        """Class-mean recall at max F1."""
        return self._mean(self.recall)

    @property
    def mf1(self) -> float:
        """Class-mean F1 at max F1."""
        return self._mean(self.f1)

    def map50(self, method: str = "ultralytics") -> float:
        """Class-mean AP at IoU 0.5."""
        return self._mean(self._ap(method)[:, 0]) if len(self.classes) else 0.0

    def map50_95(self, method: str = "ultralytics") -> float:
        """Mean AP over classes and the ten IoU thresholds."""
        return self._mean(self._ap(method))

    def map75(self, method: str = "ultralytics") -> float:
        """Class-mean AP at IoU 0.75 (threshold index 5)."""
        return self._mean(self._ap(method)[:, 5]) if len(self.classes) else 0.0

    def _ap(self, method: str) -> np.ndarray:
        if method not in AP_METHODS:
            raise ValueError(f"unknown AP method {method!r}; choose one of {AP_METHODS}")
        return self.ap if method == "ultralytics" else self.ap_coco


def ap_per_class(tp: np.ndarray, conf: np.ndarray, pred_cls: np.ndarray, target_cls: np.ndarray,
                 eps: float = 1e-16) -> APResult:
    """AP per class at every IoU threshold, and precision / recall at the maximum-F1 confidence.

    Follows the definitions of ``reference/yolov8-seg-format.md`` 5.3: detections sorted by
    confidence (stable, as pycocotools), cumulative TP / FP per class, recall = TP / n_gt,
    precision = TP / (TP + FP); classes without ground truth are ignored, classes with ground
    truth but no detection score AP 0 (and P = R = 0).

    Args:
        tp: (D, T) bool, detection d is a true positive at IoU threshold t.
        conf: (D,) detection confidences.
        pred_cls: (D,) detection classes.
        target_cls: (G,) classes of all ground-truth instances.
        eps: guards the recall division like Ultralytics (n_gt + eps).
    """
    tp = np.asarray(tp, bool)
    tp = tp[:, None] if tp.ndim == 1 else tp
    n_thr = tp.shape[1]
    order = np.argsort(-np.asarray(conf, float), kind="mergesort")
    tp, conf, pred_cls = tp[order], np.asarray(conf, float)[order], np.asarray(pred_cls)[order]
    classes, n_targets = np.unique(np.asarray(target_cls, int), return_counts=True)
    nc, x = len(classes), CURVE_POINTS
    ap, ap_c = np.zeros((nc, n_thr)), np.zeros((nc, n_thr))
    p_curve, r_curve, pr_curve = (np.zeros((nc, len(x))) for _ in range(3))
    n_pred = np.zeros(nc, int)
    for ci, c in enumerate(classes):
        sel = pred_cls == c
        n_pred[ci] = int(sel.sum())
        if n_pred[ci] == 0:
            continue
        tpc = tp[sel].cumsum(0)
        fpc = (~tp[sel]).cumsum(0)
        recall = tpc / (n_targets[ci] + eps)
        precision = tpc / (tpc + fpc)
        # Curves against confidence: the value after the last detection at or above x
        # (confidences decrease along the arrays, hence the negated axes for np.interp).
        r_curve[ci] = np.interp(-x, -conf[sel], recall[:, 0], left=0)
        p_curve[ci] = np.interp(-x, -conf[sel], precision[:, 0], left=1)
        for j in range(n_thr):
            ap[ci, j], mrec, mpre = ap_ultralytics(recall[:, j], precision[:, j])
            ap_c[ci, j] = ap_coco(recall[:, j], precision[:, j])
            if j == 0:
                pr_curve[ci] = np.interp(x, mrec, mpre)
    f1_curve = 2 * p_curve * r_curve / (p_curve + r_curve + eps)
    i = int(smooth_box(f1_curve.mean(0), 0.1).argmax()) if nc else 0
    return APResult(
        classes=classes, n_targets=n_targets, n_predictions=n_pred, ap=ap, ap_coco=ap_c,
        precision=p_curve[:, i], recall=r_curve[:, i], f1=f1_curve[:, i],
        conf_at_max_f1=float(x[i]), curve_x=x, p_curve=p_curve, r_curve=r_curve,
        f1_curve=f1_curve, pr_curve=pr_curve,
    )
