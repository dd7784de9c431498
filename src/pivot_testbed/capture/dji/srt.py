"""DJI video telemetry subtitles (``.SRT``): one cue per video frame (newer models) or per second (older).

Every dialect DJI has shipped that we have real files of is read by one grammar, line by line:

- Bracket style (Mini 3 / 4 / 5 Pro, Air 3S, Mavic 3, Neo 2, Avata 360; older Mavic Air / Air 2 /
  Air 2S / Mavic 2 with spaces before the colons): a ``FrameCnt: N, DiffTime: 33ms`` (or ``SrtCnt``)
  header, a date line, then ``[key: value]`` groups: ``iso``, ``shutter``, ``fnum``, ``ev``, ``ct``,
  ``color_md``, ``focal_len``, ``latitude``, ``longitude`` (also misspelt ``longtitude``),
  ``[rel_alt: .. abs_alt: ..]``, ``[altitude: ..]``, ``[gb_yaw: .. gb_pitch: .. gb_roll: ..]``.
  Older firmware writes ``fnum`` and ``focal_len`` as integers in hundredths and tenths
  (``fnum : 280`` = f/2.8, ``focal_len : 240`` = 24 mm); a value without a decimal point is read so.
- Comma style (Phantom 4 Pro / RTK, Mavic Mini, Mavic 2 Pro): ``F/2.8, SS 400, ISO 100, EV 0,
  GPS (lon, lat, satellites), HOME (lon, lat, alt), D 12.3m, H 45.6m, H.S .., V.S ..,
  F.PRY (pitch°, roll°, yaw°), G.PRY (pitch°, roll°, yaw°)``. ``SS 400`` is 1/400 s. Note
  longitude first.
- Function style (Mavic Pro, Matrice 300): ``HOME(lon,lat) 2017.08.05 14:11:51``,
  ``GPS(lon,lat,satellites) BAROMETER:1.9``, ``ISO:100 Shutter:60 EV: Fnum:2.2``. The Matrice 300
  writes ``GPS(lat,lon,0.0M)``: a third value with a metre unit marks that latitude comes first.

Conventions: times in seconds, altitudes in metres, angles in degrees as DJI writes them (yaw clockwise
from north, pitch -90 = nadir). Relative altitude is height above the take-off point: ``rel_alt``, ``H``,
``BAROMETER``, and the bare ``[altitude: ..]`` of Air 2 / Air 2S / Mavic 2 firmware (read as relative:
a real Air 2 file reports 27-29 m over a 260 m hill, a Mavic 2 flight tops out at 120.1 m, the legal
ceiling above take-off). Absolute altitude is only ``abs_alt``. Ignored: distance from home (``D``),
speeds (``H.S``, ``V.S``), satellite counts, the Matrice 300's ``GPS`` altitude (``0.0M`` throughout
its real file), digital zoom, EIS and other image-pipeline fields.

The date line is local time of the aircraft without a zone; it is returned as a naive datetime.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from pivot_testbed.capture.dji.errors import TelemetryError


@dataclass(frozen=True)
class SrtCue:
    """One subtitle cue. Fields the cue does not carry are None.

    Attributes:
        index: the cue number as written.
        start_s, end_s: cue span, seconds from the start of the video.
        frame_count: ``FrameCnt`` / ``SrtCnt``, 1-based frame number in the recording.
        diff_time_s: ``DiffTime``, seconds since the previous frame.
        timestamp: the date line (naive, aircraft-local time).
        latitude_deg, longitude_deg: WGS84 position, degrees; None where absent or exactly (0, 0) (no fix).
        relative_altitude_m: height above the take-off point, metres.
        absolute_altitude_m: ``abs_alt``, metres.
        home_latitude_deg, home_longitude_deg: the home point, degrees.
        gimbal_yaw_deg, gimbal_pitch_deg, gimbal_roll_deg: camera attitude (``G.PRY``, ``gb_*``), degrees.
        flight_yaw_deg, flight_pitch_deg, flight_roll_deg: aircraft attitude (``F.PRY``), degrees.
        iso: ISO sensitivity.
        exposure_time_s: shutter time, seconds.
        fnumber: aperture f-number.
        ev: exposure compensation, stops.
        focal_length_35mm_mm: ``focal_len``, the 35 mm-equivalent focal length, millimetres.
        color_temperature_k: ``ct``, white balance, kelvin.
        color_mode: ``color_md`` (``default``, ``dlog_m``, ``hlg`` ...).
    """

    index: int
    start_s: float
    end_s: float
    frame_count: int | None = None
    diff_time_s: float | None = None
    timestamp: datetime | None = None
    latitude_deg: float | None = None
    longitude_deg: float | None = None
    relative_altitude_m: float | None = None
    absolute_altitude_m: float | None = None
    home_latitude_deg: float | None = None
    home_longitude_deg: float | None = None
    gimbal_yaw_deg: float | None = None
    gimbal_pitch_deg: float | None = None
    gimbal_roll_deg: float | None = None
    flight_yaw_deg: float | None = None
    flight_pitch_deg: float | None = None
    flight_roll_deg: float | None = None
    iso: int | None = None
    exposure_time_s: float | None = None
    fnumber: float | None = None
    ev: float | None = None
    focal_length_35mm_mm: float | None = None
    color_temperature_k: int | None = None
    color_mode: str | None = None


def read_srt(path: str | os.PathLike[str]) -> list[SrtCue]:
    """Read every cue of a DJI SRT file (UTF-8 with or without BOM, else latin-1; LF or CRLF).

    Raises:
        TelemetryError: with the line number, for a cue without a number or a valid timecode line, a cue
            that ends before it starts, a cue that starts before the previous one (time going
            backwards), a cue with no telemetry recognised in it, a recognised field whose value is not
            a number (or out of range for a coordinate), or a file without any cue.
    """
    path = Path(path)
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    cues: list[SrtCue] = []
    for block in _blocks(text):
        cue = _parse_cue(path, block)
        if cues and cue.start_s < cues[-1].start_s:
            raise TelemetryError(
                path,
                "timecode",
                f"time goes backwards: {cue.start_s:.3f} s after {cues[-1].start_s:.3f} s",
                block[1][0] if len(block) > 1 else block[0][0],
            )
        cues.append(cue)
    if not cues:
        raise TelemetryError(path, "cue", "no subtitle cue in the file")
    return cues


Line = tuple[int, str]  # (1-based line number, text without the line end)

_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)")
_TIMECODE = re.compile(r"(\d+):(\d{2}):(\d{2})[,.](\d{3})\s*-->\s*(\d+):(\d{2}):(\d{2})[,.](\d{3})")
_TAG = re.compile(r"<[^>]*>")
_BRACKET = re.compile(r"\[([^\[\]]*)\]")
_KEY_VALUE = re.compile(r"([A-Za-z_]\w*)\s*:\s*([^\s\[\]]*)")
_HEADER_COUNT = re.compile(r"\b(?:FrameCnt|SrtCnt)\s*:\s*([^,\s]+)")
_HEADER_DIFF = re.compile(r"\bDiffTime\s*:\s*([^,\s]+)")
_DATE = re.compile(
    r"\b(\d{4})[-.](\d{1,2})[-.](\d{1,2})\s+(\d{1,2}):(\d{2}):(\d{2})(?:[.,](\d+))?(?:,(\d{3}))?(?![\d.])"
)
_TUPLE = re.compile(r"(?<![\w.])(GPS|HOME|F\.PRY|G\.PRY)\s*\(([^)]*)\)")
_BAROMETER = re.compile(r"\bBAROMETER\s*:\s*([^,\s]+)")


def _blocks(text: str) -> Iterator[list[Line]]:
    block: list[Line] = []
    for number, line in enumerate(text.split("\n"), start=1):
        line = line.rstrip("\r")
        if line.strip():
            block.append((number, line))
        elif block:
            yield block
            block = []
    if block:
        yield block


def _parse_cue(path: Path, block: list[Line]) -> SrtCue:
    (index_line, index_text), *rest = block
    if not index_text.strip().isdigit():
        raise TelemetryError(path, "cue", f"expected a cue number, got {index_text.strip()!r}", index_line)
    if not rest or not (match := _TIMECODE.fullmatch(rest[0][1].strip())):
        got = rest[0][1].strip() if rest else "end of cue"
        raise TelemetryError(path, "timecode", f"expected 'HH:MM:SS,mmm --> HH:MM:SS,mmm', got {got!r}", index_line + 1)
    g = [int(x) for x in match.groups()]
    start = ((g[0] * 60 + g[1]) * 60 + g[2]) * 1000 + g[3]  # milliseconds, exact
    end = ((g[4] * 60 + g[5]) * 60 + g[6]) * 1000 + g[7]
    if end < start:
        reason = f"cue ends ({end} ms) before it starts ({start} ms)"
        raise TelemetryError(path, "timecode", reason, rest[0][0])
    fields: dict[str, Any] = {}
    for line_number, line in rest[1:]:
        _parse_line(_Fields(path, line_number, fields), _TAG.sub(" ", line))
    if not fields:
        raise TelemetryError(path, "cue", "no telemetry recognised in the cue", rest[0][0] + 1)
    latitude, longitude = fields.get("latitude_deg"), fields.get("longitude_deg")
    if latitude == 0.0 and longitude == 0.0:
        del fields["latitude_deg"], fields["longitude_deg"]
    return SrtCue(index=int(index_text), start_s=start / 1000, end_s=end / 1000, **fields)


@dataclass(frozen=True)
class _Fields:
    """The cue's fields being filled in, with where the current line is, for errors."""

    path: Path
    line: int
    values: dict[str, Any]

    def set(self, field: str, source: str, text: str, convert: Callable[[str], Any]) -> None:
        text = text.strip()
        if text.lower() in ("", "n/a"):
            return
        try:
            value = convert(text)
        except ValueError as exc:
            raise TelemetryError(self.path, source, f"{exc}: {text!r}", self.line) from None
        self.values[field] = value


