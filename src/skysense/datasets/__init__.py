"""Cloud segmentation datasets: layouts, loaders, checks, conversion, split and augmentation.

``import skysense.datasets`` stays light (numpy, OpenCV, PyYAML): ``build_augmenter`` and
``Augmenter`` live in ``skysense.datasets.augment``, which imports albumentations (and
through it torch), and are loaded on first use.
"""

from typing import Any

from skysense.core.problems import Problem
from skysense.datasets.augment_config import (
    ALLOWED_TRANSFORMS,
    AugmentConfig,
    TransformSpec,
    load_augment_config,
)
from skysense.datasets.check import CheckReport, check_dataset, first_problems, inspect_dataset
from skysense.datasets.clips import check_clip
from skysense.datasets.convert import convert_dataset
from skysense.datasets.dsyaml import DatasetYaml, parse_dataset_yaml, read_dataset_yaml
from skysense.datasets.labels import LabelError, LabelInstance, parse_labels, scan_labels
from skysense.datasets.layout import resolve_layout, split_indices
from skysense.datasets.loader import SegmentationDataset, load_sample, mask_values, open_dataset
from skysense.datasets.metadata import Metadata, parse_metadata, read_metadata
from skysense.datasets.polygons import (
    denormalize_polygon,
    mask_to_instances,
    mask_to_polygons,
    normalize_polygon,
    polygon_to_mask,
    polygons_to_mask,
)
from skysense.datasets.sample import Sample
from skysense.datasets.split import group_split_indices, split_dataset
from skysense.datasets.toy import make_toy_dataset, make_toy_sample
from skysense.datasets.writers import label_lines, write_dataset_yaml, write_image, write_sample
from skysense.formats.images import read_image, read_mask, read_mask_values

_LAZY = {"Augmenter": "skysense.datasets.augment", "build_augmenter": "skysense.datasets.augment",
         "augment_dataset": "skysense.datasets.augment"}


def __getattr__(name: str) -> Any:
    """Load the albumentations-backed names on first use (see the module docstring)."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'skysense.datasets' has no attribute {name!r}")


__all__ = [
    "ALLOWED_TRANSFORMS",
    "AugmentConfig",
    "Augmenter",
    "CheckReport",
    "DatasetYaml",
    "LabelError",
    "LabelInstance",
    "Metadata",
    "Problem",
    "Sample",
    "SegmentationDataset",
    "TransformSpec",
    "augment_dataset",
    "build_augmenter",
    "check_clip",
    "check_dataset",
    "convert_dataset",
    "denormalize_polygon",
    "first_problems",
    "group_split_indices",
    "inspect_dataset",
    "label_lines",
    "load_augment_config",
    "load_sample",
    "make_toy_dataset",
    "make_toy_sample",
    "mask_to_instances",
    "mask_to_polygons",
    "mask_values",
    "normalize_polygon",
    "open_dataset",
    "parse_dataset_yaml",
    "parse_labels",
    "parse_metadata",
    "polygon_to_mask",
    "polygons_to_mask",
    "read_dataset_yaml",
    "read_image",
    "read_mask",
    "read_mask_values",
    "read_metadata",
    "resolve_layout",
    "scan_labels",
    "split_dataset",
    "split_indices",
    "write_dataset_yaml",
    "write_image",
    "write_sample",
]
