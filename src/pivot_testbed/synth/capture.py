"""Write a synthetic capture folder exactly as a DJI Mini 4 Pro flight day would leave it, plus its truth.

`write_capture(config, OUT)`: photos (EXIF GPS + DJI XMP), H.264 videos with their SRT telemetry, flight
logs, v1 calibration files, `trajectories_metadata.json` and `ground_truth.json`, written atomically
(a cut-off capture leaves no `OUT`). The layout, the clocks and the noise: docs/synth.md, "Files and clocks".
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import time
import zlib
from collections.abc import Callable, Generator, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from datetime import datetime, timedelta
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
from numpy.typing import NDArray

from pivot_testbed import jsonio
from pivot_testbed.compat.v1_calibration import v1_calibration_name, write_v1_calibration
from pivot_testbed.documents import dump_document
from pivot_testbed.fsutil import atomic_write_text, check_output_folder
from pivot_testbed.geometry.rotations import wrap_deg
from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.synth.formats import (
    FlightLogRow,
    PhotoTags,
    SrtFrame,
    dji_photo_name,
    write_dji_jpeg,
    write_flight_log,
    write_srt,
)
from pivot_testbed.synth.ground_truth import GROUND_TRUTH_NAME, ground_truth_document
from pivot_testbed.synth.presets import SynthConfig
from pivot_testbed.synth.render import RenderOptions, render
from pivot_testbed.synth.sensors import (
    DeviceReadings,
    FlightBiases,
    calibrated_intrinsics,
    draw_flight_biases,
    focal_length_35mm_mm,
    physical_focal_length_mm,
    simulate_device,
    true_intrinsics,
)
from pivot_testbed.synth.trajectories import CameraStates, PlannedTrajectory, plan_trajectory, v1_metadata_entry
from pivot_testbed.synth.world import World, make_world

FloatArray = NDArray[np.float64]
ImageArray = NDArray[np.uint8]

METADATA_NAME = "trajectories_metadata.json"
FLIGHT_LOG_FOLDER = "flight_logs"
LOG_RATE_HZ = 10
LOG_MARGIN_S = 5.0
"""Flight-log time before a video's first frame and after its end (seconds)."""
FLIGHT_GAP_S = 120.0
"""Time from the end of one flight to the start of the next (seconds)."""
_ATTITUDE_FIELDS = (
    "gimbal_yaw_deg",
    "gimbal_pitch_deg",
    "gimbal_roll_deg",
    "flight_yaw_deg",
    "flight_pitch_deg",
    "flight_roll_deg",
)
_YAW_FIELDS = ("gimbal_yaw_deg", "flight_yaw_deg")

ProgressCallback = Callable[[str, int, int], None]
"""Called after each rendered frame with (trajectory name, frames done, frames in all)."""


def stream_rng(seed: int, *labels: str) -> np.random.Generator:
    """An independent random stream for `labels` (e.g. "noise", trajectory name) under `seed`.

    Streams depend only on the seed and their labels, so adding or removing a trajectory does not
    change any other one.
    """
    return np.random.default_rng([seed, *(zlib.crc32(label.encode()) for label in labels)])


# --- the plan -----------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CameraGroup:
    """The camera of one v1 calibration file: its true and calibrated intrinsics."""

    key: str
    """The v1 calibration file name (e.g. `video_camera_16_9_calibration.json`)."""
    true: Intrinsics
    calibrated: Intrinsics


@dataclass(frozen=True, eq=False)
class VideoFiles:
    """The files of one video flight (paths relative to the capture folder) and its log's row times."""

    file: str
    srt: str
    flight_log: str
    fps: float
    log_times_s: FloatArray
    """(m,) row times, seconds from the first frame (negative before it)."""
    log_readings: DeviceReadings


