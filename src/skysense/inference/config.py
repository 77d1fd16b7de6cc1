"""The estimation pipeline's configuration: one frozen dataclass per stage, loaded strictly.

``configs/pipeline/paper.yaml`` holds the paper's parameters and behaviour (Dudek & Stütz 2025,
section 2.3 and table 5); ``configs/pipeline/default.yaml`` turns on the improvements of
DESIGN.md "The estimation pipeline" that the benchmark found to help and what a real flight
needs (the wind estimate, the adjustment with INS priors, the range median, the terrain test).
Every improvement has its own switch, and the dataclass defaults are the paper's setting.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from skysense.core.checks import Ge, Gt, Interval, Len, OneOf, checked
from skysense.core.config import load_config
from skysense.core.errors import ConfigError
from skysense.core.paths import config_path, known_configs
from skysense.inference.wind_filter import WindEstimateConfig

#: the frame versions and detectors the feature ensemble knows
IMAGES = ("raw", "clahe", "blur")
DETECTORS = ("shi_tomasi", "orb")
_Image = Annotated[str, OneOf(*IMAGES)]
_Detector = Annotated[str, OneOf(*DETECTORS)]
#: a wind component, m/s (as a scenario's ``wind_ned_ms``)
_WindMs = Annotated[float, Interval(ge=-100, le=100)]


@dataclass(frozen=True)
@checked("sampling")
class SamplingConfig:
    """When a frame becomes a sample frame: after ``baseline_m`` of camera travel (paper 2.3.3)."""

    baseline_m: Annotated[float, Gt(0)] = 200.0


@dataclass(frozen=True)
@checked("features")
class FeaturesConfig:
    """The detector ensemble: Shi–Tomasi and ORB on the raw, CLAHE and blurred frame (2.3.3)."""

    images: Annotated[tuple[_Image, ...], Len(1)] = IMAGES
    detectors: Annotated[tuple[_Detector, ...], Len(1)] = DETECTORS
    shi_tomasi_max_corners: Annotated[int, Interval(ge=1, le=100_000)] = 400
    shi_tomasi_quality: Annotated[float, Interval(gt=0, lt=1)] = 0.01
    shi_tomasi_min_distance_px: Annotated[float, Ge(0)] = 7.0
    shi_tomasi_block_size: Annotated[int, Interval(ge=1, le=99)] = 7
    orb_features: Annotated[int, Interval(ge=1, le=100_000)] = 400
    orb_fast_threshold: Annotated[int, Interval(ge=0, le=255)] = 10
    clahe_clip: Annotated[float, Interval(gt=0, le=1000)] = 2.0
    clahe_tile: Annotated[int, Interval(ge=1, le=256)] = 8
    blur_ksize: Annotated[int, Interval(ge=1, le=99)] = 5
    mask_erode_px: Annotated[int, Interval(ge=0, le=1000)] = 0
    max_per_frame: Annotated[int, Interval(ge=1, le=1_000_000)] = 2000

    def __post_init__(self) -> None:
        if self.blur_ksize % 2 == 0:  # OpenCV's Gaussian kernels have a centre pixel
            raise ConfigError(f"features.blur_ksize must be odd, got {self.blur_ksize}")


@dataclass(frozen=True)
@checked("tracking")
class TrackingConfig:
    """Parallel feature tracks followed by pyramidal Lucas–Kanade between sample frames."""

    max_tracks: Annotated[int, Interval(ge=1, le=100_000)] = 10
    max_frames_per_track: Annotated[int, Interval(ge=2, le=10_000)] = 10
    lk_window_px: Annotated[int, Interval(ge=3, le=511)] = 21
    lk_levels: Annotated[int, Interval(ge=0, le=10)] = 4
    lk_iterations: Annotated[int, Interval(ge=1, le=1000)] = 30
    forward_backward_px: Annotated[float, Ge(0)] = (
        0.0  #: > 0 drops features whose back-tracked position misses by more
    )


@dataclass(frozen=True)
@checked("filters")
class FiltersConfig:
    """2D filters in the image plane (2.3.4): contour filter and homography RANSAC."""

    contour: bool = True
    ransac: bool = True
    ransac_px: Annotated[float, Gt(0)] = 10.0
    #: > 0 merges features of different tracks that lie within this many pixels (DESIGN.md extra).
    merge_duplicates_px: Annotated[float, Ge(0)] = 0.0
    #: > 0: where a cloud of the previous sample frame lost area in the new mask, the contour
    #: filter also keeps its warped previous mask, for at most this many frames in a row
    #: (``mask_memory``; a segmenter's mask that flickers no longer empties the tracks).
    mask_hold_frames: Annotated[int, Interval(ge=0, le=254)] = 0
    #: the share of a previous cloud region's area that must be missing to carry it.
    mask_hold_min_loss: Annotated[float, Interval(gt=0, le=1)] = 0.3
    #: > 0 grows every cloud mask by this many pixels before features are found and filtered
    #: (a segmenter's mask that misses the rim, where the corners are).
    mask_dilate_px: Annotated[int, Interval(ge=0, le=1000)] = 0


@dataclass(frozen=True)
@checked("triangulation")
class TriangulationConfig:
    """N-view triangulation per track (2.3.5) and the pose reference it uses."""

    #: False: poses relative to the first sample frame, as the paper; True: absolute poses.
    absolute_poses: bool = False
    refine: bool = True
    refine_iterations: Annotated[int, Interval(ge=0, le=100)] = 3
    #: > 0 holds back points whose rays meet at a smaller angle (clouds near the focus of
    #: expansion triangulate badly, paper section 4.2).
    min_angle_deg: Annotated[float, Interval(ge=0, lt=180)] = 0.0
    #: > 0: the speed (m/s) at which cloud surface features may slide over the cloud (its
    #: evolution); points whose views' baseline grew across their ray so slowly that such a
    #: slide would cost more than ``max_drift_range_error`` of their range are held back
    #: (``triangulation.cross_speeds``). 0: off.
    surface_drift_ms: Annotated[float, Ge(0)] = 0.0
    max_drift_range_error: Annotated[float, Interval(gt=0, le=1)] = 0.1
    #: not None: points whose range the wind estimate's uncertainty across the flight path
    #: (the filter's sigma) would move by more than this share are held back, as the drift
    #: gate holds them (``triangulation.range_error_held``). None: off.
    max_wind_range_error: Annotated[float, Interval(gt=0, le=1)] | None = None
    #: not None: points whose measured slide (the part of their track across the epipolar line
    #: that stays in the residuals, ``triangulation.slide_range_errors``) would, along the
    #: line, move their range by more than this share are held back. None: off.
    max_slide_range_error: Annotated[float, Interval(gt=0, le=10)] | None = None
    #: > 0: each point takes the median range of its image neighbours within this radius
    #: (``inference/range_smoothing.py``: an evolving cloud surface biases each track's range
    #: by its own slide); 0 keeps every point where its track put it (the paper).
    range_median_px: Annotated[float, Ge(0)] = 0.0
    range_median_min_points: Annotated[int, Interval(ge=1, le=100_000)] = 5
    range_median_gate: Annotated[float, Interval(gt=0, le=1)] = 0.3


@dataclass(frozen=True)
@checked("plausibility")
class PlausibilityConfig:
    """Checks on triangulated points (2.3.6)."""

    max_reprojection_px: Annotated[float, Gt(0)] = 10.0
    max_range_m: Annotated[float, Gt(0)] = 20000.0
    #: not None: where the clip gives the ground's height (clip.yaml ``terrain_alt_m``), points
    #: lower than this many metres above it are dropped: a segmenter's false positive on snow,
    #: glare or a field is triangulated correctly, on the ground. None (or no terrain): off.
    min_height_above_terrain_m: Annotated[float, Interval(ge=0, lt=10_000)] | None = None


@dataclass(frozen=True)
@checked("cluster")
class ClusterConfig:
    """DBSCAN outlier removal (2.3.7); the paper gives no parameters, these fit 300 m cells."""

    enabled: bool = True
    eps_m: Annotated[float, Gt(0)] = 300.0
    min_samples: Annotated[int, Interval(ge=1, le=100_000)] = 5


@dataclass(frozen=True)
@checked("grid")
class GridConfig:
    """The occupancy grids' update rule (2.3.8, equations 3–4) and their bounds."""

    cell_m: Annotated[float, Gt(0)] = 300.0
    full_evidence_points: Annotated[int, Interval(ge=1, le=1_000_000)] = 20
    gain: Annotated[float, Interval(gt=0, le=1)] = 0.25
    decay: Annotated[float, Interval(ge=0, le=1)] = 0.75
    occupied: Annotated[float, Interval(gt=0, lt=1)] = 0.5
    #: False: every cell without points decays (the paper); True: only cells the camera could see.
    decay_visible_only: bool = False
    #: True: the 2D grid marks free and occluded/outside-FOV cells (the paper's figure 3a colours).
    free_occluded_2d: bool = False
    #: cells below this probability are dropped, and cells farther than ``extent_m`` from the
    #: aircraft (horizontally) too: the grid's memory stays bounded over a long flight.
    min_p: Annotated[float, Interval(ge=0, lt=1)] = 1e-3
    #: the inverse sensor model (``inference.ray_spread``): a cloud surface assumed to slide
    #: up to this many m/s under its features gives each point a relative range sigma of
    #: ``range_spread_ms / cross_speed`` (at most ``range_spread_max_sigma``). 0: off, every
    #: point counts whole in its one cell (the paper).
    range_spread_ms: Annotated[float, Ge(0)] = 0.0
    range_spread_max_sigma: Annotated[float, Interval(gt=0, le=0.45)] = 0.3
    #: what the sigma does: "spread" each point's evidence along its ray as a Gaussian, or
    #: "weight" it, in its own cell, by the chance that its true range lies within the cell
    range_spread_mode: Annotated[str, OneOf("spread", "weight")] = "spread"
    extent_m: Annotated[float, Gt(0)] = 30000.0


