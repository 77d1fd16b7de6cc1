"""The estimation pipeline's configuration: one frozen dataclass per stage, loaded strictly.

``configs/pipeline/paper.yaml`` holds the paper's parameters and behaviour (Dudek & Stütz 2025,
section 2.3 and table 5); ``configs/pipeline/default.yaml`` turns on the improvements of
DESIGN.md "The estimation pipeline" that the benchmark found to help. Every improvement has its
own switch, and the dataclass defaults are the paper's setting, so an empty file is the paper.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from skysense.core.config import load_config
from skysense.core.errors import ConfigError
from skysense.core.paths import config_path, known_configs
from skysense.inference.wind_filter import WindEstimateConfig

#: where the shipped configurations live (the repository's ``configs/pipeline``).


@dataclass(frozen=True)
class SamplingConfig:
    """When a frame becomes a sample frame: after ``baseline_m`` of camera travel (paper 2.3.3)."""

    baseline_m: float = 200.0

    def __post_init__(self) -> None:
        if not self.baseline_m > 0:
            raise ConfigError(f"sampling.baseline_m must be > 0, got {self.baseline_m}")


@dataclass(frozen=True)
class FeaturesConfig:
    """The detector ensemble: Shi–Tomasi and ORB on the raw, CLAHE and blurred frame (2.3.3)."""

    images: tuple[str, ...] = ("raw", "clahe", "blur")
    detectors: tuple[str, ...] = ("shi_tomasi", "orb")
    shi_tomasi_max_corners: int = 400
    shi_tomasi_quality: float = 0.01
    shi_tomasi_min_distance_px: float = 7.0
    shi_tomasi_block_size: int = 7
    orb_features: int = 400
    orb_fast_threshold: int = 10
    clahe_clip: float = 2.0
    clahe_tile: int = 8
    blur_ksize: int = 5
    mask_erode_px: int = 0
    max_per_frame: int = 2000

    def __post_init__(self) -> None:
        bad = [i for i in self.images if i not in ("raw", "clahe", "blur")]
        if bad or not self.images:
            raise ConfigError(
                "features.images must be a non-empty subset of raw, clahe, blur; "
                f"got {list(self.images)}"
            )
        bad = [d for d in self.detectors if d not in ("shi_tomasi", "orb")]
        if bad or not self.detectors:
            raise ConfigError(
                "features.detectors must be a non-empty subset of shi_tomasi, orb; "
                f"got {list(self.detectors)}"
            )
        if self.blur_ksize < 1 or self.blur_ksize % 2 == 0:
            raise ConfigError(f"features.blur_ksize must be odd and >= 1, got {self.blur_ksize}")


@dataclass(frozen=True)
class TrackingConfig:
    """Parallel feature tracks followed by pyramidal Lucas–Kanade between sample frames."""

    max_tracks: int = 10
    max_frames_per_track: int = 10
    lk_window_px: int = 21
    lk_levels: int = 4
    lk_iterations: int = 30
    forward_backward_px: float = (
        0.0  #: > 0 drops features whose back-tracked position misses by more
    )

    def __post_init__(self) -> None:
        if self.max_tracks < 1 or self.max_frames_per_track < 2:
            raise ConfigError("tracking.max_tracks must be >= 1 and max_frames_per_track >= 2")


@dataclass(frozen=True)
class FiltersConfig:
    """2D filters in the image plane (2.3.4): contour filter and homography RANSAC."""

    contour: bool = True
    ransac: bool = True
    ransac_px: float = 10.0
    #: > 0 merges features of different tracks that lie within this many pixels (DESIGN.md extra).
    merge_duplicates_px: float = 0.0
    #: > 0: where a cloud of the previous sample frame lost area in the new mask, the contour
    #: filter also keeps its warped previous mask, for at most this many frames in a row
    #: (``mask_memory``; a segmenter's mask that flickers no longer empties the tracks).
    mask_hold_frames: int = 0
    #: the share of a previous cloud region's area that must be missing to carry it.
    mask_hold_min_loss: float = 0.3
    #: > 0 grows every cloud mask by this many pixels before features are found and filtered
    #: (a segmenter's mask that misses the rim, where the corners are).
    mask_dilate_px: int = 0

    def __post_init__(self) -> None:
        if self.mask_dilate_px < 0:
            raise ConfigError(f"filters.mask_dilate_px must be >= 0, got {self.mask_dilate_px}")
        hold, loss = self.mask_hold_frames, self.mask_hold_min_loss
        if not 0 <= hold <= 254 or not 0 < loss <= 1:  # ages are uint8, 255 is "no cloud"
            raise ConfigError(
                "filters.mask_hold_frames must be in 0 … 254 and filters.mask_hold_min_loss "
                f"in (0, 1]; got {hold} and {loss}"
            )


@dataclass(frozen=True)
class TriangulationConfig:
    """N-view triangulation per track (2.3.5) and the pose reference it uses."""

    #: False: poses relative to the first sample frame, as the paper; True: absolute poses.
    absolute_poses: bool = False
    refine: bool = True
    refine_iterations: int = 3
    #: > 0 holds back points whose rays meet at a smaller angle (clouds near the focus of
    #: expansion triangulate badly, paper section 4.2).
    min_angle_deg: float = 0.0
    #: > 0: the speed (m/s) at which cloud surface features may slide over the cloud (its
    #: evolution); points whose views' baseline grew across their ray so slowly that such a
    #: slide would cost more than ``max_drift_range_error`` of their range are held back
    #: (``triangulation.cross_speeds``). 0: off.
    surface_drift_ms: float = 0.0
    max_drift_range_error: float = 0.1
    #: > 0: each point takes the median range of its image neighbours within this radius
    #: (``inference/range_smoothing.py``: an evolving cloud surface biases each track's range
    #: by its own slide); 0 keeps every point where its track put it (the paper).
    range_median_px: float = 0.0
    range_median_min_points: int = 5
    range_median_gate: float = 0.3

    def __post_init__(self) -> None:
        if self.surface_drift_ms < 0 or not 0 < self.max_drift_range_error <= 1:
            raise ConfigError(
                "triangulation.surface_drift_ms must be >= 0 and max_drift_range_error in "
                f"(0, 1]; got {self.surface_drift_ms} and {self.max_drift_range_error}"
            )
        if self.range_median_px < 0 or self.range_median_min_points < 1 or not (
            0 < self.range_median_gate <= 1
        ):
            raise ConfigError(
                "triangulation.range_median_px must be >= 0, range_median_min_points >= 1 and "
                f"range_median_gate in (0, 1]; got {self.range_median_px}, "
                f"{self.range_median_min_points} and {self.range_median_gate}"
            )


@dataclass(frozen=True)
class PlausibilityConfig:
    """Checks on triangulated points (2.3.6)."""

    max_reprojection_px: float = 10.0
    max_range_m: float = 20000.0
    #: not None: where the clip gives the ground's height (clip.yaml ``terrain_alt_m``), points
    #: lower than this many metres above it are dropped: a segmenter's false positive on snow,
    #: glare or a field is triangulated correctly, on the ground. None (or no terrain): off.
    min_height_above_terrain_m: float | None = None

    def __post_init__(self) -> None:
        h = self.min_height_above_terrain_m
        if h is not None and not (isinstance(h, (int, float)) and 0 <= h < 10_000):
            raise ConfigError(
                "plausibility.min_height_above_terrain_m must be null or in [0, 10000) m, "
                f"got {h!r}"
            )


@dataclass(frozen=True)
class ClusterConfig:
    """DBSCAN outlier removal (2.3.7); the paper gives no parameters, these fit 300 m cells."""

    enabled: bool = True
    eps_m: float = 300.0
    min_samples: int = 5


@dataclass(frozen=True)
class GridConfig:
    """The occupancy grids' update rule (2.3.8, equations 3–4) and their bounds."""

    cell_m: float = 300.0
    full_evidence_points: int = 20
    gain: float = 0.25
    decay: float = 0.75
    occupied: float = 0.5
    #: False: every cell without points decays (the paper); True: only cells the camera could see.
    decay_visible_only: bool = False
    #: True: the 2D grid marks free and occluded/outside-FOV cells (the paper's figure 3a colours).
    free_occluded_2d: bool = False
    #: cells below this probability are dropped, and cells farther than ``extent_m`` from the
    #: aircraft (horizontally) too: the grid's memory stays bounded over a long flight.
    min_p: float = 1e-3
    extent_m: float = 30000.0

    def __post_init__(self) -> None:
        if not self.cell_m > 0 or self.full_evidence_points < 1:
            raise ConfigError("grid.cell_m must be > 0 and grid.full_evidence_points >= 1")
        if not (0 < self.gain <= 1 and 0 <= self.decay <= 1 and 0 < self.occupied < 1):
            raise ConfigError("grid.gain in (0, 1], grid.decay in [0, 1], grid.occupied in (0, 1)")


