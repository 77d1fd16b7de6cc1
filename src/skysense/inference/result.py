"""Kept for imports written before ``Segmentation`` moved to :mod:`skysense.formats.segmentation`
(the pipeline and mask-memory work in progress import it from here)."""

from skysense.formats.segmentation import Segmentation

__all__ = ["Segmentation"]
