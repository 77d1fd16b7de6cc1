"""Cloud segmentation datasets: layouts, loaders, checks, conversion, split and augmentation."""

from skysense.datasets.polygons import (
    denormalize_polygon,
    mask_to_polygons,
    normalize_polygon,
    polygon_to_mask,
    polygons_to_mask,
)
from skysense.datasets.sample import Sample
from skysense.datasets.toy import make_toy_dataset, make_toy_sample
from skysense.datasets.writers import label_lines, write_dataset_yaml, write_image, write_sample

__all__ = [
    "Sample",
    "denormalize_polygon",
    "label_lines",
    "make_toy_dataset",
    "make_toy_sample",
    "mask_to_polygons",
    "normalize_polygon",
    "polygon_to_mask",
    "polygons_to_mask",
    "write_dataset_yaml",
    "write_image",
    "write_sample",
]
