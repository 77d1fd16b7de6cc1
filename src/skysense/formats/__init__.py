"""DESIGN.md's formats as code: clips now; the model contract and run folder as they land."""

from skysense.formats.clip import (
    CLIP_FORMAT,
    META_COLUMNS,
    Clip,
    ClipInfo,
    TruthCloud,
    check_meta_times,
    clip_yaml_dict,
    meta_csv_text,
    parse_clip_yaml,
    parse_truth,
    read_clip,
    read_meta_csv,
    write_clip_header,
    write_text_atomic,
)

__all__ = [
    "CLIP_FORMAT",
    "META_COLUMNS",
    "Clip",
    "ClipInfo",
    "TruthCloud",
    "check_meta_times",
    "clip_yaml_dict",
    "meta_csv_text",
    "parse_clip_yaml",
    "parse_truth",
    "read_clip",
    "read_meta_csv",
    "write_clip_header",
    "write_text_atomic",
]
