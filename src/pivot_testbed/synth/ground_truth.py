"""`ground_truth.json` of a synthetic capture: what really happened, frame by frame, and how to read it.

Layout (JSON object; metres, degrees, seconds, pixels; paths relative to the capture folder)::

    schema_version        1
    kind                  "pivot-synth-ground-truth"
    generator             {package, version, preset, seed, size_m, width, video_fps, photo_interval_s,
                           jpeg_quality, video_crf, render: {supersampling, ...}}
    origin                {latitude_deg, longitude_deg, height_m}: WGS84 point of the ENU origin
                          (the scene centre on the ground), ellipsoidal height
    world_frame           "ENU"
    pose_convention       how to read world_from_cam (4x4 camera-to-world, OpenCV camera axes)
    world                 {seed, size_m, radius_m, centre_enu_m, bounds_enu_m: [min xyz, max xyz]}
    clock                 {utc_offset_minutes, start_local}: SRT, EXIF and flight-log times are local
                          (naive); MP4 creation_time is UTC = local - offset
    altitudes             what the device's two altitudes mean (absolute = GPS ellipsoidal height with
                          the GPS error; relative = barometric height above the take-off point)
    noise_model           the NoiseModel fields (synth.sensors)
    calibration_error_model  the CalibrationErrorModel fields
    cameras               {<v1 calibration file name>: {true: Intrinsics, calibrated: Intrinsics}}
                          (Intrinsics as scene.model.Intrinsics dumps it: model, width, height, params
                          in COLMAP order and pixel convention, source, rms_px)
    trajectories          list, in capture order, of:
      name, metadata      the v1 metadata entry (as in trajectories_metadata.json)
      camera              key into `cameras`
      take_off_enu_m      the take-off point (zero of the relative altitude)
      biases              the flight's constant errors (FlightBiases: yaw_bias_deg, gimbal_pitch_bias_deg,
                          gimbal_roll_bias_deg, body_yaw_offset_deg, baro_offset_m)
      video               null for photos; else {file (MP4), srt, flight_log, fps, frame_count,
                          start_local (first frame), log_start_local, log_rows}
      frames              list, in capture order, of:
        index             0-based position in the trajectory
        file              the photo (JPG) or the video (MP4) the frame is in
        frame_index       video frame number (0-based, decode order = presentation order); null for photos
        time_s            seconds from the video's first frame (= the frame's pts time); null for photos
        timestamp_local   ISO time of the frame / photo, local clock
        world_from_cam    4x4 true pose
        gimbal_yaw_deg, gimbal_pitch_deg, gimbal_roll_deg   the true camera attitude (DJI angles)
        measured          what the device reported for this frame (before the files' rounding):
                          latitude_deg, longitude_deg, absolute_altitude_m, relative_altitude_m,
                          gimbal_/flight_ yaw/pitch/roll_deg, and position_error_enu_m = the GPS error
                          added to the true camera centre. For video frames position and altitudes are
                          the SRT cue's, the attitudes the flight log's rows interpolated at the frame's
                          time (the SRT carries none).

A frame is found by its `file` (photos) or its `file` and `frame_index` (videos): see `GroundTruth.frame`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

from pivot_testbed import __version__
from pivot_testbed.documents import DocumentError, decode_document, parse_document
from pivot_testbed.scene.model import GeodeticOrigin, Intrinsics
from pivot_testbed.synth.sensors import CalibrationErrorModel, NoiseModel
from pivot_testbed.synth.trajectories import v1_metadata_entry

if TYPE_CHECKING:
    from pivot_testbed.synth.capture import CapturePlan, FlightPlan

FloatArray = NDArray[np.float64]

GROUND_TRUTH_NAME = "ground_truth.json"
KIND: Literal["pivot-synth-ground-truth"] = "pivot-synth-ground-truth"
SCHEMA_VERSION: Literal[1] = 1
POSE_CONVENTION = (
    "world_from_cam: 4x4 camera-to-world transform; world = local East-North-Up metres about `origin`; "
    "camera axes OpenCV (x right, y down, z forward)"
)
ALTITUDES = {
    "absolute": "ellipsoidal height (m above WGS84) as the GPS reports it, with the GPS error; the device has no geoid",
    "relative": "barometric height above the take-off point (m), with the flight's baro offset and jitter",
}


class _Record(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _local_time(value: str) -> str:
    """An ISO time (kept as written, so the file is rewritten byte for byte)."""
    datetime.fromisoformat(value)
    return value


LocalTime = Annotated[str, AfterValidator(_local_time)]
"""An ISO 8601 time of the capture's local clock (naive), as `datetime.isoformat` writes it."""
Vector3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Matrix4 = Annotated[list[Annotated[list[float], Field(min_length=4, max_length=4)]], Field(min_length=4, max_length=4)]


