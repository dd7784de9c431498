"""Small DJI-like captures for the adapter tests: H.264 videos (PyAV), SRTs, flight logs, patched photos."""

from __future__ import annotations

import struct
from collections.abc import Callable
from datetime import datetime, timedelta
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
from numpy.typing import NDArray

from pivot_testbed.synth.formats import FlightLogRow, PhotoTags, SrtFrame
from pivot_testbed.synth.formats.dji_jpeg import XMP_HEADER

Image = NDArray[np.uint8]

LOCAL_START = datetime(2026, 12, 13, 10, 15, 0)
"""Local (aircraft) time of the first frame of the synthetic videos."""
UTC_OFFSET_H = 1.0
"""The synthetic aircraft's clock is UTC+1."""
LATITUDE, LONGITUDE = 46.5, 7.25


def grey_frame(index: int, size: tuple[int, int] = (64, 48)) -> Image:
    """A flat frame whose grey level (8 * index mod 256) identifies it after compression."""
    width, height = size
    return np.full((height, width, 3), (8 * index) % 256, dtype=np.uint8)


def write_video(
    path: Path,
    frames: int,
    fps: Fraction,
    *,
    creation_time: datetime | None = None,
    image: Callable[[int], Image] = grey_frame,
) -> Path:
    """An H.264 MP4 of ``frames`` frames at ``fps`` (frame i has pts i / fps), near-lossless (crf 1)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    first = image(0)
    with av.open(str(path), "w") as container:
        if creation_time is not None:
            container.metadata["creation_time"] = creation_time.strftime("%Y-%m-%dT%H:%M:%S.%fZ")
        stream = container.add_stream("libx264", rate=fps)
        stream.width, stream.height = first.shape[1], first.shape[0]
        stream.pix_fmt = "yuv420p"
        stream.options = {"crf": "1", "g": "12"}
        for i in range(frames):
            frame = av.VideoFrame.from_ndarray(image(i), format="rgb24")
            frame.pts = i
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path


def track_position(t_s: float) -> tuple[float, float, float, float]:
    """Latitude, longitude, relative and absolute altitude of the synthetic flight at video time t."""
    return LATITUDE + 1e-5 * t_s, LONGITUDE + 2e-5 * t_s, 30.0 + 0.5 * t_s, 530.0 + 0.5 * t_s


def srt_frames(count: int, fps: float, start: datetime = LOCAL_START) -> list[SrtFrame]:
    frames = []
    for i in range(count):
        t = i / fps
        latitude, longitude, relative, absolute = track_position(t)
        frames.append(
            SrtFrame(
                time_s=t,
                timestamp=start + timedelta(seconds=t),
                latitude_deg=latitude,
                longitude_deg=longitude,
                relative_altitude_m=relative,
                absolute_altitude_m=absolute,
            )
        )
    return frames


def gimbal_yaw(t_s: float) -> float:
    """The synthetic gimbal turns at 20 deg/s through north (from -170 deg: crosses +-180 at t = 0.5 s)."""
    return (-170.0 - 20.0 * t_s + 180.0) % 360.0 - 180.0


def flight_log_rows(
    first: datetime, seconds: float, recording: tuple[datetime, datetime] | None, hz: float = 10.0
) -> list[FlightLogRow]:
    """Rows from ``first`` (local time) for ``seconds`` at ``hz``; is_video inside ``recording``.

    Position follows `track_position` (video time = local time - LOCAL_START), the gimbal yaw
    `gimbal_yaw`, the aircraft yaw is gimbal yaw + 10 deg, gimbal pitch -30 deg.
    """
    rows = []
    for i in range(round(seconds * hz) + 1):
        time = first + timedelta(seconds=i / hz)
        t = (time - LOCAL_START).total_seconds()
        latitude, longitude, relative, _ = track_position(t)
        rows.append(
            FlightLogRow(
                time=time,
                latitude_deg=latitude,
                longitude_deg=longitude,
                height_m=relative,
                altitude_m=relative,
                flight_pitch_deg=-2.0,
                flight_roll_deg=1.0,
                flight_yaw_deg=gimbal_yaw(t) + 10.0,
                gimbal_pitch_deg=-30.0,
                gimbal_roll_deg=0.0,
                gimbal_yaw_deg=gimbal_yaw(t),
                is_video=recording is not None and recording[0] <= time <= recording[1],
            )
        )
    return rows


def photo_tags(index: int, timestamp: datetime, **changes: float) -> PhotoTags:
    values: dict[str, float] = {
        "latitude_deg": LATITUDE + 1e-4 * index,
        "longitude_deg": LONGITUDE,
        "absolute_altitude_m": 540.0,
        "relative_altitude_m": 40.0,
        "gimbal_yaw_deg": 10.0 * index,
        "gimbal_pitch_deg": -90.0,
        "gimbal_roll_deg": 0.0,
        "flight_yaw_deg": 10.0 * index + 1.0,
        "flight_pitch_deg": 2.0,
        "flight_roll_deg": -1.0,
        **changes,
    }
    return PhotoTags(timestamp=timestamp, focal_length_mm=6.7, focal_length_35mm_mm=24, **values)


def patch_xmp(path: Path, old: bytes, new: bytes) -> None:
    """Replace ``old`` by ``new`` inside a JPEG's XMP APP1 segment, fixing the segment length."""
    data = path.read_bytes()
    start = data.index(XMP_HEADER) - 4  # the APP1 marker and the segment length precede the header
    assert data[start : start + 2] == b"\xff\xe1"
    (length,) = struct.unpack(">H", data[start + 2 : start + 4])
    segment = data[start + 4 : start + 2 + length]
    assert old in segment, old
    patched = segment.replace(old, new, 1)
    path.write_bytes(
        data[:start] + b"\xff\xe1" + struct.pack(">H", len(patched) + 2) + patched + data[start + 2 + length :]
    )
