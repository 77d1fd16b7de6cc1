"""Metrics: segmentation (instance masks and boxes as ``yolo val`` reports them, and pixels).

numpy and pycocotools only: never torch (the runtime installs without it).
"""

from skysense.metrics.ap import IOU_THRESHOLDS, APResult, ap_coco, ap_per_class, ap_ultralytics
from skysense.metrics.by_size import AREA_RANGES, SizeBreakdown, format_sizes
from skysense.metrics.estimation import (
    OUTLIER_BINS,
    cells_vs_truth,
    estimation_summary,
    nearest_centre_distance,
    outlier_bins,
)
from skysense.metrics.matching import box_iou, mask_iou, masks_to_boxes, match_predictions
from skysense.metrics.segmentation import SegmentationEvaluator, pixel_counts, pixel_scores

__all__ = [
    "AREA_RANGES",
    "IOU_THRESHOLDS",
    "OUTLIER_BINS",
    "APResult",
    "SegmentationEvaluator",
    "SizeBreakdown",
    "ap_coco",
    "ap_per_class",
    "ap_ultralytics",
    "box_iou",
    "cells_vs_truth",
    "estimation_summary",
    "format_sizes",
    "mask_iou",
    "masks_to_boxes",
    "match_predictions",
    "nearest_centre_distance",
    "outlier_bins",
    "pixel_counts",
    "pixel_scores",
]
