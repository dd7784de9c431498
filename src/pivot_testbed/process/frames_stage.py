"""Stage 1, frames: read each trajectory through its device adapter, sample videos, write the images.

Photos are taken as they are (hard-linked, else copied, byte for byte). Videos are sampled by camera
motion (a frame is kept when the camera moved `min_distance_m` or turned `min_rotation_deg`, geodesic,
since the last kept frame), optionally filtered for blur and capped, and the kept frames are decoded
once and written losslessly as PNG. Each frame records its source (file, video frame index, time).
"""

from __future__ import annotations

import io
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image

from pivot_testbed.capture.adapter import (
    AdapterOptions,
    CapturedFrame,
    Fallback,
    TrajectoryFiles,
    adapter_for,
    describe_fallbacks,
)
from pivot_testbed.capture.image_intrinsics import ImageIntrinsics, intrinsics_from_image
from pivot_testbed.capture.video import decode_frames, select_video_frames
from pivot_testbed.fsutil import atomic_write_bytes, link_or_copy
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.measured import check_altitudes, measured_poses, origin_from_reading
from pivot_testbed.process.outliers import trajectory_outliers
from pivot_testbed.process.raw_capture import RawCapture, RawTrajectory, load_calibration
from pivot_testbed.scene.enums import CaptureMode, IntrinsicsSource
from pivot_testbed.scene.model import CameraRecord, Frame, GeodeticOrigin, Intrinsics, Scene, Trajectory

IMAGES_DIR = "images"
Progress = Callable[[str, int, int], None]
"""progress(trajectory, done, total)"""


def _write_png(path: Path, rgb: np.ndarray) -> None:
    buffer = io.BytesIO()
    Image.fromarray(rgb).save(buffer, format="PNG", compress_level=1)
    atomic_write_bytes(path, buffer.getvalue())


def _image_size(frame: CapturedFrame) -> tuple[int, int]:
    """(width, height) of a photo (from its header) or of a video's frames; a file that cannot be read as
    one is a ValueError naming it."""
    if frame.video_frame_index is None:
        try:
            with Image.open(frame.source) as image:
                return image.size
        except OSError as error:
            raise ValueError(f"{frame.source}: cannot read the image's size ({error})") from None
    import av

    try:
        with av.open(str(frame.source)) as container:
            stream = container.streams.video[0]
            return stream.codec_context.width, stream.codec_context.height
    except (OSError, av.FFmpegError) as error:
        raise ValueError(f"{frame.source}: cannot read the video's frame size ({error})") from None


def _calibration(
    trajectory: RawTrajectory, chosen: list[CapturedFrame], root: Path, from_image: ImageIntrinsics | None
) -> tuple[Intrinsics, CameraRecord]:
    """The trajectory's calibration and its record, after checking the size of every chosen image (each video
    once).

    All of one size: `load_calibration` (a calibration file at another size of the same aspect ratio is rescaled;
    another aspect ratio is its error). Sizes that differ among the images: one camera cannot describe them, so
    an error naming each file that is not the trajectory's common size, so that a photo at half size is named
    here rather than failing later inside COLMAP.
    """
    sizes: dict[Path, tuple[int, int]] = {}
    for frame in chosen:
        if frame.source not in sizes:
            sizes[frame.source] = _image_size(frame)
    distinct = set(sizes.values())
    if len(distinct) == 1:
        return load_calibration(trajectory, distinct.pop(), from_image)
    expected = Counter(sizes.values()).most_common(1)[0][0]
    wrong = [(path, size) for path, size in sizes.items() if size != expected]
    listing = ", ".join(f"{path.relative_to(root)} is {w}x{h}" for path, (w, h) in wrong[:5])
    camera = trajectory.calibration_file or "the camera its images' tags give"
    raise ValueError(
        f"trajectory {trajectory.name!r}: {len(wrong)} of its {len(sizes)} image files are not the size of the "
        f"others ({expected[0]}x{expected[1]}), and a trajectory has one camera ({camera}): {listing}"
        + (" ..." if len(wrong) > 5 else "")
    )


def _select(
    trajectory: RawTrajectory, captured: list[CapturedFrame], origin: GeodeticOrigin, config: ProcessConfig
) -> list[CapturedFrame]:
    """Photos: all. Videos: the frames the motion, blur and cap rules keep."""
    if trajectory.metadata.capture_mode is CaptureMode.PHOTOS:
        return captured
    names = [f"{trajectory.name}: {f.source.name} frame {f.video_frame_index}" for f in captured]
    poses = measured_poses(
        [f.raw for f in captured],
        names,
        origin,
        config.yaw_source,
        config.default_horizontal_accuracy_m,
        config.default_vertical_accuracy_m,
        config.takeoff_height_m,
    )
    world_from_cam = np.array([p.matrix for p in poses])
    keep = select_video_frames(
        captured,
        world_from_cam,
        min_distance_m=config.min_distance_m,
        min_rotation_deg=config.min_rotation_deg,
        blur_threshold=config.blur_threshold,
        max_frames=config.max_frames_per_trajectory,
    )
    return [captured[i] for i in keep]


def _origin_frame(trajectory: RawTrajectory, captured: list[CapturedFrame], config: ProcessConfig) -> CapturedFrame:
    """The frame the scene's origin is placed at: the trajectory's first whose reading is not a gross outlier
    (`process.outliers`; a fix 1,000 km off would tilt the whole ENU world), else its first."""
    names = [
        f"{f.source.name}" if f.video_frame_index is None else f"{f.source.name} frame {f.video_frame_index}"
        for f in captured
    ]
    outliers = trajectory_outliers(
        names,
        [f.raw for f in captured],
        [f.timestamp for f in captured],
        trajectory.metadata.capture_device,
        config.default_horizontal_accuracy_m,
        config.default_vertical_accuracy_m,
        config.takeoff_height_m,
    )
    rejected = {o.frame for o in outliers}
    return next((f for f, name in zip(captured, names, strict=True) if name not in rejected), captured[0])


