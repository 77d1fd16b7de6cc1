"""The torch-free runtime: segmenters, and the per-frame cloud position estimation pipeline."""

from skysense.formats.segmentation import Segmentation
from skysense.inference.config import PipelineConfig, load_pipeline_config
from skysense.inference.critical import critical_distance
from skysense.inference.pipeline import Pipeline, Update
from skysense.inference.segmenter import Segmenter

__all__ = ["Pipeline", "PipelineConfig", "Segmentation", "Segmenter", "Update", "critical_distance",
           "load_pipeline_config"]