class RenderRecord(_Record):
    supersampling: int
    exposure_gain: float
    noise_std_dn: float


class GeneratorRecord(_Record):
    """What made the capture: the package, the preset and the settings that change its files."""

    package: str
    version: str
    preset: str
    seed: int
    size_m: float
    width: int
    video_fps: float
    photo_interval_s: float
    jpeg_quality: int
    video_crf: int
    render: RenderRecord


class WorldRecord(_Record):
    """The synthetic world (`synth.world.make_world(seed, size_m)`) and where it lies in the ENU frame."""

    seed: int
    size_m: float
    radius_m: float
    centre_enu_m: Vector3
    bounds_enu_m: Annotated[list[Vector3], Field(min_length=2, max_length=2)]


class ClockRecord(_Record):
    utc_offset_minutes: int
    start_local: LocalTime


class CameraPair(_Record):
    true: Intrinsics
    calibrated: Intrinsics


class VideoRecord(_Record):
    file: str
    srt: str
    flight_log: str
    fps: float
    frame_count: int
    start_local: LocalTime
    log_start_local: LocalTime
    log_rows: int


class FrameRecord(_Record):
    """One frame's truth (see the module docstring)."""

    index: int
    file: str
    frame_index: int | None
    time_s: float | None
    timestamp_local: LocalTime
    world_from_cam: Matrix4
    gimbal_yaw_deg: float
    gimbal_pitch_deg: float
    gimbal_roll_deg: float
    measured: dict[str, Any]


class TrajectoryRecord(_Record):
    name: str
    metadata: dict[str, Any]
    camera: str
    take_off_enu_m: Vector3
    biases: dict[str, float]
    video: VideoRecord | None
    frames: list[FrameRecord]


class GroundTruthDocument(_Record):
    """`ground_truth.json` (the layout is the module docstring's)."""

    schema_version: Literal[1]
    kind: Literal["pivot-synth-ground-truth"]
    generator: GeneratorRecord
    origin: GeodeticOrigin
    world_frame: Literal["ENU"]
    pose_convention: str
    world: WorldRecord
    clock: ClockRecord
    altitudes: dict[str, str]
    noise_model: dict[str, Any]
    """`synth.sensors.NoiseModel`'s fields."""
    calibration_error_model: dict[str, Any]
    """`synth.sensors.CalibrationErrorModel`'s fields."""
    cameras: dict[str, CameraPair]
    """By v1 calibration file name."""
    trajectories: list[TrajectoryRecord]

    @field_validator("noise_model")
    @classmethod
    def _noise_fields(cls, value: dict[str, Any]) -> dict[str, Any]:
        try:
            NoiseModel(**value)
        except TypeError as error:  # a missing or unknown field
            raise ValueError(str(error)) from None
        return value

    @field_validator("calibration_error_model")
    @classmethod
    def _calibration_error_fields(cls, value: dict[str, Any]) -> dict[str, Any]:
        try:
            CalibrationErrorModel(**value)
        except TypeError as error:
            raise ValueError(str(error)) from None
        return value

    @model_validator(mode="after")
    def _cameras_exist(self) -> GroundTruthDocument:
        for trajectory in self.trajectories:
            if trajectory.camera not in self.cameras:
                raise ValueError(
                    f"trajectory {trajectory.name!r}: camera {trajectory.camera!r} is not one of the cameras "
                    f"{sorted(self.cameras)}"
                )
        return self


def _frame_record(flight: FlightPlan, index: int) -> FrameRecord:
    shots = flight.trajectory.shots
    video = flight.video
    return FrameRecord(
        index=index,
        file=video.file if video else flight.photo_files[index],
        frame_index=index if video else None,
        time_s=float(flight.trajectory.shot_times_s[index]) if video else None,
        timestamp_local=flight.shot_time_local(index).isoformat(timespec="microseconds"),
        world_from_cam=shots.world_from_cam[index].tolist(),
        gimbal_yaw_deg=float(shots.yaw_deg[index]),
        gimbal_pitch_deg=float(shots.pitch_deg[index]),
        gimbal_roll_deg=0.0,
        measured=flight.shot_readings.row(index),
    )


