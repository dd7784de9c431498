"""The DJI telemetry track embedded in MP4 videos (``djmd`` protobuf timed metadata), read through ExifTool.

Recent DJI aircraft (Mini 4 Pro, Mavic 3, Avata 2, Neo, Matrice 30 ...) record per-frame position,
aircraft and gimbal attitude in a timed-metadata track of the MP4. ExifTool decodes it with
``exiftool -ee -n -j -g3 FILE``: one JSON object whose ``Doc1`` ... ``DocN`` groups are the samples,
each with ``SampleTime`` and ``SampleDuration`` (seconds on the video's timeline) and the tags of
ExifTool's ``DJI::Protobuf`` tables (``DJI.pm``): ``GPSLatitude``, ``GPSLongitude`` (degrees),
``AbsoluteAltitude``, ``RelativeAltitude`` (metres), ``GimbalPitch``, ``GimbalRoll``, ``GimbalYaw`` and
``DronePitch``, ``DroneRoll``, ``DroneYaw`` (degrees, DJI convention: yaw clockwise from north, pitch
-90 = nadir). Other groups (``Main``, debug ``dbgi`` samples, subtitle text) are ignored.

Protobuf leaves out a field at its default value, and ExifTool's documentation says a numeric tag
missing from a sample of a protocol that has it means 0: so within one video a tag that appears in any
sample is 0 where a sample lacks it (the whole gimbal or drone attitude counts as one: the gimbal roll
is usually 0 and never written). A sample without either coordinate, or at exactly (0, 0), has no
GPS fix (NaN). ``GPSDateTime`` is not used: for these tracks ExifTool synthesises it from the MP4's
``CreateDate`` plus ``SampleTime``, so it is no clock of its own.

ExifTool is an external program: `find_exiftool` takes ``$PIVOT_EXIFTOOL`` (a path; an error if it is
unusable or too old) or ``exiftool`` on ``PATH`` when it is at least `MIN_EXIFTOOL_VERSION`. The DJI
protobuf tables arrived in ExifTool 13 (``DJI.pm``: "2024-12-04 Added protobuf tags"; the Mini 4 Pro's
protocol in a later 13.x); ExifTool 12.x (Debian's 12.57, Ubuntu's 12.76) decodes no sample of it. A
new enough ExifTool that does not know a model's protocol returns no samples, and the caller falls back
to the SRT.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.capture.dji.errors import TelemetryError

FloatArray = NDArray[np.float64]

MIN_EXIFTOOL_VERSION = (13, 0)
"""Oldest ExifTool (major, minor) used for the embedded track."""
EXIFTOOL_ENV = "PIVOT_EXIFTOOL"
"""Environment variable naming the ExifTool executable to use."""

_COMMAND = ("-ee", "-n", "-j", "-g3", "-api", "LargeFileSupport=1")
_DOC = re.compile(r"^Doc(\d+)$")
_VERSION = re.compile(r"^\s*(\d+)\.(\d+)")
_POSITION = {"GPSLatitude": "latitude_deg", "GPSLongitude": "longitude_deg"}
_ALTITUDES = {"AbsoluteAltitude": "absolute_altitude_m", "RelativeAltitude": "relative_altitude_m"}
_ATTITUDES = (  # tags that default to 0 together when any of them appears in the video
    {"GimbalYaw": "gimbal_yaw_deg", "GimbalPitch": "gimbal_pitch_deg", "GimbalRoll": "gimbal_roll_deg"},
    {"DroneYaw": "flight_yaw_deg", "DronePitch": "flight_pitch_deg", "DroneRoll": "flight_roll_deg"},
)
_TAGS = {**_POSITION, **_ALTITUDES, **_ATTITUDES[0], **_ATTITUDES[1]}


@dataclass(frozen=True)
class ExifTool:
    """An ExifTool executable and its version (major, minor)."""

    executable: Path
    version: tuple[int, int]


@dataclass(frozen=True, eq=False)
class EmbeddedTelemetry:
    """The samples of a video's embedded DJI telemetry track, in time order.

    Attributes:
        path: the video.
        time_s: (n,) ``SampleTime``, seconds on the video's timeline, strictly increasing.
        duration_s: (n,) ``SampleDuration``, seconds; NaN where ExifTool states none.
        values: RawReadings field name (``latitude_deg``, ``gimbal_yaw_deg`` ...) -> (n,) values in
            degrees / metres; NaN where the sample has no GPS fix or the track never carries the tag.
    """

    path: Path
    time_s: FloatArray
    duration_s: FloatArray
    values: Mapping[str, FloatArray]


def exiftool_version(executable: str | os.PathLike[str]) -> tuple[int, int] | None:
    """The (major, minor) version ``executable -ver`` prints, None when it cannot be run or says no version."""
    try:
        result = subprocess.run(
            [os.fspath(executable), "-ver"], capture_output=True, text=True, timeout=60, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return None
    match = _VERSION.match(result.stdout)
    if result.returncode != 0 or match is None:
        return None
    return int(match.group(1)), int(match.group(2))


def find_exiftool() -> ExifTool | None:
    """The ExifTool to read embedded telemetry with, or None when none new enough is installed.

    ``$PIVOT_EXIFTOOL``, when set, must name a working ExifTool >= `MIN_EXIFTOOL_VERSION`; otherwise
    ``exiftool`` on ``PATH`` is used if it is new enough, and an older one is passed over (None).

    Raises:
        ValueError: ``$PIVOT_EXIFTOOL`` names something that does not run as ExifTool, or an old one.
    """
    configured = os.environ.get(EXIFTOOL_ENV)
    if configured:
        version = exiftool_version(configured)
        if version is None:
            raise ValueError(f"${EXIFTOOL_ENV}={configured!r} does not run as ExifTool ('-ver' failed)")
        if version < MIN_EXIFTOOL_VERSION:
            minimum = ".".join(map(str, MIN_EXIFTOOL_VERSION))
            raise ValueError(
                f"${EXIFTOOL_ENV}={configured!r} is ExifTool {version[0]}.{version[1]:02d}; the DJI embedded "
                f"telemetry needs {minimum} or newer"
            )
        return ExifTool(Path(configured), version)
    found = shutil.which("exiftool")
    if found is None:
        return None
    version = exiftool_version(found)
    if version is None or version < MIN_EXIFTOOL_VERSION:
        return None
    return ExifTool(Path(found), version)


def read_embedded_telemetry(exiftool: ExifTool, video: str | os.PathLike[str]) -> EmbeddedTelemetry | None:
    """Run ExifTool on ``video`` and parse its embedded DJI telemetry; None when it has no such track.

    Raises:
        TelemetryError: ExifTool fails on the file, or its output is not what `parse_embedded_telemetry`
            expects.
    """
    path = Path(video)
    try:
        result = subprocess.run(
            [os.fspath(exiftool.executable), *_COMMAND, os.fspath(path)],
            capture_output=True,
            encoding="utf-8",
            errors="replace",
            check=False,
        )
    except OSError as exc:
        raise TelemetryError(path, "ExifTool", f"cannot run {exiftool.executable} ({exc})") from exc
    if result.returncode != 0:
        detail = result.stderr.strip()[-300:] or f"exit status {result.returncode}"
        raise TelemetryError(path, "ExifTool", f"failed: {detail}")
    return parse_embedded_telemetry(result.stdout, path)


def parse_embedded_telemetry(document: str, path: str | os.PathLike[str]) -> EmbeddedTelemetry | None:
    """Parse the JSON of ``exiftool -ee -n -j -g3`` for one video; None when no sample carries telemetry.

    Raises:
        TelemetryError: the text is not ExifTool's JSON for one file, a telemetry tag is not a finite
            number, or a coordinate is out of range (the tag named as ``DocN:Tag``).
    """
    path = Path(path)
    try:
        data = json.loads(document)
    except json.JSONDecodeError as exc:
        raise TelemetryError(path, "ExifTool JSON", f"not JSON ({exc})") from exc
    if not (isinstance(data, list) and len(data) == 1 and isinstance(data[0], dict)):
        raise TelemetryError(path, "ExifTool JSON", "expected a list holding one object (one file)")
    samples = sorted(
        (int(match.group(1)), group)
        for key, group in data[0].items()
        if (match := _DOC.match(key)) and isinstance(group, dict)
    )
    docs = [(number, group) for number, group in samples if "SampleTime" in group and _TAGS.keys() & group.keys()]
    if not docs:
        return None
    times = np.array([_number(path, number, "SampleTime", group["SampleTime"]) for number, group in docs])
    durations = np.array(
        [_number(path, number, "SampleDuration", group.get("SampleDuration", math.nan), True) for number, group in docs]
    )
    values = _values(path, docs)
    times, first = np.unique(times, return_index=True)  # time order; a repeated time keeps its first sample
    arrays = {field: _frozen(series[first]) for field, series in values.items()}
    return EmbeddedTelemetry(path=path, time_s=_frozen(times), duration_s=_frozen(durations[first]), values=arrays)


def _values(path: Path, docs: list[tuple[int, dict[str, Any]]]) -> dict[str, FloatArray]:
    present = set().union(*(group.keys() for _, group in docs)) & _TAGS.keys()
    defaults = {tag: (0.0 if tag in present else math.nan) for tag in _ALTITUDES}
    for attitude in _ATTITUDES:
        carried = bool(present & attitude.keys())
        defaults.update((tag, 0.0 if carried else math.nan) for tag in attitude)
    columns: dict[str, list[float]] = {field: [] for field in _TAGS.values()}
    for number, group in docs:
        for tag, default in defaults.items():
            value = group.get(tag)
            columns[_TAGS[tag]].append(default if value is None else _number(path, number, tag, value))
        latitude, longitude = (group.get(tag) for tag in _POSITION)
        if latitude is None and longitude is None:
            fix = (math.nan, math.nan)
        else:
            fix = (
                0.0 if latitude is None else _number(path, number, "GPSLatitude", latitude),
                0.0 if longitude is None else _number(path, number, "GPSLongitude", longitude),
            )
            if not (-90.0 <= fix[0] <= 90.0 and -180.0 <= fix[1] <= 180.0):
                raise TelemetryError(path, f"ExifTool Doc{number}:GPSLatitude/GPSLongitude", f"out of range: {fix}")
            if fix == (0.0, 0.0):
                fix = (math.nan, math.nan)
        columns["latitude_deg"].append(fix[0])
        columns["longitude_deg"].append(fix[1])
    return {field: np.array(series, dtype=np.float64) for field, series in columns.items()}


def _number(path: Path, number: int, tag: str, value: Any, allow_nan: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise TelemetryError(path, f"ExifTool Doc{number}:{tag}", f"not a number: {value!r}")
    try:
        result = float(value)
    except ValueError:
        raise TelemetryError(path, f"ExifTool Doc{number}:{tag}", f"not a number: {value!r}") from None
    if not (math.isfinite(result) or (allow_nan and math.isnan(result))):
        raise TelemetryError(path, f"ExifTool Doc{number}:{tag}", f"not a finite number: {value!r}")
    return result


def _frozen(array: FloatArray) -> FloatArray:
    array.flags.writeable = False
    return array