@dataclass(frozen=True, eq=False)
class FlightPlan:
    """One trajectory flown: when, which files, what the device reports."""

    trajectory: PlannedTrajectory
    camera_key: str
    first_shot_local: datetime
    """Local time of the first photo or the video's first frame."""
    take_off_enu_m: FloatArray
    biases: FlightBiases
    shot_readings: DeviceReadings
    """The readings of every shot (for video frames: SRT position, log attitude at the frame's time)."""
    photo_files: tuple[str, ...]
    """One JPG per shot for photo trajectories; empty for videos."""
    video: VideoFiles | None

    def shot_time_local(self, index: int) -> datetime:
        return self.first_shot_local + timedelta(seconds=float(self.trajectory.shot_times_s[index]))

    def log_time_local(self, row: int) -> datetime:
        if self.video is None:
            raise ValueError(f"{self.trajectory.name} is a photo trajectory: it has no flight log")
        return self.first_shot_local + timedelta(seconds=float(self.video.log_times_s[row]))

    @property
    def end_local(self) -> datetime:
        """When the flight's record ends (the last photo, or the log's last row)."""
        if self.video is None:
            return self.shot_time_local(len(self.trajectory.shot_times_s) - 1)
        return self.log_time_local(len(self.video.log_times_s) - 1)


@dataclass(frozen=True, eq=False)
class CapturePlan:
    """Everything a capture will contain, before any pixel is rendered."""

    config: SynthConfig
    world: World
    cameras: dict[str, CameraGroup]
    flights: tuple[FlightPlan, ...]

    @property
    def frame_count(self) -> int:
        return sum(len(f.trajectory.shot_times_s) for f in self.flights)


def _camera_group(config: SynthConfig, trajectory: PlannedTrajectory) -> CameraGroup:
    metadata = trajectory.metadata
    key = v1_calibration_name(metadata.capture_mode, metadata.aspect_ratio, metadata.lens_type)
    truth = true_intrinsics(metadata.lens_type, *metadata.resolution)
    calibrated = calibrated_intrinsics(truth, config.calibration_error, stream_rng(config.seed, "calibration", key))
    return CameraGroup(key=key, true=truth, calibrated=calibrated)


def _take_off(world: World, shots: CameraStates) -> FloatArray:
    x, y = shots.position_enu_m[0, :2]
    return np.array([x, y, float(world.height_at(x, y))])


def _interpolate_attitude(readings: DeviceReadings, times_s: FloatArray, at_s: FloatArray) -> dict[str, FloatArray]:
    """The attitude fields of `readings` (taken at `times_s`) at instants `at_s`, yaws on the circle."""
    out = {}
    for name in _ATTITUDE_FIELDS:
        series = getattr(readings, name)
        if name in _YAW_FIELDS:
            out[name] = wrap_deg(np.interp(at_s, times_s, np.unwrap(series, period=360.0)))
        else:
            out[name] = np.interp(at_s, times_s, series)
    return out


def _select(readings: DeviceReadings, rows: NDArray[np.int64]) -> DeviceReadings:
    return DeviceReadings(**{name: value[rows] for name, value in vars(readings).items()})


def _plan_flight(
    config: SynthConfig, world: World, trajectory: PlannedTrajectory, key: str, start: datetime, file_number: int
) -> FlightPlan:
    rng = stream_rng(config.seed, "noise", trajectory.name)
    biases = draw_flight_biases(config.noise, rng)
    shots = trajectory.shots
    take_off = _take_off(world, shots)
    folder = trajectory.name
    if not trajectory.is_video:
        first = start + timedelta(seconds=LOG_MARGIN_S)
        readings = simulate_device(shots, take_off, config.origin, config.noise, biases, rng)
        names = tuple(
            f"{folder}/{dji_photo_name(first + timedelta(seconds=float(t)), file_number + i)}"
            for i, t in enumerate(trajectory.shot_times_s)
        )
        return FlightPlan(trajectory, key, first, take_off, biases, readings, names, None)

    fps = config.preset.video_fps
    frames = len(trajectory.shot_times_s)
    margin_rows = round(LOG_MARGIN_S * LOG_RATE_HZ)
    end_rows = int(np.ceil(frames / fps * LOG_RATE_HZ)) + margin_rows
    log_times = np.arange(-margin_rows, end_rows + 1) / LOG_RATE_HZ
    # One device sample per distinct instant of the SRT cues and the log rows together.
    instants, inverse = np.unique(
        np.round(np.concatenate([trajectory.shot_times_s, log_times]), 9), return_inverse=True
    )
    readings = simulate_device(trajectory.path.states(instants), take_off, config.origin, config.noise, biases, rng)
    log_readings = _select(readings, inverse[frames:])
    frame_readings = replace(
        _select(readings, inverse[:frames]), **_interpolate_attitude(log_readings, log_times, trajectory.shot_times_s)
    )
    first = start + timedelta(seconds=LOG_MARGIN_S)
    stem = dji_photo_name(first, file_number)[: -len(".JPG")]
    log_start = first + timedelta(seconds=float(log_times[0]))
    video = VideoFiles(
        file=f"{folder}/{stem}.MP4",
        srt=f"{folder}/{stem}.SRT",
        flight_log=f"{FLIGHT_LOG_FOLDER}/DJIFlightRecord_{log_start:%Y-%m-%d}_[{log_start:%H-%M-%S}].csv",
        fps=fps,
        log_times_s=log_times,
        log_readings=log_readings,
    )
    return FlightPlan(trajectory, key, first, take_off, biases, frame_readings, (), video)