def _trajectory_record(flight: FlightPlan) -> TrajectoryRecord:
    video = flight.video
    return TrajectoryRecord(
        name=flight.trajectory.name,
        metadata=v1_metadata_entry(flight.trajectory.metadata),
        camera=flight.camera_key,
        take_off_enu_m=flight.take_off_enu_m.tolist(),
        biases=flight.biases.as_dict(),
        video=None
        if video is None
        else VideoRecord(
            file=video.file,
            srt=video.srt,
            flight_log=video.flight_log,
            fps=video.fps,
            frame_count=len(flight.trajectory.shot_times_s),
            start_local=flight.first_shot_local.isoformat(timespec="microseconds"),
            log_start_local=flight.log_time_local(0).isoformat(timespec="microseconds"),
            log_rows=len(video.log_times_s),
        ),
        frames=[_frame_record(flight, i) for i in range(len(flight.trajectory.shot_times_s))],
    )


def ground_truth_document(plan: CapturePlan) -> GroundTruthDocument:
    """The ground truth of a planned capture (see the module docstring for the layout)."""
    config, world = plan.config, plan.world
    preset = config.preset
    return GroundTruthDocument(
        schema_version=SCHEMA_VERSION,
        kind=KIND,
        generator=GeneratorRecord(
            package="pivot-testbed",
            version=__version__,
            preset=preset.name,
            seed=config.seed,
            size_m=preset.size_m,
            width=preset.width,
            video_fps=preset.video_fps,
            photo_interval_s=preset.photo_interval_s,
            jpeg_quality=config.jpeg_quality,
            video_crf=config.video_crf,
            render=RenderRecord(
                supersampling=config.render.supersampling,
                exposure_gain=config.render.exposure_gain,
                noise_std_dn=config.render.noise_std_dn,
            ),
        ),
        origin=config.origin,
        world_frame="ENU",
        pose_convention=POSE_CONVENTION,
        world=WorldRecord(
            seed=world.seed,
            size_m=world.size_m,
            radius_m=world.radius_m,
            centre_enu_m=world.centre.tolist(),
            bounds_enu_m=world.bounds.tolist(),
        ),
        clock=ClockRecord(
            utc_offset_minutes=config.utc_offset_minutes,
            start_local=config.start_time.isoformat(timespec="microseconds"),
        ),
        altitudes=ALTITUDES,
        noise_model=config.noise.as_dict(),
        calibration_error_model=config.calibration_error.as_dict(),
        cameras={key: CameraPair(true=group.true, calibrated=group.calibrated) for key, group in plan.cameras.items()},
        trajectories=[_trajectory_record(flight) for flight in plan.flights],
    )


# --- reading -------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class GroundTruthFrame:
    """One frame's truth: where it is (`file`, `frame_index`, `time_s`), its true pose and the readings."""

    trajectory: str
    index: int
    file: str
    frame_index: int | None
    time_s: float | None
    timestamp_local: datetime
    world_from_cam: FloatArray
    """(4, 4) true camera-to-world pose, ENU metres, OpenCV camera axes."""
    gimbal_yaw_deg: float
    gimbal_pitch_deg: float
    gimbal_roll_deg: float
    """The true camera attitude (DJI angles) that `world_from_cam` was built from."""
    measured: Mapping[str, Any]
    """The device readings (see the module docstring)."""

    @property
    def position_enu_m(self) -> FloatArray:
        return self.world_from_cam[:3, 3]


