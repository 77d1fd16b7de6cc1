"""DESIGN.md's formats as code: clips, images, the model contract and the run folder."""

from skysense.formats.clip import (
    CLIP_FORMAT,
    META_COLUMNS,
    Clip,
    ClipInfo,
    TruthCloud,
    clip_yaml_dict,
    inspect_clip,
    meta_csv_text,
    parse_clip_yaml,
    parse_truth,
    read_clip,
    read_meta_csv,
    write_clip_header,
    write_text_atomic,
)
from skysense.formats.images import probe_image, read_image, read_mask, read_mask_values
from skysense.formats.segmentation import Segmentation

__all__ = [
    "CLIP_FORMAT",
    "META_COLUMNS",
    "Clip",
    "ClipInfo",
    "Segmentation",
    "TruthCloud",
    "clip_yaml_dict",
    "inspect_clip",
    "meta_csv_text",
    "parse_clip_yaml",
    "parse_truth",
    "probe_image",
    "read_clip",
    "read_image",
    "read_mask",
    "read_mask_values",
    "read_meta_csv",
    "write_clip_header",
    "write_text_atomic",
]