def _write_images(scene_dir: Path, name: str, chosen: list[CapturedFrame], progress: Progress | None) -> list[str]:
    """Write the chosen frames under images/<trajectory>/; returns their paths relative to the scene."""
    folder = Path(IMAGES_DIR) / name
    relative: list[str] = []
    videos: dict[Path, list[tuple[int, int]]] = {}
    for position, frame in enumerate(chosen):
        if frame.video_frame_index is None:
            path = folder / frame.source.name
            link_or_copy(frame.source, scene_dir / path)
            relative.append(path.as_posix())
            if progress:
                progress(name, position + 1, len(chosen))
        else:
            relative.append((folder / f"{position:05d}.png").as_posix())
            videos.setdefault(frame.source, []).append((frame.video_frame_index, position))
    done = len(chosen) - sum(len(v) for v in videos.values())
    for video, wanted in videos.items():
        positions = dict(wanted)
        for index, rgb in decode_frames(video, sorted(positions)):
            _write_png(scene_dir / relative[positions[index]], rgb)
            done += 1
            if progress:
                progress(name, done, len(chosen))
    return relative


def _scene_origin(read: list[tuple[RawTrajectory, TrajectoryFiles]], config: ProcessConfig) -> GeodeticOrigin:
    """The origin the files state (the first trajectory that states one: a generic CSV's ENU origin), else the
    position of the first trajectory's first frame that is not a gross outlier (`_origin_frame`)."""
    for _, files in read:
        if files.origin is not None:
            return files.origin
    trajectory, files = read[0]
    first = _origin_frame(trajectory, files.frames, config)
    return origin_from_reading(first.raw, f"{trajectory.name}: {first.source.name}", config.takeoff_height_m)


def run_frames_stage(
    raw: RawCapture, scene_dir: Path, scene_name: str, config: ProcessConfig, progress: Progress | None = None
) -> tuple[Scene, list[str]]:
    """Read, sample and write every trajectory; returns the scene (no poses yet) and warnings."""
    options = AdapterOptions(
        yaw_source=config.yaw_source,
        max_clock_offset_s=config.max_clock_offset_s,
        utc_offset_hours=config.utc_offset_hours,
        flight_logs=raw.flight_logs,
    )
    warnings: list[str] = []
    unknown = list(raw.unrecognised)
    fallbacks: list[tuple[str, Fallback]] = []
    read: list[tuple[RawTrajectory, TrajectoryFiles]] = []
    problems: list[str] = []
    for trajectory in raw.trajectories:
        assert trajectory.metadata.capture_device is not None  # read_raw_capture fills it in
        try:
            adapter = adapter_for(trajectory.metadata.capture_device)
            files = adapter.read_trajectory(trajectory.folder, trajectory.name, trajectory.metadata, options)
            if not files.frames:
                raise ValueError(f"{trajectory.folder}: trajectory {trajectory.name!r} has no frames")
        except ValueError as error:  # every trajectory's problem in one error, not one per run
            problems.append(str(error))
            continue
        unknown.extend(files.unrecognised)
        fallbacks.extend((trajectory.name, fallback) for fallback in files.fallbacks)
        read.append((trajectory, files))
    if problems:
        if len(problems) == 1:
            raise ValueError(problems[0])
        raise ValueError(f"{len(problems)} trajectories cannot be read:" + "".join(f"\n  {p}" for p in problems))
    if unknown:
        listing = ", ".join(str(p.relative_to(raw.root)) for p in unknown)
        warnings.append(f"{len(unknown)} file(s) not recognised and ignored: {listing}")
    said = describe_fallbacks(fallbacks)
    if said is not None:
        warnings.append(said)

    check_altitudes([(t.name, [f.raw for f in files.frames]) for t, files in read], config.takeoff_height_m)
    origin = _scene_origin(read, config)
    planned = []  # every trajectory's frames chosen and sizes checked before any image is written
    for trajectory, files in read:
        chosen = _select(trajectory, files.frames, origin, config)
        from_image = None if files.camera is None else intrinsics_from_image(files.camera)
        calibration, camera = _calibration(trajectory, chosen, raw.root, from_image)
        if files.camera is not None:
            camera = camera.model_copy(update={"make": files.camera.make, "model": files.camera.model})
        planned.append((trajectory, chosen, calibration, camera))
    trajectories = []
    for trajectory, chosen, calibration, camera in planned:
        images = _write_images(scene_dir, trajectory.name, chosen, progress)
        frames = [
            Frame(
                id=f"{trajectory.name}/{position:04d}",
                image=image,
                timestamp=frame.timestamp,
                source_file=frame.source.relative_to(raw.root).as_posix(),
                source_index=frame.video_frame_index if frame.video_frame_index is not None else position,
                source_time_s=frame.video_time_s,
                raw=frame.raw,
            )
            for position, (frame, image) in enumerate(zip(chosen, images, strict=True))
        ]
        trajectories.append(
            Trajectory(
                name=trajectory.name,
                metadata=trajectory.metadata,
                intrinsics={IntrinsicsSource.CALIBRATED: calibration},
                camera=camera,
                frames=frames,
            )
        )
    scene = Scene(name=scene_name, origin=origin, yaw_source=config.yaw_source, trajectories=trajectories)
    return scene, warnings
