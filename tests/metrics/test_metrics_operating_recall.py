"""Recall of large clouds at the operating threshold: hand-made masks, hand-counted answers."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from skysense.metrics.recall import OperatingRecall, matched_ground_truth, miss_kinds


def _box(h: int, w: int, y0: int, y1: int, x0: int, x1: int) -> np.ndarray:
    m = np.zeros((h, w), bool)
    m[y0:y1, x0:x1] = True
    return m


def test_greedy_matching_claims_each_ground_truth_once() -> None:
    iou = np.array([[0.9, 0.6], [0.8, 0.2], [0.1, 0.55]])
    # row 0 takes gt 0; row 1 finds only gt 0 (claimed) and 0.2 < 0.5; row 2 takes gt 1
    assert matched_ground_truth(iou, 0.5).tolist() == [True, True]
    assert matched_ground_truth(iou[:2], 0.5).tolist() == [True, False]
    assert matched_ground_truth(np.zeros((0, 3)), 0.5).tolist() == [False] * 3


def test_counts_only_large_clouds_found_above_the_threshold() -> None:
    h, w = 100, 100
    big_a = _box(h, w, 0, 40, 0, 40)        # 1600 px
    big_b = _box(h, w, 50, 90, 50, 90)      # 1600 px
    small = _box(h, w, 0, 10, 60, 70)       # 100 px: not counted
    gt = SimpleNamespace(masks=np.stack([big_a, big_b, small]))
    # a exact at 0.9; b exact but at 0.2 (under conf); the small one found at 0.9
    pred = SimpleNamespace(masks=np.stack([big_a, big_b, small]), scores=np.array([0.9, 0.2, 0.9]))
    r = OperatingRecall(conf=0.3)
    r.process(gt, pred)
    assert (r.found, r.total) == (1, 2)
    # a second image: b covered only by a half-size mask (IoU 0.5 exactly counts)
    half = _box(h, w, 50, 70, 50, 90)
    r.process(SimpleNamespace(masks=big_b[None]), SimpleNamespace(masks=half[None],
                                                                   scores=np.array([0.5])))
    out = r.evaluate()
    assert (out["found"], out["instances"]) == (2, 3) and abs(out["recall"] - 2 / 3) < 1e-12
    lower = OperatingRecall(conf=0.1)
    lower.process(gt, pred)
    assert lower.evaluate()["recall"] == 1.0


def test_no_large_clouds_gives_nan_not_a_perfect_score() -> None:
    r = OperatingRecall(conf=0.25)
    r.process(SimpleNamespace(masks=np.zeros((0, 8, 8), bool)),
              SimpleNamespace(masks=np.zeros((0, 8, 8), bool), scores=np.zeros(0)))
    assert np.isnan(r.evaluate()["recall"]) and r.evaluate()["instances"] == 0


def test_miss_kinds_name_each_way_a_large_cloud_is_missed() -> None:
    h, w = 100, 200
    split_gt = _box(h, w, 0, 40, 0, 40)          # 1600 px: two halves of 800 px each
    merged_gt = _box(h, w, 50, 90, 0, 40)        # 1600 px, inside one 40x100 = 4000 px mask
    missed_gt = _box(h, w, 0, 40, 60, 100)       # 1600 px, no detection near it
    partial_gt = _box(h, w, 0, 40, 120, 160)     # 1600 px, a 20x20 = 400 px detection: IoU 0.25
    low_gt = _box(h, w, 50, 90, 120, 160)        # exact, but scored under conf
    small_gt = _box(h, w, 95, 100, 190, 200)     # 50 px
    gt = np.stack([split_gt, merged_gt, missed_gt, partial_gt, low_gt, small_gt])
    pred = np.stack([_box(h, w, 0, 40, 0, 20), _box(h, w, 0, 40, 20, 40),
                     _box(h, w, 50, 90, 0, 100), _box(h, w, 0, 20, 120, 140), low_gt])
    scores = np.array([0.9, 0.8, 0.9, 0.9, 0.1])
    kinds = miss_kinds(pred, scores, gt, conf=0.3)
    # halves: IoU 0.5 each alone would be found; at 0.6 neither is, their union (IoU 1) is
    assert miss_kinds(pred, scores, gt, conf=0.3, iou=0.6) == [
        "split", "merged", "missed", "partial", "missed", "small"]
    assert kinds == ["found", "merged", "missed", "partial", "missed", "small"]
    # the low-scored exact detection finds its cloud once conf allows it
    assert miss_kinds(pred, scores, gt, conf=0.05)[4] == "found"
    # nothing above conf: every large cloud is missed, the small one stays small
    assert miss_kinds(pred, scores, gt, conf=0.95) == ["missed"] * 5 + ["small"]
    assert miss_kinds(np.zeros((0, h, w), bool), np.zeros(0), gt[:1], conf=0.3) == ["missed"]


def test_miss_kinds_agree_with_operating_recall_and_name_a_taken_match() -> None:
    h, w = 60, 60
    a, b = _box(h, w, 0, 40, 0, 40), _box(h, w, 10, 50, 10, 50)  # 900 px overlap, union 2300
    # one detection equal to a: IoU 1 with a, 900/2300 = 0.39 with b; at iou 0.35 it could
    # match either, the greedy matching gives it to a and b is "taken"
    pred, scores = a[None], np.array([0.9])
    assert miss_kinds(pred, scores, np.stack([a, b]), conf=0.5, iou=0.35) == ["found", "taken"]
    r = OperatingRecall(conf=0.5, iou=0.35)
    r.process(SimpleNamespace(masks=np.stack([a, b])), SimpleNamespace(masks=pred, scores=scores))
    assert (r.found, r.total) == (1, 2)
