"""Video files: probing frame times, choosing frames to keep, decoding the chosen ones.

Frames are numbered 0, 1, ... in presentation order (the order a decoder returns them). A frame's time
is its presentation timestamp in seconds, measured from the first frame's (so the first frame is at
0): the timeline a DJI SRT's cue times and an embedded telemetry track's sample times refer to.

Choosing frames (`select_video_frames`, what ``pivot process`` calls) is three steps: motion sampling, a
pure function of the camera poses (`sample_by_motion`); optionally dropping blurry frames among the kept
ones, by the variance of the Laplacian (`laplacian_variance`) against an absolute threshold and / or
relative to the median of the kept frames (`reject_blurry`); and optionally a cap, evenly spaced over
what is left (`cap_evenly`). Only `probe_video`, `frame_sharpness` and `decode_frames` touch the files,
through PyAV (FFmpeg), each in one sequential pass over a video.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import cv2
import numpy as np
from numpy.typing import NDArray

from pivot_testbed.capture.adapter import CapturedFrame
from pivot_testbed.geometry.rotations import geodesic_angle_deg

FloatArray = NDArray[np.float64]
IndexArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class VideoInfo:
    """What a video container says about its (first) video stream.

    Attributes:
        path: the file.
        frame_times_s: (n,) presentation time of each frame, seconds from the first frame, increasing.
        fps: the stream's average frame rate, frames per second.
        width, height: frame size, pixels.
        creation_time: the container's ``creation_time`` tag as a UTC datetime, None when absent.
            Which instant it marks (start or end of the recording) depends on the device.
    """

    path: Path
    frame_times_s: FloatArray
    fps: float
    width: int
    height: int
    creation_time: datetime | None

    @property
    def frame_count(self) -> int:
        return len(self.frame_times_s)

    @property
    def duration_s(self) -> float:
        """From the first frame's start to the last frame's end (its time plus one frame at `fps`)."""
        return float(self.frame_times_s[-1]) + 1.0 / self.fps


def probe_video(path: str | os.PathLike[str]) -> VideoInfo:
    """Read the frame times of a video by demuxing its packets (no decoding), and its container tags.

    Raises:
        ValueError: naming the file, when it cannot be opened, has no video stream or no frame, a packet
            has no presentation timestamp, or two frames share one.
    """
    path = Path(path)
    try:
        with av.open(str(path)) as container:
            if not container.streams.video:
                raise ValueError(f"{path}: no video stream")
            stream = container.streams.video[0]
            pts = [packet.pts for packet in container.demux(stream) if packet.size > 0]
            creation = container.metadata.get("creation_time") or stream.metadata.get("creation_time")
            rate, time_base = stream.average_rate, stream.time_base
            width, height = stream.codec_context.width, stream.codec_context.height
    except av.FFmpegError as exc:
        raise ValueError(f"{path}: cannot read the video ({exc})") from exc
    if not pts:
        raise ValueError(f"{path}: the video stream has no frame")
    if any(p is None for p in pts):
        raise ValueError(f"{path}: a video packet has no presentation timestamp")
    if time_base is None or not rate:
        raise ValueError(f"{path}: the video stream states no time base or frame rate")
    ticks = np.sort(np.array(pts, dtype=np.int64))
    if np.any(np.diff(ticks) == 0):
        raise ValueError(f"{path}: two video frames share one presentation timestamp")
    base = Fraction(time_base)
    times = (ticks - ticks[0]) * base.numerator / base.denominator  # one rounding: the tick count is exact
    times.flags.writeable = False
    return VideoInfo(
        path=path,
        frame_times_s=times,
        fps=float(Fraction(rate)),
        width=int(width),
        height=int(height),
        creation_time=None if creation is None else _creation_time(path, creation),
    )


def _creation_time(path: Path, text: str) -> datetime:
    try:
        stamp = datetime.fromisoformat(text.strip())
    except ValueError:
        raise ValueError(f"{path}: creation_time is not an ISO 8601 time: {text!r}") from None
    return stamp.replace(tzinfo=UTC) if stamp.tzinfo is None else stamp.astimezone(UTC)


def decode_frames(video: str | os.PathLike[str], indices: Sequence[int]) -> Iterator[tuple[int, NDArray[np.uint8]]]:
    """Yield ``(index, rgb)`` for the frames at ``indices`` (increasing), decoding the video once, in order.

    ``rgb`` is an (height, width, 3) uint8 array. Decoding stops after the last wanted frame.

    Raises:
        ValueError: indices not strictly increasing or negative, the file unreadable, or the video
            ending before the last wanted frame (naming how many frames it has).
    """
    path = Path(video)
    wanted = np.asarray(indices, dtype=np.int64)
    if wanted.ndim != 1 or np.any(wanted < 0) or np.any(np.diff(wanted) <= 0):
        raise ValueError("frame indices must be non-negative and strictly increasing")
    if len(wanted) == 0:
        return
    position = 0
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            for index, frame in enumerate(container.decode(stream)):
                if index == wanted[position]:
                    yield index, np.asarray(frame.to_ndarray(format="rgb24"), dtype=np.uint8)
                    position += 1
                    if position == len(wanted):
                        return
    except av.FFmpegError as exc:
        raise ValueError(f"{path}: cannot decode the video ({exc})") from exc
    raise ValueError(f"{path}: frame {wanted[position]} asked for, but the video decodes to fewer frames")


# --- sampling -----------------------------------------------------------------------------------------


def sample_by_motion(
    positions_m: NDArray[np.floating[Any]],
    rotations: NDArray[np.floating[Any]],
    min_distance_m: float = 0.3,
    min_rotation_deg: float = 10.0,
) -> IndexArray:
    """Indices of the frames to keep so that consecutive kept frames differ by enough camera motion.

    The first frame is kept; frame i is kept when, since the LAST KEPT frame, the camera centre moved
    at least ``min_distance_m`` (Euclidean) OR the camera turned at least ``min_rotation_deg``
    (geodesic angle between the rotations, so every direction of turn counts alike: a pitch down
    triggers exactly as a pitch up or a yaw of the same angle).

    Args:
        positions_m: (N, 3) camera centres, metres (any Cartesian world frame, e.g. ENU).
        rotations: (N, 3, 3) world-from-camera rotations in the same world frame.
        min_distance_m: translation threshold, metres, >= 0.
        min_rotation_deg: rotation threshold, degrees, >= 0.

    Returns:
        (K,) increasing int64 frame indices, K >= 1 (empty only for N = 0).
    """
    positions = np.asarray(positions_m, dtype=np.float64)
    matrices = np.asarray(rotations, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 3 or matrices.shape != (len(positions), 3, 3):
        shapes = f"{positions.shape} and {matrices.shape}"
        raise ValueError(f"expected (N, 3) positions and (N, 3, 3) rotations, got {shapes}")
    if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(matrices))):
        raise ValueError("positions and rotations must be finite")
    if min_distance_m < 0 or min_rotation_deg < 0:
        raise ValueError("the motion thresholds must be >= 0")
    if len(positions) == 0:
        return np.zeros(0, dtype=np.int64)
    kept = [0]
    for i in range(1, len(positions)):
        last = kept[-1]
        moved = float(np.linalg.norm(positions[i] - positions[last]))
        turned = float(geodesic_angle_deg(matrices[last], matrices[i]))
        if moved >= min_distance_m or turned >= min_rotation_deg:
            kept.append(i)
    return np.asarray(kept, dtype=np.int64)


def laplacian_variance(rgb: NDArray[np.uint8]) -> float:
    """Sharpness of an image: the variance of the Laplacian of its grey levels (OpenCV, 3x3 kernel).

    Larger is sharper; the value depends on the content and the resolution, so compare it only
    between frames of one video (see `reject_blurry`).
    """
    grey = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    return float(cv2.Laplacian(grey, cv2.CV_64F).var())


def frame_sharpness(video: str | os.PathLike[str], indices: Sequence[int]) -> FloatArray:
    """`laplacian_variance` of the frames at ``indices`` (increasing), decoding the video once."""
    return np.array([laplacian_variance(rgb) for _, rgb in decode_frames(video, indices)], dtype=np.float64)


def reject_blurry(sharpness: NDArray[np.floating[Any]], min_ratio_to_median: float = 0.5) -> NDArray[np.bool_]:
    """Which frames are sharp enough: a (N,) mask, True where ``sharpness >= ratio * median(sharpness)``.

    The threshold is relative to the median over the frames given (those of one video, usually the
    ones `sample_by_motion` kept), so it adapts to the scene's texture and the video's resolution: the
    default drops frames with less than half the typical Laplacian variance (motion blur, defocus).
    """
    values = np.asarray(sharpness, dtype=np.float64)
    if values.ndim != 1 or not np.all(np.isfinite(values)) or np.any(values < 0):
        raise ValueError("sharpness must be a 1-D array of finite values >= 0")
    if not 0 <= min_ratio_to_median <= 1:
        raise ValueError(f"min_ratio_to_median must be in [0, 1], got {min_ratio_to_median}")
    if len(values) == 0:
        return np.zeros(0, dtype=np.bool_)
    return values >= min_ratio_to_median * float(np.median(values))


def cap_evenly(indices: NDArray[np.integer[Any]], max_frames: int) -> IndexArray:
    """At most ``max_frames`` of ``indices``, evenly spaced over them (the first and last are kept)."""
    kept = np.asarray(indices, dtype=np.int64)
    if max_frames < 1:
        raise ValueError(f"max_frames must be >= 1, got {max_frames}")
    if len(kept) <= max_frames:
        return kept
    if max_frames == 1:
        return kept[:1]
    positions = np.round(np.linspace(0, len(kept) - 1, max_frames)).astype(np.int64)
    return kept[positions]


def select_video_frames(
    frames: Sequence[CapturedFrame],
    world_from_cam: NDArray[np.floating[Any]],
    *,
    min_distance_m: float = 0.3,
    min_rotation_deg: float = 10.0,
    blur_threshold: float | None = None,
    blur_ratio_to_median: float | None = None,
    max_frames: int | None = None,
) -> IndexArray:
    """Indices into ``frames`` (the video frames of one trajectory, in capture order) of the frames to keep.

    1. `sample_by_motion` on the poses (``min_distance_m``, ``min_rotation_deg``), across the whole
       trajectory (a new video continues from the last frame kept in the previous one);
    2. when ``blur_threshold`` is given, the kept frames whose `laplacian_variance` is below it are dropped;
       when ``blur_ratio_to_median`` is given, those below that fraction of the kept frames' median
       (`reject_blurry`); each video is decoded once for this;
    3. when ``max_frames`` is given, `cap_evenly`.

    Args:
        frames: video frames as a device adapter returns them (``video_frame_index`` set).
        world_from_cam: (N, 4, 4) camera-to-world poses of the frames (any metric world frame).

    Raises:
        ValueError: a frame is not a video frame, the shapes disagree, or no frame is sharp enough.
    """
    poses = np.asarray(world_from_cam, dtype=np.float64)
    if poses.shape != (len(frames), 4, 4):
        raise ValueError(f"expected ({len(frames)}, 4, 4) poses for {len(frames)} frames, got {poses.shape}")
    kept = sample_by_motion(poses[:, :3, 3], poses[:, :3, :3], min_distance_m, min_rotation_deg)
    if blur_threshold is not None or blur_ratio_to_median is not None:
        sharpness = _sharpness([frames[i] for i in kept])
        sharp = np.ones(len(kept), dtype=np.bool_)
        if blur_threshold is not None:
            sharp &= sharpness >= blur_threshold
        if blur_ratio_to_median is not None:
            sharp &= reject_blurry(sharpness, blur_ratio_to_median)
        if not np.any(sharp):
            best = float(sharpness.max()) if len(sharpness) else math.nan
            raise ValueError(
                f"{frames[0].source}: all {len(kept)} frames kept by motion are too blurry (sharpest: variance of "
                f"the Laplacian {best:.1f}; blur_threshold={blur_threshold}, blur_ratio_to_median="
                f"{blur_ratio_to_median})"
            )
        kept = kept[sharp]
    return kept if max_frames is None else cap_evenly(kept, max_frames)


def _sharpness(frames: Sequence[CapturedFrame]) -> FloatArray:
    """`laplacian_variance` of each frame, decoding each video once."""
    by_video: dict[Path, list[tuple[int, int]]] = {}
    for position, frame in enumerate(frames):
        if frame.video_frame_index is None:
            raise ValueError(f"{frame.source}: not a video frame (frame selection is for videos)")
        by_video.setdefault(frame.source, []).append((frame.video_frame_index, position))
    sharpness = np.zeros(len(frames))
    for video, wanted in by_video.items():
        wanted.sort()
        values = frame_sharpness(video, [index for index, _ in wanted])
        sharpness[[position for _, position in wanted]] = values
    return sharpness