def plan_capture(config: SynthConfig, world: World | None = None) -> CapturePlan:
    """Plan a capture: the world, every trajectory, the cameras, the timeline, names and device readings.

    `world` may be passed when it was already built with `make_world(config.seed, config.preset.size_m)`.
    """
    preset = config.preset
    world = world or make_world(config.seed, preset.size_m)
    cameras: dict[str, CameraGroup] = {}
    flights: list[FlightPlan] = []
    start, file_number = config.start_time, 1
    for request in preset.trajectories:
        trajectory = plan_trajectory(
            world,
            request.name,
            request.frames,
            preset.width,
            preset.timing,
            stream_rng(config.seed, "path", request.name),
        )
        group = _camera_group(config, trajectory)
        cameras.setdefault(group.key, group)
        flight = _plan_flight(config, world, trajectory, group.key, start, file_number)
        flights.append(flight)
        file_number += len(flight.photo_files) or 1
        start = (flight.end_local + timedelta(seconds=FLIGHT_GAP_S)).replace(microsecond=0)
    if file_number > 10_000:
        raise ValueError(f"a capture holds at most 9999 DJI files, this one needs {file_number - 1}")
    return CapturePlan(config=config, world=world, cameras=cameras, flights=tuple(flights))


# --- rendering ------------------------------------------------------------------------------------------

_worker_world: World | None = None


def _init_worker(seed: int, size_m: float) -> None:
    global _worker_world
    _worker_world = make_world(seed, size_m)


def _render_job(job: tuple[FloatArray, Intrinsics, RenderOptions]) -> tuple[ImageArray, float]:
    if _worker_world is None:
        raise RuntimeError("render worker used before its world was built")
    started = time.process_time()
    image = render(_worker_world, job[0], job[1], job[2])
    return image, time.process_time() - started


def _rendered_frames(plan: CapturePlan) -> Generator[tuple[ImageArray, float], None, None]:
    """(image, render CPU seconds) of every shot of every flight, in capture order."""
    options = plan.config.render
    jobs = [
        (pose, plan.cameras[flight.camera_key].true, options)
        for flight in plan.flights
        for pose in flight.trajectory.shots.world_from_cam
    ]
    if plan.config.workers == 1:
        for pose, intrinsics, job_options in jobs:
            started = time.process_time()
            yield render(plan.world, pose, intrinsics, job_options), time.process_time() - started
        return
    initargs = (plan.config.seed, plan.config.preset.size_m)
    pool = ProcessPoolExecutor(plan.config.workers, initializer=_init_worker, initargs=initargs)
    try:
        yield from pool.map(_render_job, jobs)
    finally:  # a capture cut off must not wait for the frames still queued
        pool.shutdown(wait=True, cancel_futures=True)


# --- writing --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StageTimings:
    """Wall-clock seconds per stage of `write_capture` (render: time this process waited for frames)."""

    world_s: float
    plan_s: float
    render_s: float
    encode_s: float
    """H.264 encoding of the videos and JPEG writing of the photos."""
    write_s: float
    """SRT, flight logs, calibration files, metadata, ground truth and the final rename."""
    render_cpu_s: float
    """CPU seconds the renders took, summed over the render processes."""
    workers: int

    @property
    def total_s(self) -> float:
        return self.world_s + self.plan_s + self.render_s + self.encode_s + self.write_s


class _Stopwatch:
    """Accumulates wall-clock seconds per stage name."""

    def __init__(self) -> None:
        stages = ("world", "plan", "render", "encode", "write", "render_cpu")
        self.seconds: dict[str, float] = dict.fromkeys(stages, 0.0)

    @contextlib.contextmanager
    def measure(self, stage: str) -> Iterator[None]:
        started = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] += time.perf_counter() - started

    def timings(self, workers: int) -> StageTimings:
        s = self.seconds
        return StageTimings(s["world"], s["plan"], s["render"], s["encode"], s["write"], s["render_cpu"], workers)