@dataclass(frozen=True)
@checked("wind")
class WindConfig:
    """The wind at the clouds' level, removed from cloud motion before triangulation.

    ``ned_ms`` is a known (or guessed) wind, removed when ``remove`` is on. With
    ``estimate.enabled`` the wind is estimated from the tracks every sample frame
    (``wind_estimate``) and the estimate is always removed (that is what it is for);
    ``ned_ms`` is then only its prior, and only when ``remove`` is on (else calm air).
    """

    remove: bool = False
    ned_ms: tuple[_WindMs, _WindMs, _WindMs] = (0.0, 0.0, 0.0)
    estimate: WindEstimateConfig = field(default_factory=WindEstimateConfig)


@dataclass(frozen=True)
@checked("adjustment")
class AdjustmentConfig:
    """The sliding-window bundle adjustment (``adjustment``): the last ``window`` sample frames'
    poses and the tracks' points refined together, the INS poses as priors.

    The priors' 1-sigma come from clip.yaml's ``nav_accuracy`` unless set here.
    ``min_interval_s`` > 0 adjusts at most that often (short baselines at high speed leave
    too little time per sample frame); views not adjusted take the latest adjustment's
    correction of the newest view (INS errors are mostly bias and slow drift).
    """

    enabled: bool = False
    window: Annotated[int, Interval(ge=2, le=1000)] = 10
    loss_px: Annotated[float, Gt(0)] = 1.0
    max_points_per_track: Annotated[int, Interval(ge=1, le=10_000)] = 40
    max_iterations: Annotated[int, Interval(ge=1, le=10_000)] = 20
    estimate_time_offset: bool = False
    time_offset_sigma_s: Annotated[float, Gt(0)] = 0.1
    position_sigma_m: Annotated[float, Gt(0)] | None = None
    attitude_sigma_deg: Annotated[float, Gt(0)] | None = None
    min_interval_s: Annotated[float, Ge(0)] = 0.0


