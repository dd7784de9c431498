"""DJI flight logs exported to CSV by TXTlogToCSVtool (the "verbose" column set, latin-1).

Only the columns below are read; the tool writes some 250 more. Units and conventions as the tool
writes them: positions in WGS84 degrees; ``OSD.height [m]`` is height above the take-off point;
``OSD.altitude [m]`` is kept as written (in the real Phantom 4 Pro log it follows the height to within a
metre, so it is not a height above sea level); angles in degrees, yaw clockwise from north in
[-180, 180], pitch -90 = nadir for the gimbal. ``OSD.*`` angles are the aircraft body's, ``GIMBAL.*``
the camera's, both in the local north-east-down frame.

Time: ``CUSTOM.updateTime`` (``YYYY/MM/DD HH:MM:SS.fff``, the fraction omitted when it is zero) is the
phone's local wall-clock time without a zone. The reader takes an explicit ``utc_offset`` (local minus
UTC; default zero, i.e. the times are assumed to be UTC) and returns seconds since the Unix epoch, UTC.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pivot_testbed.capture.dji.errors import TelemetryError

FloatArray = NDArray[np.float64]
_Array = TypeVar("_Array", bound=np.ndarray)

_TIME = "CUSTOM.updateTime"
_VIDEO = "CUSTOM.isVideo"
_GIMBAL_MODE = "GIMBAL.mode"
_VALUES = {  # column -> FlightLogSamples field
    "OSD.latitude": "latitude_deg",
    "OSD.longitude": "longitude_deg",
    "OSD.height [m]": "height_m",
    "OSD.altitude [m]": "altitude_m",
    "OSD.pitch": "flight_pitch_deg",
    "OSD.roll": "flight_roll_deg",
    "OSD.yaw": "flight_yaw_deg",
    "GIMBAL.pitch": "gimbal_pitch_deg",
    "GIMBAL.roll": "gimbal_roll_deg",
    "GIMBAL.yaw": "gimbal_yaw_deg",
}
_ANGLES = frozenset(field for field in _VALUES.values() if field.startswith(("flight_", "gimbal_")))
_RECORDING = "Recording"  # CUSTOM.isVideo while the camera records ('Stop' on the row after, else empty)
REQUIRED_COLUMNS = (_TIME, _VIDEO, *_VALUES, _GIMBAL_MODE)
_EPOCH = datetime(1970, 1, 1)


@dataclass(frozen=True, eq=False)
class FlightLogSamples:
    """Aircraft and gimbal state at n instants; every array has shape (n,).

    Attributes:
        time_s: seconds since the Unix epoch, UTC.
        latitude_deg, longitude_deg: WGS84, degrees; NaN where the log has (0, 0) (no GPS fix).
        height_m: height above the take-off point, metres.
        altitude_m: ``OSD.altitude [m]`` as written, metres.
        flight_pitch_deg, flight_roll_deg, flight_yaw_deg: aircraft attitude, degrees.
        gimbal_pitch_deg, gimbal_roll_deg, gimbal_yaw_deg: camera attitude, degrees.
    """

    time_s: FloatArray
    latitude_deg: FloatArray
    longitude_deg: FloatArray
    height_m: FloatArray
    altitude_m: FloatArray
    flight_pitch_deg: FloatArray
    flight_roll_deg: FloatArray
    flight_yaw_deg: FloatArray
    gimbal_pitch_deg: FloatArray
    gimbal_roll_deg: FloatArray
    gimbal_yaw_deg: FloatArray


@dataclass(frozen=True, eq=False)
class FlightLog:
    """A flight log: every row's samples, recording flag and gimbal mode.

    Attributes:
        path: the CSV file.
        start_time: the first row's time, timezone-aware with the ``utc_offset`` it was read with.
        samples: all rows, in file order (times non-decreasing; the app repeats a time for some rows).
        is_video: shape (n,), True where ``CUSTOM.isVideo`` is ``Recording``.
        gimbal_mode: ``GIMBAL.mode`` per row (``YawFollow``, ``YawNoFollow``, ``FPV`` ...).
    """

    path: Path
    start_time: datetime
    samples: FlightLogSamples
    is_video: NDArray[np.bool_]
    gimbal_mode: tuple[str, ...]

    def interpolate(self, t_s: ArrayLike) -> FlightLogSamples:
        """The state at times ``t_s`` (seconds since the epoch, UTC; scalar or array) as arrays of shape (m,).

        Positions, heights and altitudes are linear in time; angles are interpolated on the circle (the
        series is unwrapped, interpolated, and wrapped back to [-180, 180)). Where several rows share one
        time the last of them is used. No extrapolation.

        Raises:
            ValueError: a time outside [first row, last row] or not finite.
        """
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        times = self.samples.time_s
        if not np.all(np.isfinite(t)) or np.any(t < times[0]) or np.any(t > times[-1]):
            span = f"[{times[0]:.3f}, {times[-1]:.3f}]"
            raise ValueError(f"times must be finite and lie within the log, {span} s since the epoch")
        knot_times, first_of_reversed = np.unique(times[::-1], return_index=True)
        rows = len(times) - 1 - first_of_reversed  # the last row at each distinct time
        values: dict[str, FloatArray] = {}
        for field in _VALUES.values():
            series = getattr(self.samples, field)[rows]
            if field in _ANGLES:
                values[field] = _wrap(np.interp(t, knot_times, np.unwrap(series, period=360.0)))
            else:
                values[field] = np.interp(t, knot_times, series)
        return FlightLogSamples(time_s=t, **values)

    def recording_segments(self) -> list[tuple[float, float]]:
        """(start, end) in seconds since the epoch, UTC, of each run of rows with ``CUSTOM.isVideo`` =
        ``Recording``: from its first to its last Recording row."""
        flags = np.concatenate(([0], self.is_video.astype(np.int8), [0]))
        edges = np.flatnonzero(np.diff(flags))
        times = self.samples.time_s
        starts, stops = edges[::2], edges[1::2]
        return [(float(times[a]), float(times[b - 1])) for a, b in zip(starts, stops, strict=True)]


def read_flight_log(path: str | os.PathLike[str], utc_offset: timedelta = timedelta(0)) -> FlightLog:
    """Read a TXTlogToCSVtool CSV.

    Args:
        path: the CSV (latin-1).
        utc_offset: the offset of the log's local times from UTC (e.g. ``timedelta(hours=2)`` for a
            log recorded in central European summer time). Default: the times are taken as UTC.

    Raises:
        TelemetryError: a required column is missing (named), the file has no data row, a row is short or
            holds a value that is not a number / time (CSV line given), or the time goes backwards.
    """
    path = Path(path)
    zone = timezone(utc_offset)
    times: list[float] = []
    columns: dict[str, list[float]] = {column: [] for column in _VALUES}
    video: list[bool] = []
    modes: list[str] = []
    start_time: datetime | None = None
    with path.open(encoding="latin-1", newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header is None:
            raise TelemetryError(path, "header", "empty file", 1)
        index = {name.strip(): i for i, name in enumerate(header)}
        missing = [column for column in REQUIRED_COLUMNS if column not in index]
        if missing:
            raise TelemetryError(path, ", ".join(missing), "required column missing", 1)
        width = max(index[column] for column in REQUIRED_COLUMNS) + 1
        for row in reader:
            line = reader.line_num
            if not any(cell.strip() for cell in row):
                continue
            if len(row) < width:
                raise TelemetryError(path, "row", f"{len(row)} fields, the header names {len(header)}", line)
            stamp = _parse_time(path, row[index[_TIME]], line)
            t = (stamp - _EPOCH - utc_offset).total_seconds()
            if times and t < times[-1]:
                raise TelemetryError(path, _TIME, f"time goes backwards ({stamp})", line)
            if start_time is None:
                start_time = stamp.replace(tzinfo=zone)
            times.append(t)
            for column, values in columns.items():
                values.append(_parse_number(path, column, row[index[column]], line))
            video.append(row[index[_VIDEO]].strip() == _RECORDING)
            modes.append(row[index[_GIMBAL_MODE]].strip())
    if start_time is None:
        raise TelemetryError(path, "row", "no data row after the header", 2)
    arrays = {_VALUES[column]: _frozen(np.array(values)) for column, values in columns.items()}
    no_fix = (arrays["latitude_deg"] == 0.0) & (arrays["longitude_deg"] == 0.0)
    for field in ("latitude_deg", "longitude_deg"):
        arrays[field] = _frozen(np.where(no_fix, np.nan, arrays[field]))
    return FlightLog(
        path=path,
        start_time=start_time,
        samples=FlightLogSamples(time_s=_frozen(np.array(times)), **arrays),
        is_video=_frozen(np.array(video, dtype=np.bool_)),
        gimbal_mode=tuple(modes),
    )


def _parse_time(path: Path, text: str, line: int) -> datetime:
    text = text.strip()
    try:
        return datetime.strptime(text, "%Y/%m/%d %H:%M:%S.%f" if "." in text else "%Y/%m/%d %H:%M:%S")
    except ValueError:
        raise TelemetryError(path, _TIME, f"not 'YYYY/MM/DD HH:MM:SS.fff': {text!r}", line) from None


def _parse_number(path: Path, column: str, text: str, line: int) -> float:
    try:
        value = float(text)
    except ValueError:
        raise TelemetryError(path, column, f"not a number: {text!r}", line) from None
    if not math.isfinite(value):
        raise TelemetryError(path, column, f"not a finite number: {text!r}", line)
    return value


def _frozen(array: _Array) -> _Array:
    array.flags.writeable = False
    return array


def _wrap(degrees: FloatArray) -> FloatArray:
    return (degrees + 180.0) % 360.0 - 180.0