@dataclass(frozen=True)
class CaptureResult:
    out_dir: Path
    frame_count: int
    trajectories: tuple[str, ...]
    timings: StageTimings


class _VideoEncoder:
    """H.264 MP4 through PyAV, frames at i / fps, `creation_time` set (bytes deterministic)."""

    def __init__(self, path: Path, width: int, height: int, fps: float, creation_utc: datetime, crf: int) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.container = av.open(str(path), mode="w", format="mp4")
        self.container.metadata["creation_time"] = f"{creation_utc:%Y-%m-%dT%H:%M:%S}.{creation_utc:%f}Z"
        self.stream = self.container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
        self.stream.width, self.stream.height, self.stream.pix_fmt = width, height, "yuv420p"
        # libx264's macroblock-tree rate control gives different bytes from run to run on these frames
        # (even single-threaded), so it is off; one thread keeps the bytes independent of the machine.
        self.stream.options = {"crf": str(crf), "preset": "veryfast", "threads": "1", "x264-params": "mbtree=0"}

    def add(self, image: ImageArray) -> None:
        for packet in self.stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")):
            self.container.mux(packet)

    def close(self) -> None:
        for packet in self.stream.encode():
            self.container.mux(packet)
        self.container.close()


def _photo_tags(flight: FlightPlan, index: int, intrinsics: Intrinsics) -> PhotoTags:
    r = flight.shot_readings
    return PhotoTags(
        latitude_deg=float(r.latitude_deg[index]),
        longitude_deg=float(r.longitude_deg[index]),
        absolute_altitude_m=float(r.absolute_altitude_m[index]),
        relative_altitude_m=float(r.relative_altitude_m[index]),
        gimbal_yaw_deg=float(r.gimbal_yaw_deg[index]),
        gimbal_pitch_deg=float(r.gimbal_pitch_deg[index]),
        gimbal_roll_deg=float(r.gimbal_roll_deg[index]),
        flight_yaw_deg=float(r.flight_yaw_deg[index]),
        flight_pitch_deg=float(r.flight_pitch_deg[index]),
        flight_roll_deg=float(r.flight_roll_deg[index]),
        timestamp=flight.shot_time_local(index),
        focal_length_mm=round(physical_focal_length_mm(intrinsics), 2),
        focal_length_35mm_mm=round(focal_length_35mm_mm(intrinsics)),
    )


def _write_srt(out: Path, flight: FlightPlan, video: VideoFiles, intrinsics: Intrinsics) -> None:
    r = flight.shot_readings
    frames = [
        SrtFrame(
            time_s=float(t),
            timestamp=flight.shot_time_local(i),
            latitude_deg=float(r.latitude_deg[i]),
            longitude_deg=float(r.longitude_deg[i]),
            relative_altitude_m=float(r.relative_altitude_m[i]),
            absolute_altitude_m=float(r.absolute_altitude_m[i]),
            focal_length_35mm_mm=round(focal_length_35mm_mm(intrinsics), 2),
        )
        for i, t in enumerate(flight.trajectory.shot_times_s)
    ]
    write_srt(out / video.srt, frames, frame_duration_s=1.0 / video.fps)


def _write_flight_log(out: Path, flight: FlightPlan, video: VideoFiles) -> None:
    r = video.log_readings
    video_end_s = len(flight.trajectory.shot_times_s) / video.fps - 1e-9
    rows = [
        FlightLogRow(
            time=flight.log_time_local(k),
            latitude_deg=float(r.latitude_deg[k]),
            longitude_deg=float(r.longitude_deg[k]),
            height_m=float(r.relative_altitude_m[k]),
            altitude_m=float(r.absolute_altitude_m[k]),
            flight_pitch_deg=float(r.flight_pitch_deg[k]),
            flight_roll_deg=float(r.flight_roll_deg[k]),
            flight_yaw_deg=float(r.flight_yaw_deg[k]),
            gimbal_pitch_deg=float(r.gimbal_pitch_deg[k]),
            gimbal_roll_deg=float(r.gimbal_roll_deg[k]),
            gimbal_yaw_deg=float(r.gimbal_yaw_deg[k]),
            is_video=bool(0.0 <= t < video_end_s),
        )
        for k, t in enumerate(video.log_times_s)
    ]
    write_flight_log(out / video.flight_log, rows)