@dataclass(frozen=True)
@checked()
class PipelineConfig:
    """The whole estimation pipeline (DESIGN.md "The estimation pipeline")."""

    name: str = "paper"
    sampling: SamplingConfig = field(default_factory=SamplingConfig)
    features: FeaturesConfig = field(default_factory=FeaturesConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    filters: FiltersConfig = field(default_factory=FiltersConfig)
    triangulation: TriangulationConfig = field(default_factory=TriangulationConfig)
    plausibility: PlausibilityConfig = field(default_factory=PlausibilityConfig)
    cluster: ClusterConfig = field(default_factory=ClusterConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    wind: WindConfig = field(default_factory=WindConfig)
    adjustment: AdjustmentConfig = field(default_factory=AdjustmentConfig)


#: shipped config names that are gone -> the name that holds their settings now (issue 24:
#: the flight preset became the default, so nobody needs two presets).
RENAMED_CONFIGS = {"flight": "default"}


def resolve_config_path(path_or_name: str | Path) -> Path:
    """A config file path; a bare name such as ``paper`` or ``default`` means a shipped one.

    Raises:
        ConfigError: no such file or shipped name; a name in ``RENAMED_CONFIGS`` names its
            successor.
    """
    p = Path(path_or_name)
    if p.is_file():
        return p
    if p.parent == Path(".") and p.suffix in ("", ".yaml") and p.stem in RENAMED_CONFIGS:
        new = RENAMED_CONFIGS[p.stem]
        raise ConfigError(
            f"pipeline config '{p.stem}' is now '{new}', the default: leave --config out "
            f"or give --config {new}"
        )
    if p.suffix in ("", ".yaml") and p.parent == Path("."):
        try:
            return config_path(f"pipeline/{p.stem}.yaml")
        except ConfigError:
            pass
    known = ", ".join(known_configs("pipeline")) or "none found"
    raise ConfigError(f"pipeline configuration not found (give a YAML file or one of: {known})", p)


def load_pipeline_config(
    path_or_name: str | Path = "default", overrides: dict | None = None
) -> PipelineConfig:
    """Load a pipeline YAML (or a shipped one by name) into a PipelineConfig.

    Args:
        path_or_name: a YAML file, or ``"paper"`` / ``"default"``.
        overrides: dotted keys applied on top, e.g. ``{"sampling.baseline_m": 50}``.

    Raises:
        ConfigError: missing file, unknown key (with "did you mean"), wrong type or value.
    """
    hint = "or use the paper config: --config paper; shipped: {}".format(
        ", ".join(known_configs("pipeline"))
    )
    return load_config(
        resolve_config_path(path_or_name), PipelineConfig, overrides=overrides, empty_hint=hint
    )
