"""The torch-free runtime: segmenters, and the per-frame cloud position estimation pipeline."""

from skysense.inference.result import Segmentation
from skysense.inference.segmenter import Segmenter

__all__ = ["Segmentation", "Segmenter"]