def _write_documents(out: Path, plan: CapturePlan) -> None:
    metadata = {flight.trajectory.name: v1_metadata_entry(flight.trajectory.metadata) for flight in plan.flights}
    atomic_write_text(out / METADATA_NAME, jsonio.dumps(metadata, METADATA_NAME, indent=4) + "\n")
    for key, group in plan.cameras.items():
        write_v1_calibration(out / key, group.calibrated)
    atomic_write_text(out / GROUND_TRUTH_NAME, dump_document(ground_truth_document(plan), GROUND_TRUTH_NAME, indent=1))


def _write_files(plan: CapturePlan, out: Path, clock: _Stopwatch, progress: ProgressCallback | None) -> None:
    with contextlib.closing(_rendered_frames(plan)) as frames:
        done = 0
        for flight in plan.flights:
            done = _write_flight(plan, flight, out, frames, clock, progress, done)


def _write_flight(
    plan: CapturePlan,
    flight: FlightPlan,
    out: Path,
    frames: Iterator[tuple[ImageArray, float]],
    clock: _Stopwatch,
    progress: ProgressCallback | None,
    done: int,
) -> int:
    """Render and write one flight's files; returns the frames done in the capture so far."""
    intrinsics = plan.cameras[flight.camera_key].true
    video = flight.video
    encoder = None
    if video is not None:
        creation_utc = flight.first_shot_local - timedelta(minutes=plan.config.utc_offset_minutes)
        encoder = _VideoEncoder(
            out / video.file, intrinsics.width, intrinsics.height, video.fps, creation_utc, plan.config.video_crf
        )
    for index in range(len(flight.trajectory.shot_times_s)):
        with clock.measure("render"):
            image, cpu_s = next(frames)
        clock.seconds["render_cpu"] += cpu_s
        with clock.measure("encode"):
            if encoder is not None:
                encoder.add(image)
            else:
                tags = _photo_tags(flight, index, intrinsics)
                write_dji_jpeg(out / flight.photo_files[index], image, tags, quality=plan.config.jpeg_quality)
        done += 1
        if progress is not None:
            progress(flight.trajectory.name, done, plan.frame_count)
    if encoder is not None and video is not None:
        with clock.measure("encode"):
            encoder.close()
        with clock.measure("write"):
            _write_srt(out, flight, video, intrinsics)
            _write_flight_log(out, flight, video)
    return done


def _check_target(out_dir: Path, overwrite: bool) -> None:
    """A new or empty folder, or with `overwrite` an earlier capture (its ground truth marks it) and nothing else."""
    if out_dir.exists() and not out_dir.is_dir():
        raise NotADirectoryError(f"output {out_dir} exists and is not a folder")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not overwrite:
        raise FileExistsError(f"output folder {out_dir} exists and is not empty (pass --overwrite to replace it)")
    check_output_folder(out_dir, [], (GROUND_TRUTH_NAME,), "pivot synth")


def _move_into_place(staging: Path, out_dir: Path) -> None:
    if out_dir.exists():
        retired = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old-", dir=out_dir.parent))
        os.replace(out_dir, retired)
        os.replace(staging, out_dir)
        shutil.rmtree(retired)
    else:
        os.replace(staging, out_dir)


def write_capture(
    config: SynthConfig,
    out_dir: str | os.PathLike[str],
    overwrite: bool = False,
    progress: ProgressCallback | None = None,
) -> CaptureResult:
    """Simulate the capture `config` describes and write it to `out_dir` (see the module docstring).

    Raises:
        FileExistsError: `out_dir` exists, is not empty, and `overwrite` is False.
        NotADirectoryError: `out_dir` is a file.
        ValueError: a trajectory cannot be planned (e.g. too fast for its frame count).
    """
    out = Path(out_dir)
    _check_target(out, overwrite)
    clock = _Stopwatch()
    with clock.measure("world"):
        world = make_world(config.seed, config.preset.size_m)
    with clock.measure("plan"):
        plan = plan_capture(config, world)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        _write_files(plan, staging, clock, progress)
        with clock.measure("write"):
            _write_documents(staging, plan)
            _check_target(out, overwrite)
            _move_into_place(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return CaptureResult(
        out_dir=out,
        frame_count=plan.frame_count,
        trajectories=tuple(f.trajectory.name for f in plan.flights),
        timings=clock.timings(config.workers),
    )
