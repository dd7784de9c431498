"""The scene model: the one vocabulary every stage shares.

A `Scene` is a set of named `Trajectory`s in a local East-North-Up world (metres) tangent at a
geodetic origin. Each `Frame` keeps its poses by source (`measured`, `optimized`, `true`) as
camera-to-world 4x4 matrices with OpenCV camera axes (x right, y down, z forward); each trajectory
keeps its intrinsics by source (`calibrated`, `optimized`, `true`) in COLMAP's camera models.

The models validate on construction: a rotation that is not orthonormal, a path that leaves the
scene folder, a duplicated frame id or an optimized pose on an unregistered frame is an error that
names the JSON path of the offending value.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from datetime import datetime
from pathlib import PurePosixPath
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from pivot_testbed.scene.enums import (
    AltitudeBand,
    CalibrationSource,
    CameraDirection,
    CameraModel,
    CaptureMode,
    IntrinsicsSource,
    LensType,
    MandatoryLevel,
    MotionType,
    PoseSource,
    YawSource,
)

SCHEMA_VERSION: Literal[2] = 2
"""2: frames record the SfM model that registered them (`Frame.sfm_model`, `Scene.sfm_models`), pose errors
carry `tilt_deg` and `heading_deg`; optional fields added beside it: trajectories' camera records (calibration
source), position-only measured poses (`Pose.rotation_unknown`). Version 1 files are still read
(`scene.io.upgrade_document`)."""
ROTATION_TOLERANCE = 1e-5
"""Largest accepted |R^T R - I| entry and |det R - 1| of a stored rotation."""
MAX_POSITION_M = 1e7
"""Largest accepted distance of a camera centre from the world's origin (m). A scene's local ENU world is
tangent at a point of the capture, so its cameras lie within a few km of the origin; 1e7 m (a quarter of the
Earth's circumference) leaves room for any capture while refusing a corrupt number (1e308) before it turns
into an infinity in a distance or a JSON document."""
NAME_PATTERN = r"^[A-Za-z0-9_.-]*[A-Za-z0-9_-][A-Za-z0-9_.-]*$"
"""A trajectory name: letters, digits, `_ . -`, not only dots (`.` and `..` would name folders above)."""

Matrix4 = Annotated[list[list[float]], Field(min_length=4, max_length=4)]
Matrix3 = Annotated[list[list[float]], Field(min_length=3, max_length=3)]


class _Model(BaseModel):
    """Shared configuration: unknown keys are errors (a typo must not pass silently)."""

    model_config = ConfigDict(extra="forbid", frozen=False, validate_assignment=False)


def _check_square(rows: list[list[float]], n: int) -> NDArray[np.float64]:
    if len(rows) != n or any(len(row) != n for row in rows):
        raise ValueError(f"expected a {n}x{n} matrix (list of {n} rows of {n} numbers)")
    matrix = np.asarray(rows, dtype=np.float64)
    if not np.all(np.isfinite(matrix)):
        raise ValueError("matrix has a non-finite entry (NaN or infinity)")
    return matrix


def check_rotation(rotation: NDArray[np.float64]) -> None:
    """Raise ValueError unless `rotation` is a proper orthonormal 3x3 matrix."""
    orthogonality = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
    if orthogonality > ROTATION_TOLERANCE:
        raise ValueError(f"rotation is not orthonormal (max |R^T R - I| = {orthogonality:.2e})")
    determinant = float(np.linalg.det(rotation))
    if abs(determinant - 1.0) > ROTATION_TOLERANCE:
        raise ValueError(f"rotation is a reflection or scaled (det = {determinant:.6f}, expected 1)")


# Fast paths of the pose checks. A scene holds thousands of poses, and the numpy checks cost about 0.1 ms
# each in call overhead (0.7 s of opening a 2,000-frame scene), so the common case is accepted by plain
# float arithmetic first. A fast path only accepts, and only with a wide margin: anything it does not
# accept goes through the numpy check, so what is accepted, what is rejected and every message stay
# exactly those of the numpy checks.

_ROTATION_MARGIN = ROTATION_TOLERANCE / 2.0
"""The fast path accepts a rotation only this close to orthonormal: far beyond any rounding difference."""


def _plainly_rigid(rows: list[list[float]]) -> bool:
    """Whether `rows` is a finite 4x4 rigid transform by a wide margin (last row exactly [0, 0, 0, 1])."""
    if len(rows) != 4 or any(len(row) != 4 for row in rows):
        return False
    (a, b, c, x), (d, e, f, y), (g, h, i, z), last = rows
    if last != [0.0, 0.0, 0.0, 1.0] or not all(map(math.isfinite, (a, b, c, d, e, f, g, h, i, x, y, z))):
        return False
    if x * x + y * y + z * z > MAX_POSITION_M * MAX_POSITION_M:
        return False
    # The six distinct entries of R^T R - I (columns' norms minus one, and their dot products) and det R - 1.
    deviations = (
        a * a + d * d + g * g - 1.0,
        b * b + e * e + h * h - 1.0,
        c * c + f * f + i * i - 1.0,
        a * b + d * e + g * h,
        a * c + d * f + g * i,
        b * c + e * f + h * i,
        a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) - 1.0,
    )
    return all(abs(deviation) <= _ROTATION_MARGIN for deviation in deviations)


def _plainly_diagonal_psd(rows: list[list[float]]) -> bool:
    """Whether `rows` is a 3x3 diagonal matrix (off-diagonal entries exactly 0) with finite, non-negative diagonal.

    Such a matrix is symmetric, and LAPACK's eigenvalues of it are its diagonal entries, so the numpy
    check accepts it too.
    """
    if len(rows) != 3 or any(len(row) != 3 for row in rows):
        return False
    (a, b, c), (d, e, f), (g, h, i) = rows
    return b == c == d == f == g == h == 0.0 and all(0.0 <= v < math.inf for v in (a, e, i))


class GeodeticOrigin(_Model):
    """The tangent point of the local ENU world: WGS84 latitude/longitude (degrees), ellipsoidal height (m)."""

    latitude_deg: float = Field(ge=-90.0, le=90.0)
    longitude_deg: float = Field(ge=-180.0, le=180.0)
    height_m: float


class Pose(_Model):
    """A camera pose: `world_from_cam` maps OpenCV camera coordinates to ENU world coordinates (m)."""

    world_from_cam: Matrix4
    position_covariance_m2: Matrix3 | None = None
    """Covariance of the camera centre in the world frame (m^2), when the source states one."""
    rotation_unknown: Literal[True] | None = None
    """True on a position-only measured pose (a device that recorded no attitude, e.g. a Phantom 3 photo
    without XMP gimbal angles): the rotation of `world_from_cam` is then a placeholder (a nadir camera, image
    top to the north) that nothing may use as a measurement. Absent: the rotation is what the source says."""

    @field_validator("world_from_cam")
    @classmethod
    def _rigid(cls, rows: list[list[float]]) -> list[list[float]]:
        if _plainly_rigid(rows):
            return rows
        matrix = _check_square(rows, 4)
        if not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
            raise ValueError(f"last row must be [0, 0, 0, 1], got {matrix[3].tolist()}")
        check_rotation(matrix[:3, :3])
        distance_m = math.hypot(*matrix[:3, 3].tolist())
        if not distance_m <= MAX_POSITION_M:
            raise ValueError(
                f"camera centre {matrix[:3, 3].tolist()} is {distance_m:.3g} m from the world's origin "
                f"(more than the bound of {MAX_POSITION_M:.0e} m)"
            )
        return rows

    @field_validator("position_covariance_m2")
    @classmethod
    def _covariance(cls, rows: list[list[float]] | None) -> list[list[float]] | None:
        if rows is None or _plainly_diagonal_psd(rows):
            return rows
        matrix = _check_square(rows, 3)
        if not np.allclose(matrix, matrix.T, atol=1e-9):
            raise ValueError("position covariance is not symmetric")
        if float(np.linalg.eigvalsh(matrix).min()) < -1e-9:
            raise ValueError("position covariance is not positive semi-definite")
        return rows

    @classmethod
    def from_matrix(
        cls, world_from_cam: NDArray[np.floating[Any]], position_covariance_m2: NDArray[np.floating[Any]] | None = None
    ) -> Pose:
        cov = None if position_covariance_m2 is None else np.asarray(position_covariance_m2, float).tolist()
        return cls(world_from_cam=np.asarray(world_from_cam, dtype=np.float64).tolist(), position_covariance_m2=cov)

    @property
    def matrix(self) -> NDArray[np.float64]:
        """`world_from_cam` as a (4, 4) float64 array."""
        return np.asarray(self.world_from_cam, dtype=np.float64)

    @property
    def rotation(self) -> NDArray[np.float64]:
        """World-from-camera rotation, (3, 3)."""
        return self.matrix[:3, :3]

    @property
    def position_m(self) -> NDArray[np.float64]:
        """Camera centre in the world (ENU, metres), (3,)."""
        return self.matrix[:3, 3]


class RawReadings(_Model):
    """What the device reported for a frame, as read (degrees, metres); None where absent.

    DJI conventions: yaw clockwise from north, pitch -90 = nadir, altitudes as the device labels them
    (absolute = above the device's reference, relative = above take-off).
    """

    latitude_deg: float | None = None
    longitude_deg: float | None = None
    absolute_altitude_m: float | None = None
    relative_altitude_m: float | None = None
    gimbal_yaw_deg: float | None = None
    gimbal_pitch_deg: float | None = None
    gimbal_roll_deg: float | None = None
    flight_yaw_deg: float | None = None
    flight_pitch_deg: float | None = None
    flight_roll_deg: float | None = None
    horizontal_accuracy_m: float | None = None
    """1-sigma horizontal position accuracy (e.g. from RTK std tags), when known."""
    vertical_accuracy_m: float | None = None
    position_source: str | None = None
    """Which record the position came from (e.g. `xmp`, `exif`, `srt`, `flight_log`, `csv`)."""
    attitude_source: str | None = None
    """Which record the attitude came from (e.g. `xmp:gimbal`, `csv:gimbal`); None: the device stated no
    attitude for this frame (a position-only frame)."""
    camera_upside_down: Literal[True] | None = None
    """True when the camera image is upside down relative to the gimbal angles (DJI `GimbalReverse` xor
    `CamReverse`): the measured rotation adds a half turn about the optical axis."""
    yaw_accuracy_deg: float | None = Field(default=None, gt=0.0)
    """1-sigma accuracy of the yaw, degrees, when the source states one (the generic CSV)."""
    tilt_accuracy_deg: float | None = Field(default=None, gt=0.0)
    """1-sigma accuracy of pitch and roll, degrees, when the source states one (the generic CSV)."""


class PoseErrors(_Model):
    """Differences of one pose against a reference pose (metres, degrees).

    Translation errors are of the camera centres; `rotation_deg` is the geodesic angle; yaw, pitch and
    roll differences are in the device's own angle terms, wrapped to [-180, 180). Yaw and roll are
    singular at nadir; `tilt_deg` and `heading_deg` are not (`pivot_testbed.geometry.errors`).
    """

    reference: PoseSource
    """The pose the errors are measured against (e.g. `optimized` for measured-vs-optimized)."""
    compared: PoseSource
    translation_m: float
    horizontal_m: float
    vertical_m: float
    rotation_deg: float
    yaw_deg: float
    pitch_deg: float
    roll_deg: float
    tilt_deg: float | None = None
    """Angle between the two optical axes, degrees in [0, 180] (schema 2; filled from the poses when an
    older file is read)."""
    heading_deg: float | None = None
    """Heading difference about the vertical, compared minus reference, degrees in [-180, 180); None where a
    heading is undefined (a camera whose forward-up bisector is vertical)."""


_FRAME_ID = re.compile(r"^(?P<trajectory>" + NAME_PATTERN[1:-1] + r")/(?P<index>\d+)$")


class Frame(_Model):
    """One image of a trajectory, in capture order."""

    id: str
    """Stable id `<trajectory>/<index>`."""
    image: str
    """Path of the image relative to the scene folder (POSIX separators)."""
    timestamp: datetime | None = None
    """Capture time (timezone-aware where the device states one)."""
    source_file: str | None = None
    """The raw file the frame came from, relative to the raw capture folder (the photo, or the video)."""
    source_index: int | None = None
    """Index of the frame in its source: the video frame number (0-based), or the photo's position."""
    source_time_s: float | None = None
    """Presentation time of a video frame from the start of its video (seconds)."""
    raw: RawReadings | None = None
    poses: dict[PoseSource, Pose] = Field(default_factory=dict)
    registered: bool = False
    """Whether COLMAP registered this frame (then, and only then, it has an `optimized` pose)."""
    errors: PoseErrors | None = None
    """Measured-vs-optimized pose errors, once computed."""
    sfm_model: int | None = None
    """Index of the COLMAP model that registered the frame (a key of `Scene.sfm_models`; schema 2). None on
    an unregistered frame, and on registered frames of scenes that record no models (imported ones)."""

    @field_validator("id")
    @classmethod
    def _frame_id(cls, value: str) -> str:
        if not _FRAME_ID.match(value):
            raise ValueError(f"frame id {value!r} is not of the form '<trajectory>/<index>'")
        return value

    @field_validator("image")
    @classmethod
    def _relative_path(cls, value: str) -> str:
        return check_relative_path(value)

    @model_validator(mode="after")
    def _registration(self) -> Frame:
        has_optimized = PoseSource.OPTIMIZED in self.poses
        if has_optimized and not self.registered:
            raise ValueError(f"frame {self.id}: optimized pose on a frame marked unregistered")
        if self.registered and not has_optimized:
            raise ValueError(f"frame {self.id}: marked registered but has no optimized pose")
        if self.sfm_model is not None and not self.registered:
            raise ValueError(f"frame {self.id}: SfM model {self.sfm_model} on a frame marked unregistered")
        return self

    @property
    def trajectory_name(self) -> str:
        return self.id.rsplit("/", 1)[0]

    def pose(self, source: PoseSource) -> Pose | None:
        return self.poses.get(source)


def check_relative_path(value: str) -> str:
    """Return `value` if it is a relative POSIX path that stays inside its base folder."""
    path = PurePosixPath(value)
    if not value or "\\" in value or path.is_absolute() or re.match(r"^[A-Za-z]:", value):
        raise ValueError(f"path {value!r} must be relative to the scene folder, with '/' separators")
    if ".." in path.parts:
        raise ValueError(f"path {value!r} leaves the scene folder")
    return value


class Intrinsics(_Model):
    """A camera's intrinsics in a COLMAP camera model (pixels; COLMAP's pixel-centre convention)."""

    model: CameraModel
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    params: list[float]
    """COLMAP parameter order of `model` (e.g. OPENCV: fx fy cx cy k1 k2 p1 p2)."""
    source: IntrinsicsSource
    rms_px: float | None = None
    """Reprojection RMS of the calibration or optimization that produced it (pixels), when known."""

    @model_validator(mode="after")
    def _param_count(self) -> Intrinsics:
        expected = self.model.param_names
        if len(self.params) != len(expected):
            raise ValueError(
                f"{self.model.value} takes {len(expected)} params ({' '.join(expected)}), got {len(self.params)}"
            )
        if not all(math.isfinite(p) for p in self.params):
            raise ValueError("intrinsics params must be finite numbers")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        return self

    def param(self, name: str) -> float:
        return self.params[self.model.param_names.index(name)]

    @property
    def fx(self) -> float:
        names = self.model.param_names
        return self.params[names.index("f" if "f" in names else "fx")]

    @property
    def fy(self) -> float:
        names = self.model.param_names
        return self.params[names.index("f" if "f" in names else "fy")]

    @property
    def cx(self) -> float:
        return self.param("cx")

    @property
    def cy(self) -> float:
        return self.param("cy")

    @property
    def distortion(self) -> dict[str, float]:
        """The distortion coefficients by name (empty for pinhole models)."""
        names = self.model.param_names
        first = names.index("cy") + 1
        return dict(zip(names[first:], self.params[first:], strict=True))

    @property
    def calibration_matrix(self) -> NDArray[np.float64]:
        """The 3x3 calibration matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def field_of_view_deg(self) -> tuple[float, float]:
        """Horizontal and vertical field of view of the pinhole part (degrees)."""
        return (
            math.degrees(2.0 * math.atan2(self.width / 2.0, self.fx)),
            math.degrees(2.0 * math.atan2(self.height / 2.0, self.fy)),
        )


class TrajectoryMetadata(_Model):
    """Typed form of one entry of the PIVOT v1 `trajectories_metadata.json` (plus `capture_device`)."""

    mandatory_level: MandatoryLevel
    motion_type: MotionType
    altitude_band: AltitudeBand
    path_closed: bool
    camera_direction: CameraDirection
    lens_type: LensType
    resolution: tuple[int, int]
    """Width and height in pixels (`res` in the v1 file)."""
    aspect_ratio: str = Field(pattern=r"^\d+:\d+$")
    capture_mode: CaptureMode
    capture_device: str | None = None
    """The device adapter's key: ``dji`` or any ``dji_<aircraft>`` (the DJI reader), ``generic`` (images plus
    ``poses.csv``). Left out of the catalogue it is recognised from the files (`capture.adapter.detect_device`),
    and the processed scene records the key that was used."""


class CameraRecord(_Model):
    """What is known of a trajectory's camera: where its calibrated intrinsics came from, and its EXIF name."""

    calibration_source: CalibrationSource
    calibration_file: str | None = None
    """The calibration file's name, when `calibration_source` is `file`."""
    calibration_size: tuple[int, int] | None = None
    """The size (width, height, pixels) the calibration was stated at, where it differs from the images'
    (the intrinsics were rescaled to the images)."""
    make: str | None = None
    model: str | None = None
    """EXIF ``Make`` and ``Model`` of the images (DJI's ``Model`` names the camera, e.g. ``FC300S``)."""


class ErrorSummary(_Model):
    """Mean, median and RMSE of a set of pose errors (metres or degrees), over `count` frames."""

    count: int
    mean: float
    median: float
    rmse: float


class TrajectoryStats(_Model):
    frames: int
    registered: int
    registration_rate: float = Field(ge=0.0, le=1.0)
    field_of_view_deg: tuple[float, float] | None = None
    translation_error_m: ErrorSummary | None = None
    rotation_error_deg: ErrorSummary | None = None


class RegistrationHealth(_Model):
    """Whether COLMAP registered enough of the capture: the thresholds used and what fell below them.

    A reconstruction that registers 3 of 32 frames is not a success; this record (and the warnings of
    `pivot process`, errors under `--strict`) says so.
    """

    min_trajectory_rate: float = Field(ge=0.0, le=1.0)
    """Share of a trajectory's frames below which it is named (default 0.8)."""
    min_scene_rate: float = Field(ge=0.0, le=1.0)
    """Share of the scene's frames below which the scene is named (default 0.9)."""
    trajectories_below: dict[str, float] = Field(default_factory=dict)
    """Trajectory -> its registration rate, for each under `min_trajectory_rate`."""
    scene_rate: float = Field(ge=0.0, le=1.0)

    @property
    def ok(self) -> bool:
        return not self.trajectories_below and self.scene_rate >= self.min_scene_rate

    def problems(self) -> list[str]:
        """One sentence per shortfall (empty when `ok`)."""
        out = [
            f"trajectory {name}: {rate:.1%} of its frames registered, under {self.min_trajectory_rate:.0%}"
            for name, rate in self.trajectories_below.items()
        ]
        if self.scene_rate < self.min_scene_rate:
            out.append(f"scene: {self.scene_rate:.1%} of its frames registered, under {self.min_scene_rate:.0%}")
        return out


class SceneStats(_Model):
    """Scene-level statistics (the columns of the PIVOT v1 scene table, plus track length)."""

    frames: int
    registered: int
    registration_rate: float = Field(ge=0.0, le=1.0)
    sparse_points: int | None = None
    aabb_diagonal_m: float | None = Field(default=None, gt=0.0)
    """Diagonal of the axis-aligned box of all registered camera centres: the translation scale s_t."""
    aabb_pose_source: PoseSource = PoseSource.OPTIMIZED
    mean_reprojection_error_px: float | None = None
    mean_track_length: float | None = None
    registration_health: RegistrationHealth | None = None
    """The registration check of `pivot process` (schema 2; absent in older and imported scenes)."""


class DistanceMatrix(_Model):
    """A stored trajectory-by-trajectory directed pose Chamfer matrix with the parameters it used."""

    variant: Literal["t", "r", "tr"]
    pose_source: PoseSource
    k: int
    scale_t_m: float
    scale_r_deg: float
    weight_t: float
    weight_r: float
    rows: list[str]
    """Evaluated trajectories (A in D(A -> B))."""
    columns: list[str]
    """Reference trajectories (B)."""
    values: list[list[float]]
    """values[i][j] = D(rows[i] -> columns[j])."""
    skipped: dict[str, str] = Field(default_factory=dict)
    """Trajectories left out of the matrix, with the reason (e.g. no registered frame)."""
    computed_by: Literal["pivot_testbed", "pivot_v1"] = "pivot_testbed"
    """Who computed the values: this package (`pivot_testbed.distance`), or PIVOT v1 (`pivot_v1`: the
    numbers of an imported v1 `scene_data.json`, kept as recorded there, rounded to 3 decimals; the
    parameters are v1's defaults, which v1 does not record)."""


class Trajectory(_Model):
    name: str = Field(pattern=NAME_PATTERN)
    metadata: TrajectoryMetadata
    intrinsics: dict[IntrinsicsSource, Intrinsics] = Field(default_factory=dict)
    camera: CameraRecord | None = None
    """The camera's calibration source and EXIF name (absent in scenes written before it was recorded)."""
    frames: list[Frame] = Field(default_factory=list)
    stats: TrajectoryStats | None = None

    @model_validator(mode="after")
    def _consistent(self) -> Trajectory:
        problems = []
        for source, intrinsics in self.intrinsics.items():
            if intrinsics.source is not source:
                problems.append(f"intrinsics.{source.value}: record says source {intrinsics.source.value!r}")
        for i, frame in enumerate(self.frames):
            if frame.trajectory_name != self.name:
                problems.append(f"frames[{i}].id {frame.id!r} does not start with '{self.name}/'")
        if problems:
            raise ValueError(f"trajectory {self.name!r}: " + "; ".join(problems))
        return self

    def registered_frames(self) -> list[Frame]:
        return [f for f in self.frames if f.registered]


class Scene(_Model):
    """A processed scene: trajectories in an ENU world about `origin`, with statistics and distances."""

    schema_version: Literal[2] = SCHEMA_VERSION
    name: str = Field(pattern=r"^[^/\\]*[^/\\.][^/\\]*$")
    """One path component (benchmark runs are filed under it): no `/` or `\\`, not only dots."""
    origin: GeodeticOrigin
    world_frame: Literal["ENU"] = "ENU"
    yaw_source: YawSource = YawSource.GIMBAL
    """Which DJI yaw oriented the measured poses."""
    trajectories: list[Trajectory] = Field(default_factory=list)
    stats: SceneStats | None = None
    distances: list[DistanceMatrix] = Field(default_factory=list)
    sfm_model: str | None = None
    """Folder of the largest COLMAP model, relative to the scene folder (e.g. `sfm/models/0`)."""
    sfm_models: dict[int, str] = Field(default_factory=dict)
    """Every COLMAP model kept, by index (`Frame.sfm_model`) -> folder relative to the scene folder, each
    placed in the ENU world by its own geo-registration (schema 2; empty in older and imported scenes, whose
    registered frames all belong to `sfm_model`)."""
    points: str | None = None
    """The sparse point cloud in the ENU world as a binary PLY, relative to the scene folder."""
    provenance: dict[str, Any] = Field(default_factory=dict)
    """How the scene was made: package version, stage settings, input hashes."""

    @field_validator("sfm_model", "points")
    @classmethod
    def _model_path(cls, value: str | None) -> str | None:
        return None if value is None else check_relative_path(value)

    @field_validator("sfm_models")
    @classmethod
    def _model_paths(cls, value: dict[int, str]) -> dict[int, str]:
        return {index: check_relative_path(path) for index, path in value.items()}

    @model_validator(mode="after")
    def _unique(self) -> Scene:
        problems: list[str] = []
        seen_names: set[str] = set()
        seen_ids: dict[str, str] = {}
        for t, trajectory in enumerate(self.trajectories):
            if trajectory.name in seen_names:
                problems.append(f"$.trajectories[{t}].name: trajectory name {trajectory.name!r} used twice")
            seen_names.add(trajectory.name)
            for f, frame in enumerate(trajectory.frames):
                if frame.sfm_model is not None and frame.sfm_model not in self.sfm_models:
                    problems.append(
                        f"$.trajectories[{t}].frames[{f}].sfm_model: model {frame.sfm_model} of frame {frame.id!r} "
                        f"is not in sfm_models (it has: {sorted(self.sfm_models)})"
                    )
                here = f"$.trajectories[{t}].frames[{f}].id"
                if frame.id in seen_ids:
                    problems.append(f"{here}: frame id {frame.id!r} used twice (first at {seen_ids[frame.id]})")
                else:
                    seen_ids[frame.id] = here
        if problems:
            raise ValueError("; ".join(problems))
        return self

    def trajectory(self, name: str) -> Trajectory:
        for trajectory in self.trajectories:
            if trajectory.name == name:
                return trajectory
        known = ", ".join(t.name for t in self.trajectories)
        raise KeyError(f"no trajectory {name!r} in scene {self.name!r} (it has: {known})")

    @property
    def trajectory_names(self) -> list[str]:
        return [t.name for t in self.trajectories]

    def frames(self) -> Iterator[Frame]:
        for trajectory in self.trajectories:
            yield from trajectory.frames

    def pose_sources(self) -> set[PoseSource]:
        return {source for frame in self.frames() for source in frame.poses}

    def intrinsics_sources(self) -> set[IntrinsicsSource]:
        return {source for t in self.trajectories for source in t.intrinsics}
