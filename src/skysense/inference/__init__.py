"""The torch-free runtime: segmenters, and the per-frame cloud position estimation pipeline."""

from skysense.inference.result import Segmentation

__all__ = ["Segmentation"]