@dataclass(frozen=True)
class WindConfig:
    """The wind at the clouds' level, removed from cloud motion before triangulation.

    ``ned_ms`` is a known (or guessed) wind, removed when ``remove`` is on. With
    ``estimate.enabled`` the wind is estimated from the tracks every sample frame
    (``wind_estimate``) and the estimate is always removed (that is what it is for);
    ``ned_ms`` is then only its prior, and only when ``remove`` is on (else calm air).
    """

    remove: bool = False
    ned_ms: tuple[float, float, float] = (0.0, 0.0, 0.0)
    estimate: WindEstimateConfig = field(default_factory=WindEstimateConfig)


@dataclass(frozen=True)
class AdjustmentConfig:
    """The sliding-window bundle adjustment (``adjustment``): the last ``window`` sample frames'
    poses and the tracks' points refined together, the INS poses as priors.

    The priors' 1-sigma come from clip.yaml's ``nav_accuracy`` unless set here.
    ``min_interval_s`` > 0 adjusts at most that often (short baselines at high speed leave
    too little time per sample frame); views not adjusted take the latest adjustment's
    correction of the newest view (INS errors are mostly bias and slow drift).
    """

    enabled: bool = False
    window: int = 10
    loss_px: float = 1.0
    max_points_per_track: int = 40
    max_iterations: int = 20
    estimate_time_offset: bool = False
    time_offset_sigma_s: float = 0.1
    position_sigma_m: float | None = None
    attitude_sigma_deg: float | None = None
    min_interval_s: float = 0.0

    def __post_init__(self) -> None:
        if self.min_interval_s < 0:
            raise ConfigError(f"adjustment.min_interval_s must be >= 0, got {self.min_interval_s}")
        if self.window < 2 or self.max_points_per_track < 1 or self.max_iterations < 1:
            raise ConfigError(
                "adjustment.window must be >= 2, max_points_per_track and max_iterations >= 1"
            )
        sig = [self.loss_px, self.time_offset_sigma_s]
        sig += [v for v in (self.position_sigma_m, self.attitude_sigma_deg) if v is not None]
        if not all(v > 0 for v in sig):
            raise ConfigError("adjustment: loss_px and every sigma must be > 0")


@dataclass(frozen=True)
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


def resolve_config_path(path_or_name: str | Path) -> Path:
    """A config file path; a bare name such as ``paper`` or ``default`` means a shipped one."""
    p = Path(path_or_name)
    if p.is_file():
        return p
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
    return load_config(resolve_config_path(path_or_name), PipelineConfig, overrides=overrides)