def _parse_line(out: _Fields, line: str) -> None:
    for group in _BRACKET.finditer(line):
        for key, value in _KEY_VALUE.findall(group.group(1)):
            bracket_field = _BRACKET_FIELDS.get(key.lower())
            if bracket_field is not None:
                out.set(bracket_field[0], key, value, bracket_field[1])
    rest = _BRACKET.sub(" ", line)
    if match := _HEADER_COUNT.search(rest):
        out.set("frame_count", "FrameCnt", match.group(1), _integer)
    if match := _HEADER_DIFF.search(rest):
        out.set("diff_time_s", "DiffTime", match.group(1), _milliseconds)
    if match := _DATE.search(rest):
        out.set("timestamp", "date", match.group(0), _date)
    for match in _TUPLE.finditer(rest):
        _parse_tuple(out, match.group(1), match.group(2))
    if match := _BAROMETER.search(rest):
        out.set("relative_altitude_m", "BAROMETER", match.group(1), lambda t: _number(t, unit="m"))
    for pattern, field, label, convert in _COMMA_STYLE:
        if match := pattern.search(rest):
            out.set(field, label, match.group(1), convert)


def _parse_tuple(out: _Fields, name: str, body: str) -> None:
    parts = [p.strip() for p in body.split(",")]
    if name in ("F.PRY", "G.PRY"):
        if len(parts) != 3:
            raise TelemetryError(out.path, name, f"expected (pitch, roll, yaw), got ({body})", out.line)
        prefix = "flight" if name == "F.PRY" else "gimbal"
        for axis, part in zip(("pitch", "roll", "yaw"), parts, strict=True):
            out.set(f"{prefix}_{axis}_deg", name, part, lambda t: _number(t, unit="°"))
        return
    if len(parts) < 2:
        raise TelemetryError(out.path, name, f"expected at least two coordinates, got ({body})", out.line)
    lat_first = name == "GPS" and len(parts) >= 3 and parts[2][-1:] in ("M", "m")
    lat_text, lon_text = (parts[0], parts[1]) if lat_first else (parts[1], parts[0])
    prefix = "" if name == "GPS" else "home_"
    out.set(f"{prefix}latitude_deg", name, lat_text, _latitude)
    out.set(f"{prefix}longitude_deg", name, lon_text, _longitude)


