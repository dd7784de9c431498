"""Settings of `pivot process`, recorded in the scene's provenance."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from pivot_testbed.scene.enums import YawSource
from pivot_testbed.sfm.georegister import GeoRegistrationOptions
from pivot_testbed.sfm.mapping import Mapper, MappingOptions, check_mapper_available
from pivot_testbed.sfm.matching import MatchingOptions, MatchingPlan

DEFAULT_MAX_NUM_FEATURES = 8192


@dataclass(frozen=True)
class ProcessConfig:
    yaw_source: YawSource = YawSource.GIMBAL
    """Which DJI yaw orients the measured camera."""
    min_distance_m: float = 0.3
    """Keep a video frame when the camera moved at least this far since the last kept frame..."""
    min_rotation_deg: float = 10.0
    """...or turned at least this much (geodesic angle)."""
    blur_threshold: float | None = None
    """Reject video frames whose variance of the Laplacian is below this (None: keep all)."""
    max_frames_per_trajectory: int | None = None
    """Cap on kept video frames per trajectory, evenly spaced (None: no cap)."""
    max_image_size: int = 1600
    """Longest image side COLMAP extracts features at (pixels)."""
    max_num_features: int = DEFAULT_MAX_NUM_FEATURES
    """Most SIFT features kept per image."""
    matching: MatchingPlan = MatchingPlan.SEQUENTIAL_SPATIAL
    matching_options: MatchingOptions = field(default_factory=MatchingOptions)
    """Neighbours of the sequential+spatial plan."""
    mapper: Mapper = Mapper.INCREMENTAL
    """Which COLMAP mapper builds the model (`sfm.mapping.Mapper`); the same geo-registration follows either."""
    mapping: MappingOptions = field(default_factory=MappingOptions)
    """Mapper settings (the incremental mapper's global bundle adjustment schedule; threads, models, intrinsics
    for both)."""
    georegistration: GeoRegistrationOptions | None = field(default_factory=GeoRegistrationOptions)
    """How the model is placed in the ENU world after mapping, from the measured positions and attitudes
    (`sfm.georegister`); None keeps COLMAP's pose-prior placement as it is."""
    default_horizontal_accuracy_m: float = 1.5
    """1-sigma GPS accuracy assumed when the files state none (consumer drone)."""
    default_vertical_accuracy_m: float = 3.0
    takeoff_height_m: float | None = None
    """Read every frame's height as its relative altitude (above take-off) plus this take-off height (m,
    ellipsoidal), absolute altitudes ignored: for a capture in which some trajectories have only a relative
    altitude (without it, such a capture mixing them is an error naming the trajectories)."""
    drop_outliers: bool = False
    """Leave the frames whose measured positions are gross outliers (`process.outliers`) without a measured
    pose, so that they neither constrain SfM as priors nor the geo-registration; False keeps them (warned)."""
    min_trajectory_registration: float = 0.8
    """A trajectory with a smaller share of its frames registered is a warning (an error with `--strict`)."""
    min_scene_registration: float = 0.9
    """A scene with a smaller share of its frames registered is a warning (an error with `--strict`)."""
    retry_registration: bool = True
    """A trajectory under `min_trajectory_registration` makes SfM run once more with `retry_config()`; the
    attempt that registered more frames is kept (`process.sfm_stage.retry_weak`)."""
    frame_sanity_sigmas: float = 5.0
    """SfM is rejected when the median measured-to-optimized distance exceeds this many GPS sigmas."""
    utc_offset_hours: float = 0.0
    max_clock_offset_s: float = 2.0
    calibration_files: dict[str, Path] = field(default_factory=dict)
    """Explicit calibration file per trajectory (else chosen by capture mode, aspect ratio, lens; else, for
    photos, the intrinsics the images' own tags give: `capture.image_intrinsics`)."""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.max_image_size < 1:
            raise ValueError(f"max_image_size must be >= 1, got {self.max_image_size!r}")
        if self.max_num_features < 1:
            raise ValueError(f"max_num_features must be >= 1, got {self.max_num_features!r}")
        for name in ("min_trajectory_registration", "min_scene_registration"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be a share in [0, 1], got {getattr(self, name)!r}")
        check_mapper_available(self.mapper)  # before any stage runs, not after the features and matches

    def retry_config(self) -> ProcessConfig:
        """The settings of the retry: twice the sequential overlap, three times the spatial neighbours (at
        least the default's) within twice the distance, and twice the feature budget (at least the
        default's)."""
        neighbours = self.matching_options
        return replace(
            self,
            max_num_features=max(2 * self.max_num_features, DEFAULT_MAX_NUM_FEATURES),
            matching_options=MatchingOptions(
                sequential_overlap=2 * neighbours.sequential_overlap,
                spatial_neighbors=max(3 * neighbours.spatial_neighbors, MatchingOptions().spatial_neighbors),
                spatial_max_distance=2 * neighbours.spatial_max_distance,
            ),
        )

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["yaw_source"] = self.yaw_source.value
        out["matching"] = self.matching.value
        out["mapper"] = self.mapper.value
        out["mapping"] = self.mapping.as_dict()
        out["georegistration"] = None if self.georegistration is None else self.georegistration.as_dict()
        out["calibration_files"] = {k: str(v) for k, v in self.calibration_files.items()}
        if self.takeoff_height_m is None:  # as before the setting existed: scenes processed then still resume
            del out["takeoff_height_m"]
        if not self.drop_outliers:  # likewise
            del out["drop_outliers"]
        if self.retry_registration:  # likewise: the retry runs only where a trajectory did not register
            del out["retry_registration"]
        if self.mapper is Mapper.INCREMENTAL:  # likewise
            del out["mapper"]
        for name, default in (("min_trajectory_registration", 0.8), ("min_scene_registration", 0.9)):
            if out[name] == default:  # the same: the defaults of the registration check leave the fingerprint
                del out[name]
        return out
