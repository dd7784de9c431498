"""DJI flight logs as TXTlogToCSVtool exports them (verbose CSV, latin-1, CRLF, ~10 Hz rows).

A subset of the real tool's columns, in the real header's order: the ones the flight-log reader needs
plus a few that viewers of such logs look at (``CUSTOM.isPhoto``, ``OSD.flycState``, ``OSD.gpsNum``,
``OSD.flyTime [s]``). Numbers are written as the tool does: shortest form (``0``, ``64.2``),
coordinates to 6 decimals, heights and angles to 0.1. ``CUSTOM.isVideo`` is ``Recording`` while
recording, ``Stop`` on the first row after, else empty. Yaws are written wrapped into [-180, 180).

Units: degrees, metres, seconds; yaw clockwise from north, pitch -90 = nadir (DJI's).
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, fields
from datetime import datetime
from itertools import pairwise

from pivot_testbed.fsutil import atomic_write_bytes

COLUMNS = (
    "CUSTOM.updateTime",
    "CUSTOM.isPhoto",
    "CUSTOM.isVideo",
    "OSD.latitude",
    "OSD.longitude",
    "OSD.height [m]",
    "OSD.altitude [m]",
    "OSD.pitch",
    "OSD.roll",
    "OSD.yaw",
    "OSD.flycState",
    "OSD.gpsNum",
    "OSD.flyTime [s]",
    "GIMBAL.pitch",
    "GIMBAL.roll",
    "GIMBAL.yaw",
    "GIMBAL.mode",
)


@dataclass(frozen=True)
class FlightLogRow:
    """One log row (the app logs at ~10 Hz).

    Attributes:
        time: the phone's local wall-clock time, naive (the tool writes no zone).
        latitude_deg, longitude_deg: WGS84, degrees.
        height_m: height above the take-off point, metres.
        altitude_m: ``OSD.altitude [m]``, metres.
        flight_pitch_deg, flight_roll_deg, flight_yaw_deg: aircraft attitude, degrees.
        gimbal_pitch_deg, gimbal_roll_deg, gimbal_yaw_deg: camera attitude, degrees.
        is_video: the camera is recording.
        is_photo: a photo is taken at this row.
        gimbal_mode: ``GIMBAL.mode`` (``YawFollow``, ``YawNoFollow``, ``FPV``).
        gps_satellites: ``OSD.gpsNum``.
        flyc_state: ``OSD.flycState`` (flight-controller mode, ``GPS_Atti`` in normal flight).
    """

    time: datetime
    latitude_deg: float
    longitude_deg: float
    height_m: float
    altitude_m: float
    flight_pitch_deg: float
    flight_roll_deg: float
    flight_yaw_deg: float
    gimbal_pitch_deg: float
    gimbal_roll_deg: float
    gimbal_yaw_deg: float
    is_video: bool = False
    is_photo: bool = False
    gimbal_mode: str = "YawFollow"
    gps_satellites: int = 17
    flyc_state: str = "GPS_Atti"

    def __post_init__(self) -> None:
        if self.time.tzinfo is not None:
            raise ValueError("FlightLogRow.time must be naive local time (the log format has no zone)")
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"{field.name} must be finite, got {value}")


def write_flight_log(path: str | os.PathLike[str], rows: Sequence[FlightLogRow]) -> None:
    """Write the rows as a TXTlogToCSVtool CSV, atomically.

    ``OSD.flyTime [s]`` is the time since the first row (the simulated aircraft is airborne throughout).

    Raises:
        ValueError: no rows, or times going backwards.
    """
    if not rows:
        raise ValueError("no rows to write")
    if any(b.time < a.time for a, b in pairwise(rows)):
        raise ValueError("row times must not go backwards")
    text = io.StringIO(newline="")
    writer = csv.writer(text, lineterminator="\r\n")
    writer.writerow(COLUMNS)
    recording = False
    for row in rows:
        video = "Recording" if row.is_video else ("Stop" if recording else "")
        recording = row.is_video
        writer.writerow(
            (
                f"{row.time:%Y/%m/%d %H:%M:%S}.{row.time.microsecond // 1000:03d}",
                "Yes" if row.is_photo else "",
                video,
                _number(row.latitude_deg, 6),
                _number(row.longitude_deg, 6),
                _number(row.height_m, 1),
                _number(row.altitude_m, 1),
                _number(row.flight_pitch_deg, 1),
                _number(row.flight_roll_deg, 1),
                _number(_wrap(row.flight_yaw_deg), 1),
                row.flyc_state,
                row.gps_satellites,
                _number((row.time - rows[0].time).total_seconds(), 1),
                _number(row.gimbal_pitch_deg, 1),
                _number(row.gimbal_roll_deg, 1),
                _number(_wrap(row.gimbal_yaw_deg), 1),
                row.gimbal_mode,
            )
        )
    atomic_write_bytes(path, text.getvalue().encode("latin-1"))


def _number(value: float, decimals: int) -> str:
    text = f"{value:.{decimals}f}".rstrip("0").rstrip(".")
    return "0" if text == "-0" else text


def _wrap(degrees: float) -> float:
    return (degrees + 180.0) % 360.0 - 180.0