# --- value conversions (raise ValueError with a reason; _Fields adds file, field and line) -------------


def _number(text: str, unit: str = "") -> float:
    if unit and text.lower().endswith(unit.lower()):
        text = text[: -len(unit)]
    if not _NUMBER.fullmatch(text):
        raise ValueError("not a number")
    return float(text)


def _integer(text: str) -> int:
    if not re.fullmatch(r"[+-]?\d+", text):
        raise ValueError("not an integer")
    return int(text)


def _fraction(text: str) -> float:
    """``1/8000.0`` or ``-1/3`` as a fraction, a plain number as itself."""
    numerator, slash, denominator = text.partition("/")
    if not slash:
        return _number(text)
    value = _number(denominator)
    if value == 0:
        raise ValueError("zero denominator")
    return _number(numerator) / value


def _reciprocal(text: str) -> float:
    """Comma / function style shutter: ``SS 400`` and ``Shutter:60`` are 1/400 s and 1/60 s."""
    value = _number(text)
    if value <= 0:
        raise ValueError("shutter denominator must be positive")
    return 1.0 / value


def _coded(scale: float) -> Callable[[str], float]:
    """A value written with a decimal point as itself, an integer as hundredths/tenths (old firmware)."""

    def convert(text: str) -> float:
        value = _number(text)
        return value if "." in text else value / scale

    return convert


