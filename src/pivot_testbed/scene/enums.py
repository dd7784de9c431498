"""Named choices of the scene vocabulary (the values are what files store)."""

from __future__ import annotations

from enum import StrEnum

from pivot_testbed.geometry.camera_models import CameraModel as CameraModel  # the scene vocabulary's camera names


class PoseSource(StrEnum):
    """Where a camera pose came from."""

    MEASURED = "measured"
    """Device metadata: GPS position and gimbal (or flight) attitude."""
    OPTIMIZED = "optimized"
    """COLMAP structure from motion."""
    TRUE = "true"
    """Ground truth; synthetic scenes only."""

    @property
    def letter(self) -> str:
        """The letter used in pose conditions (`OM` = optimized translation, measured rotation)."""
        return self.value[0].upper()

    @classmethod
    def from_letter(cls, letter: str) -> PoseSource:
        for source in cls:
            if source.letter == letter.upper():
                return source
        raise ValueError(f"unknown pose source letter {letter!r}: expected one of M, O, T")


class IntrinsicsSource(StrEnum):
    """Where an intrinsics record came from."""

    CALIBRATED = "calibrated"
    """Known before the scene: a physical calibration (checkerboard), or, where no calibration file was given,
    what the images' own tags say (`Trajectory.camera.calibration_source` records which)."""
    OPTIMIZED = "optimized"
    """Refined by COLMAP on this scene."""
    TRUE = "true"
    """Ground truth; synthetic scenes only."""


class CalibrationSource(StrEnum):
    """Where a trajectory's `calibrated` intrinsics came from (`capture.image_intrinsics` for the last four)."""

    FILE = "file"
    """A calibration file (the capture folder's `*_calibration.json`, or `--calibration`)."""
    DJI_DEWARP_DATA = "dji_dewarp_data"
    """The photo's XMP `drone-dji:DewarpData` (DJI's factory calibration: focal, principal point, distortion)."""
    DJI_CALIBRATED_FOCAL_LENGTH = "dji_calibrated_focal_length"
    """The photo's XMP `CalibratedFocalLength` and `CalibratedOpticalCenterX/Y` (no distortion)."""
    EXIF_FOCAL_LENGTH_SENSOR = "exif_focal_length_sensor"
    """EXIF `FocalLength` with the camera model's sensor width (a table of DJI cameras)."""
    EXIF_FOCAL_LENGTH_35MM = "exif_focal_length_35mm"
    """EXIF `FocalLengthIn35mmFilm` over the image diagonal."""


# Trajectory metadata, as enumerated by the PIVOT v1 catalogue (`trajectories_metadata.json`).


class MandatoryLevel(StrEnum):
    CORE = "core"
    OPTIONAL = "optional"


class MotionType(StrEnum):
    ORBIT = "orbit"
    TRAVERSAL = "traversal"
    TRAVERSE_LOOP = "traverse_loop"
    BEV_ORBIT = "bev_orbit"
    BEV_TRAVERSE = "bev_traverse"
    VERTICAL_ASCENT = "vertical_ascent"
    VERTICAL_DESCENT = "vertical_descent"
    SCATTERED = "scattered"
    PANORAMA_360 = "panorama_360"


class AltitudeBand(StrEnum):
    LOW = "low"
    MID = "mid"
    HIGH = "high"
    LOW_TO_MID = "low_to_mid"
    LOW_TO_HIGH = "low_to_high"
    HIGH_TO_LOW = "high_to_low"


class CameraDirection(StrEnum):
    SCENE_INWARD = "scene_inward"
    SCENE_OUTWARD = "scene_outward"
    ALONG_TRACK = "along_track"
    NADIR = "nadir"
    MULTI_ANGLE = "multi_angle"
    SWEEP_360 = "sweep_360"


class LensType(StrEnum):
    STANDARD_FOV = "standard_fov"
    WIDE_FOV = "wide_fov"


class CaptureMode(StrEnum):
    VIDEO_FRAMES = "video_frames"
    PHOTOS = "photos"


class YawSource(StrEnum):
    """Which DJI yaw angle orients the measured camera (a recorded choice; gimbal by default)."""

    GIMBAL = "gimbal"
    FLIGHT = "flight"


class UnregisteredPolicy(StrEnum):
    """What a consumer does with a frame that lacks the asked-for pose source."""

    DROP = "drop"
    FALLBACK_MEASURED = "fallback-measured"