@dataclass(frozen=True, eq=False)
class GroundTruthTrajectory:
    name: str
    metadata: Mapping[str, Any]
    """The v1 metadata entry."""
    camera: str
    true_intrinsics: Intrinsics
    calibrated_intrinsics: Intrinsics
    take_off_enu_m: FloatArray
    biases: Mapping[str, float]
    video: Mapping[str, Any] | None
    frames: tuple[GroundTruthFrame, ...]


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """A parsed `ground_truth.json`."""

    origin: GeodeticOrigin
    seed: int
    preset: str
    noise: NoiseModel
    trajectories: tuple[GroundTruthTrajectory, ...]
    document: GroundTruthDocument = field(repr=False)
    """The whole validated document (the generator, the world, the clock, ...)."""

    def trajectory(self, name: str) -> GroundTruthTrajectory:
        for trajectory in self.trajectories:
            if trajectory.name == name:
                return trajectory
        raise KeyError(f"no trajectory {name!r} in the ground truth; it has {[t.name for t in self.trajectories]}")

    def frame(self, file: str, frame_index: int | None = None) -> GroundTruthFrame:
        """The frame in `file` (a path relative to the capture folder); videos also need `frame_index`."""
        for trajectory in self.trajectories:
            for frame in trajectory.frames:
                if frame.file == file and frame.frame_index == frame_index:
                    return frame
        raise KeyError(f"no ground-truth frame for file {file!r}, frame_index {frame_index}")

    @property
    def frames(self) -> tuple[GroundTruthFrame, ...]:
        return tuple(frame for trajectory in self.trajectories for frame in trajectory.frames)


def _read_frame(trajectory: str, record: FrameRecord) -> GroundTruthFrame:
    return GroundTruthFrame(
        trajectory=trajectory,
        index=record.index,
        file=record.file,
        frame_index=record.frame_index,
        time_s=record.time_s,
        timestamp_local=datetime.fromisoformat(record.timestamp_local),
        world_from_cam=np.asarray(record.world_from_cam, dtype=np.float64),
        gimbal_yaw_deg=record.gimbal_yaw_deg,
        gimbal_pitch_deg=record.gimbal_pitch_deg,
        gimbal_roll_deg=record.gimbal_roll_deg,
        measured=record.measured,
    )


def parse_ground_truth(document: Any, source: Path) -> GroundTruthDocument:
    """Validate a decoded `ground_truth.json`; a `DocumentError` names `source` and the JSON path of each problem.

    The kind and version are checked first, so another file is refused in one line, not one per field.
    """
    if not isinstance(document, dict):
        raise DocumentError(source, ["$: expected a JSON object (not a PIVOT synthetic ground truth)"])
    if document.get("kind") != KIND:
        raise DocumentError(
            source, [f"$.kind: expected {KIND!r}, got {document.get('kind')!r} (not a PIVOT synthetic ground truth)"]
        )
    if document.get("schema_version") != SCHEMA_VERSION:
        raise DocumentError(
            source, [f"$.schema_version: expected {SCHEMA_VERSION}, got {document.get('schema_version')!r}"]
        )
    return parse_document(document, source, GroundTruthDocument, _trajectory_named)


def _trajectory_named(document: Any, loc: tuple[int | str, ...]) -> str:
    """` (trajectory 'x')` for a location inside a trajectory record."""
    try:
        if loc[:1] == ("trajectories",) and isinstance(loc[1], int):
            return f" (trajectory {document['trajectories'][loc[1]]['name']!r})"
    except (IndexError, KeyError, TypeError):
        pass
    return ""


def read_ground_truth(path: str | os.PathLike[str]) -> GroundTruth:
    """Read a capture's `ground_truth.json` (the file, or the capture folder holding it).

    Raises:
        DocumentError (a ValueError): not JSON, not a PIVOT synthetic ground truth, another schema version, or a
            field that is missing or malformed (each named by its JSON path); FileNotFoundError: no such file.
    """
    source = Path(path)
    if source.is_dir():
        source = source / GROUND_TRUTH_NAME
    if not source.exists():
        raise FileNotFoundError(f"{source} (ground truth): file not found")
    document = parse_ground_truth(decode_document(source), source)
    trajectories = tuple(
        GroundTruthTrajectory(
            name=t.name,
            metadata=t.metadata,
            camera=t.camera,
            true_intrinsics=document.cameras[t.camera].true,
            calibrated_intrinsics=document.cameras[t.camera].calibrated,
            take_off_enu_m=np.asarray(t.take_off_enu_m, dtype=np.float64),
            biases=t.biases,
            video=None if t.video is None else t.video.model_dump(),
            frames=tuple(_read_frame(t.name, f) for f in t.frames),
        )
        for t in document.trajectories
    )
    return GroundTruth(
        origin=document.origin,
        seed=document.generator.seed,
        preset=document.generator.preset,
        noise=NoiseModel(**document.noise_model),
        trajectories=trajectories,
        document=document,
    )