def _milliseconds(text: str) -> float:
    if not text.endswith("ms"):
        raise ValueError("expected milliseconds ('33ms')")
    return _number(text[:-2]) / 1000.0


def _latitude(text: str) -> float:
    value = _number(text)
    if not -90.0 <= value <= 90.0:
        raise ValueError("latitude out of [-90, 90]")
    return value


def _longitude(text: str) -> float:
    value = _number(text)
    if not -180.0 <= value <= 180.0:
        raise ValueError("longitude out of [-180, 180]")
    return value


def _date(text: str) -> datetime:
    match = _DATE.fullmatch(text)
    if match is None:
        raise ValueError("not a date")
    year, month, day, hour, minute, second, fraction, micro = match.groups()
    if micro is not None:  # "08:04:51,265,847": milliseconds, then microseconds
        if len(fraction) != 3:
            raise ValueError("expected ',mmm,uuu' after the seconds")
        microseconds = int(fraction) * 1000 + int(micro)
    else:
        microseconds = int((fraction or "0")[:6].ljust(6, "0"))
    return datetime(int(year), int(month), int(day), int(hour), int(minute), int(second), microseconds)


_BRACKET_FIELDS: dict[str, tuple[str, Callable[[str], Any]]] = {
    "iso": ("iso", _integer),
    "shutter": ("exposure_time_s", _fraction),
    "fnum": ("fnumber", _coded(100.0)),
    "ev": ("ev", _fraction),
    "ct": ("color_temperature_k", _integer),
    "color_md": ("color_mode", str),
    "focal_len": ("focal_length_35mm_mm", _coded(10.0)),
    "latitude": ("latitude_deg", _latitude),
    "longitude": ("longitude_deg", _longitude),
    "longtitude": ("longitude_deg", _longitude),
    "rel_alt": ("relative_altitude_m", _number),
    "altitude": ("relative_altitude_m", _number),
    "abs_alt": ("absolute_altitude_m", _number),
    "gb_yaw": ("gimbal_yaw_deg", _number),
    "gb_pitch": ("gimbal_pitch_deg", _number),
    "gb_roll": ("gimbal_roll_deg", _number),
}
_COMMA_STYLE: tuple[tuple[re.Pattern[str], str, str, Callable[[str], Any]], ...] = (
    # camera settings and height of the comma and function styles: (regex, field, label, conversion)
    (re.compile(r"(?<![\w.])F/([^,\s]+)"), "fnumber", "F/", _number),
    (re.compile(r"\bFnum:([^,\s]+)"), "fnumber", "Fnum", _number),
    (re.compile(r"\bSS\s+([^,\s]+)"), "exposure_time_s", "SS", _reciprocal),
    (re.compile(r"\bShutter:([^,\s]+)"), "exposure_time_s", "Shutter", _reciprocal),
    (re.compile(r"\bISO[:\s]\s*([^,\s]+)"), "iso", "ISO", _integer),
    (re.compile(r"\bEV\s+([^,\s]+)"), "ev", "EV", _fraction),
    (re.compile(r"\bEV:([^,\s]*)"), "ev", "EV", _fraction),
    (re.compile(r"(?<![\w.])H\s+([^,\s]+)"), "relative_altitude_m", "H", lambda t: _number(t, unit="m")),
)
