"""DJI Mini 4 Pro video telemetry subtitles (``.SRT``), one cue per video frame.

The layout is the real one (same as the Mini 5 Pro, Air 3S and Mavic 3 files in the fixtures)::

    1
    00:00:00,000 --> 00:00:00,033
    <font size="28">FrameCnt: 1, DiffTime: 33ms
    2026-12-13 10:15:00.033
    [iso: 100] [shutter: 1/1000.0] [fnum: 1.7] [ev: 0] [color_md: default] [focal_len: 24.00] \
[latitude: 46.123456] [longitude: 7.123456] [rel_alt: 30.000 abs_alt: 530.000] [ct: 5500] </font>

UTF-8, LF line ends, a blank line between cues. Precision as DJI writes it: times in milliseconds,
coordinates to 6 decimals (~0.1 m), altitudes to millimetres. Units: seconds, degrees, metres.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from itertools import pairwise

from pivot_testbed.fsutil import atomic_write_bytes


@dataclass(frozen=True)
class SrtFrame:
    """The telemetry of one video frame.

    Attributes:
        time_s: presentation time of the frame, seconds from the start of the video.
        timestamp: wall-clock time of the frame (naive, aircraft-local, as DJI writes it).
        latitude_deg, longitude_deg: WGS84 position, degrees.
        relative_altitude_m: height above the take-off point, metres.
        absolute_altitude_m: altitude as the aircraft reports it, metres.
        iso, exposure_time_s (seconds, at most 1), fnumber, ev (stops), color_mode,
        focal_length_35mm_mm (35 mm equivalent, millimetres), color_temperature_k (kelvin):
            camera settings; defaults are the Mini 4 Pro's main camera in daylight.
    """

    time_s: float
    timestamp: datetime
    latitude_deg: float
    longitude_deg: float
    relative_altitude_m: float
    absolute_altitude_m: float
    iso: int = 100
    exposure_time_s: float = 1 / 1000
    fnumber: float = 1.7
    ev: float = 0.0
    color_mode: str = "default"
    focal_length_35mm_mm: float = 24.0
    color_temperature_k: int = 5500

    def __post_init__(self) -> None:
        numbers = (self.time_s, self.latitude_deg, self.longitude_deg, self.relative_altitude_m,
                   self.absolute_altitude_m, self.exposure_time_s, self.fnumber, self.ev,
                   self.focal_length_35mm_mm)  # fmt: skip
        if not all(math.isfinite(x) for x in numbers):
            raise ValueError(f"SrtFrame values must be finite: {self}")
        if self.time_s < 0:
            raise ValueError(f"time_s must be >= 0, got {self.time_s}")
        if not (-90.0 <= self.latitude_deg <= 90.0 and -180.0 <= self.longitude_deg <= 180.0):
            raise ValueError(f"position out of range: ({self.latitude_deg}, {self.longitude_deg})")
        if not 0 < self.exposure_time_s <= 1:
            raise ValueError(f"exposure_time_s must be in (0, 1] (written 1/x), got {self.exposure_time_s}")
        if not re.fullmatch(r"\w+", self.color_mode):
            raise ValueError(f"color_mode must be one word, got {self.color_mode!r}")


def write_srt(path: str | os.PathLike[str], frames: Sequence[SrtFrame], *, frame_duration_s: float) -> None:
    """Write one cue per frame, atomically.

    Cue i spans [frame i's time, frame i+1's time); the last one lasts ``frame_duration_s``. ``DiffTime``
    is the gap to the previous frame (the frame duration for the first), ``FrameCnt`` counts from 1.

    Raises:
        ValueError: no frames, times that do not increase by at least 1 ms, or a non-positive duration.
    """
    if not frames:
        raise ValueError("no frames to write")
    duration_ms = round(frame_duration_s * 1000)
    if duration_ms <= 0:
        raise ValueError(f"frame_duration_s must be at least 1 ms, got {frame_duration_s}")
    starts = [round(frame.time_s * 1000) for frame in frames]
    if any(b <= a for a, b in pairwise(starts)):
        raise ValueError("frame times must increase by at least 1 ms from frame to frame")
    ends = [*starts[1:], starts[-1] + duration_ms]
    cues = []
    for number, (frame, start, end) in enumerate(zip(frames, starts, ends, strict=True), start=1):
        diff = duration_ms if number == 1 else start - starts[number - 2]
        cues.append(f"{number}\n{_timecode(start)} --> {_timecode(end)}\n{_payload(frame, number, diff)}\n")
    atomic_write_bytes(path, "\n".join(cues).encode("utf-8"))


def _timecode(ms: int) -> str:
    seconds, millis = divmod(ms, 1000)
    minutes, seconds = divmod(seconds, 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours:02d}:{minutes:02d}:{seconds:02d},{millis:03d}"


def _payload(frame: SrtFrame, number: int, diff_ms: int) -> str:
    stamp = frame.timestamp
    ev = "0" if frame.ev == 0 else f"{frame.ev:.1f}"
    return (
        f'<font size="28">FrameCnt: {number}, DiffTime: {diff_ms}ms\n'
        f"{stamp:%Y-%m-%d %H:%M:%S}.{stamp.microsecond // 1000:03d}\n"
        f"[iso: {frame.iso}] [shutter: 1/{1 / frame.exposure_time_s:.1f}] [fnum: {frame.fnumber:.1f}] "
        f"[ev: {ev}] [color_md: {frame.color_mode}] [focal_len: {frame.focal_length_35mm_mm:.2f}] "
        f"[latitude: {frame.latitude_deg:.6f}] [longitude: {frame.longitude_deg:.6f}] "
        f"[rel_alt: {frame.relative_altitude_m:.3f} abs_alt: {frame.absolute_altitude_m:.3f}] "
        f"[ct: {frame.color_temperature_k}] </font>"
    )
