"""The generic device adapter (``capture_device: generic``): images plus a CSV of their poses.

Users' documentation: ``docs/generic-adapter.md``. The trajectory folder holds the images and ``poses.csv``,
one row per image, in capture order::

    # origin: 46.5, 7.25, 500.0
    image,east_m,north_m,up_m,qw,qx,qy,qz,timestamp
    IMG_0001.JPG,0.0,0.0,30.0,0.0,0.7071068,-0.7071068,0.0,2026-12-13T10:15:00+01:00

Columns (names exact; an unknown column is an error, so that a typo cannot pass):

- ``image``: the file name, in the trajectory folder.
- the position, one of: ``latitude_deg, longitude_deg, height_m`` (WGS84, ellipsoidal height in metres),
  or ``east_m, north_m, up_m`` (local East-North-Up metres about an origin that a comment line
  ``# origin: latitude_deg, longitude_deg, height_m`` states; converted to WGS84 exactly, through pymap3d).
  That origin is handed on (`TrajectoryFiles.origin`) and becomes the scene's origin, so the scene's ENU
  coordinates are the CSV's own (not re-centred on the first, noisy, fix).
- the camera attitude, optional, one of: ``yaw_deg, pitch_deg, roll_deg`` (DJI convention: yaw clockwise
  from north, pitch -90 = nadir, NED_from_FRD = Rz(yaw) Ry(pitch) Rx(roll)), or ``qw, qx, qy, qz`` (the
  world_from_cam rotation, ENU world, OpenCV camera axes, scalar first, unit norm within 1e-3). Without
  attitude columns, or on a row whose attitude cells are all empty, the frame is position-only (its
  measured pose has an unknown rotation, `Pose.rotation_unknown`); a row with only some of them is an error.
- optional: ``timestamp`` (ISO 8601; without a zone it is taken at ``utc_offset_hours``),
  ``horizontal_accuracy_m``, ``vertical_accuracy_m`` (1-sigma, metres), ``yaw_accuracy_deg``,
  ``tilt_accuracy_deg`` (1-sigma of the yaw and of pitch / roll, degrees: the geo-registration's per-frame
  attitude noise, instead of its DJI defaults). An accuracy must be > 0 (a stated 0 would be an exact
  measurement, with an infinite weight); an empty cell means not stated (then the defaults).

Without a calibration file, the first image's EXIF focal length (with a known sensor, or its 35 mm
equivalent) gives the intrinsics (`capture.image_intrinsics`; `TrajectoryFiles.camera`).

RawReadings has no field for a quaternion, so a quaternion is stored as the DJI angles of the same
rotation (`dji_angles_from_rotation`): the rotation is recovered from them to rounding (at nadir, where
yaw and roll merge, as a different split of the same rotation). The camera attitude goes into the
``gimbal_*`` fields (``attitude_source`` ``csv:gimbal``); the CSV has no aircraft attitude, so
``yaw_source = flight`` is refused. ``height_m`` goes into ``absolute_altitude_m``
(``position_source`` ``csv``). Errors name the CSV, its line and the column.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial.transform import Rotation

from pivot_testbed.capture.adapter import AdapterOptions, CapturedFrame, TrajectoryFiles
from pivot_testbed.capture.image_intrinsics import exif_camera_tags
from pivot_testbed.geometry.dji import dji_angles_from_rotation
from pivot_testbed.geometry.geodesy import geodetic_from_enu
from pivot_testbed.scene.enums import YawSource
from pivot_testbed.scene.model import GeodeticOrigin, RawReadings, TrajectoryMetadata

GENERIC_DEVICE = "generic"
POSES_CSV = "poses.csv"
IMAGE_SUFFIXES = frozenset({".jpg", ".jpeg", ".png", ".tif", ".tiff"})

WGS84_COLUMNS = ("latitude_deg", "longitude_deg", "height_m")
ENU_COLUMNS = ("east_m", "north_m", "up_m")
ANGLE_COLUMNS = ("yaw_deg", "pitch_deg", "roll_deg")
QUATERNION_COLUMNS = ("qw", "qx", "qy", "qz")
ACCURACY_COLUMNS = ("horizontal_accuracy_m", "vertical_accuracy_m", "yaw_accuracy_deg", "tilt_accuracy_deg")
OPTIONAL_COLUMNS = ("timestamp", *ACCURACY_COLUMNS)
_KNOWN = ("image", *WGS84_COLUMNS, *ENU_COLUMNS, *ANGLE_COLUMNS, *QUATERNION_COLUMNS, *OPTIONAL_COLUMNS)
_QUATERNION_NORM_TOLERANCE = 1e-3
_SYSTEM_NAMES = frozenset({".ds_store", "thumbs.db", "desktop.ini"})


class GenericAdapter:
    """Reads a folder of images with ``poses.csv`` (see the module doc)."""

    def __init__(self, name: str = GENERIC_DEVICE) -> None:
        self.name = name

    def read_trajectory(
        self, folder: Path, name: str, metadata: TrajectoryMetadata, options: AdapterOptions
    ) -> TrajectoryFiles:
        """The frames of ``poses.csv``, in its row order.

        Raises:
            ValueError: the folder or CSV is missing, ``yaw_source`` is ``flight``, or the CSV is
                malformed / names a missing or undecodable image (CSV, line and column named).
        """
        folder = Path(folder)
        table = folder / POSES_CSV
        if not table.is_file():
            raise ValueError(f"trajectory {name!r}: {table} not found (the generic adapter reads the poses from it)")
        if options.yaw_source is YawSource.FLIGHT:
            raise ValueError(
                f"{table}: the CSV gives the camera's attitude only; yaw_source=flight needs an aircraft yaw"
            )
        origin, rows = _read_rows(table, options)
        frames = [CapturedFrame(source=row.image, raw=row.raw, timestamp=row.timestamp) for row in rows]
        if not frames:
            raise ValueError(f"{table}: no image row")
        used = [table, *(frame.source for frame in frames)]
        chosen = set(used)
        others = [path for path in sorted(folder.iterdir()) if path not in chosen]
        recognised = [path for path in others if path.is_file() and _is_system_file(path)]
        return TrajectoryFiles(
            frames=frames,
            used=used,
            recognised=recognised,
            unrecognised=[path for path in others if path not in recognised],
            camera=exif_camera_tags(frames[0].source),
            origin=origin,
        )


@dataclass(frozen=True)
class _Row:
    image: Path
    raw: RawReadings
    timestamp: datetime | None


@dataclass(frozen=True)
class _Cells:
    """One CSV row by column name, with where it is, for errors."""

    table: Path
    line: int
    cells: dict[str, str]

    def error(self, column: str, reason: str) -> ValueError:
        return ValueError(f"{self.table}:{self.line}: column {column!r}: {reason}")

    def number(self, column: str) -> float:
        text = self.cells[column].strip()
        try:
            value = float(text)
        except ValueError:
            raise self.error(column, f"not a number: {text!r}") from None
        if not math.isfinite(value):
            raise self.error(column, f"not a finite number: {text!r}")
        return value

    def accuracy(self, column: str) -> float | None:
        """An optional accuracy cell: None when empty, else a number > 0."""
        if not self.cells.get(column, "").strip():
            return None
        value = self.number(column)
        if value <= 0:
            raise self.error(column, f"an accuracy must be > 0 (leave the cell empty when unknown), got {value}")
        return value

    def blank(self, columns: tuple[str, ...]) -> bool:
        """Whether every one of `columns` is empty in this row (an error when only some are)."""
        empty = [column for column in columns if not self.cells[column].strip()]
        if empty and len(empty) < len(columns):
            raise self.error(empty[0], f"empty, but {[c for c in columns if c not in empty]} are not: give all or none")
        return bool(empty)


def _read_rows(table: Path, options: AdapterOptions) -> tuple[GeodeticOrigin | None, list[_Row]]:
    """The CSV's stated origin (if any) and its rows."""
    origin, lines = _data_lines(table)
    return origin, list(_rows(table, origin, lines, options))


def _rows(
    table: Path, origin: GeodeticOrigin | None, lines: list[tuple[int, str]], options: AdapterOptions
) -> Iterator[_Row]:
    if not lines:
        raise ValueError(f"{table}: no header line")
    header_line, header_text = lines[0]
    header = [name.strip() for name in next(csv.reader([header_text]))]
    position, attitude = _check_header(table, header_line, header, origin)
    seen: dict[str, int] = {}
    zone = timezone(timedelta(hours=options.utc_offset_hours))
    for line, text in lines[1:]:
        values = next(csv.reader([text]))
        if len(values) != len(header):
            raise ValueError(f"{table}:{line}: {len(values)} fields, the header names {len(header)}")
        row = _Cells(table, line, dict(zip(header, values, strict=True)))
        image = _image(row, table.parent, seen)
        latitude, longitude, height = _position(row, position, origin)
        angles = None if attitude is None or row.blank(attitude) else _attitude(row, attitude)
        yaw, pitch, roll = (None, None, None) if angles is None else angles
        raw = RawReadings(
            latitude_deg=latitude,
            longitude_deg=longitude,
            absolute_altitude_m=height,
            gimbal_yaw_deg=yaw,
            gimbal_pitch_deg=pitch,
            gimbal_roll_deg=roll,
            horizontal_accuracy_m=row.accuracy("horizontal_accuracy_m"),
            vertical_accuracy_m=row.accuracy("vertical_accuracy_m"),
            yaw_accuracy_deg=None if angles is None else row.accuracy("yaw_accuracy_deg"),
            tilt_accuracy_deg=None if angles is None else row.accuracy("tilt_accuracy_deg"),
            position_source="csv",
            attitude_source=None if angles is None else "csv:gimbal",
        )
        yield _Row(image=image, raw=raw, timestamp=_timestamp(row, zone))


def _data_lines(table: Path) -> tuple[GeodeticOrigin | None, list[tuple[int, str]]]:
    """The ``# origin:`` comment (if any) and the non-comment, non-blank lines with their numbers."""
    origin: GeodeticOrigin | None = None
    lines: list[tuple[int, str]] = []
    for number, text in enumerate(table.read_text(encoding="utf-8-sig").splitlines(), start=1):
        stripped = text.strip()
        if not stripped:
            continue
        if not stripped.startswith("#"):
            lines.append((number, text))
            continue
        key, colon, value = stripped[1:].partition(":")
        if colon and key.strip().lower() == "origin":
            if origin is not None:
                raise ValueError(f"{table}:{number}: a second '# origin:' line")
            origin = _origin(table, number, value)
    return origin, lines


def _origin(table: Path, line: int, text: str) -> GeodeticOrigin:
    parts = [part.strip() for part in text.split(",")]
    expected = "expected '# origin: latitude_deg, longitude_deg, height_m'"
    try:
        latitude, longitude, height = (float(part) for part in parts)
    except ValueError:
        raise ValueError(f"{table}:{line}: origin: {expected}, got {text.strip()!r}") from None
    if not all(math.isfinite(v) for v in (latitude, longitude, height)) or abs(latitude) > 90 or abs(longitude) > 180:
        raise ValueError(f"{table}:{line}: origin: out of range or not finite: {text.strip()!r}")
    return GeodeticOrigin(latitude_deg=latitude, longitude_deg=longitude, height_m=height)


def _check_header(
    table: Path, line: int, header: list[str], origin: GeodeticOrigin | None
) -> tuple[tuple[str, ...], tuple[str, ...] | None]:
    """Which position and attitude column sets the header uses (attitude None: no attitude columns)."""
    unknown = [name for name in header if name not in _KNOWN]
    if unknown:
        raise ValueError(f"{table}:{line}: unknown column(s) {unknown}; the known ones are {list(_KNOWN)}")
    duplicated = sorted({name for name in header if header.count(name) > 1})
    if duplicated:
        raise ValueError(f"{table}:{line}: column(s) {duplicated} appear more than once")
    if "image" not in header:
        raise ValueError(f"{table}:{line}: missing column 'image'")
    position = _one_set(table, line, header, "position", (WGS84_COLUMNS, ENU_COLUMNS))
    attitude_choices = (ANGLE_COLUMNS, QUATERNION_COLUMNS)
    has_attitude = any(set(columns) & set(header) for columns in attitude_choices)
    attitude = _one_set(table, line, header, "attitude", attitude_choices) if has_attitude else None
    if position == ENU_COLUMNS and origin is None:
        raise ValueError(f"{table}: ENU columns need a '# origin: latitude_deg, longitude_deg, height_m' line")
    return position, attitude


def _one_set(
    table: Path, line: int, header: list[str], what: str, choices: tuple[tuple[str, ...], ...]
) -> tuple[str, ...]:
    started = [columns for columns in choices if set(columns) & set(header)]
    if len(started) > 1:
        raise ValueError(f"{table}:{line}: two {what}s given ({' and '.join(map(str, started))}); keep one")
    if not started:
        options = " or ".join(", ".join(columns) for columns in choices)
        raise ValueError(f"{table}:{line}: missing {what} columns: expected {options}")
    missing = [name for name in started[0] if name not in header]
    if missing:
        raise ValueError(f"{table}:{line}: missing column(s) {missing} of the {what} {started[0]}")
    return started[0]


def _image(row: _Cells, folder: Path, seen: dict[str, int]) -> Path:
    name = row.cells["image"].strip()
    if not name or "/" in name or "\\" in name or name in (".", ".."):
        raise row.error("image", f"expected a file name in the trajectory folder, got {name!r}")
    if name in seen:
        raise row.error("image", f"{name} is listed twice (first on line {seen[name]})")
    seen[name] = row.line
    path = folder / name
    if not path.is_file():
        raise row.error("image", f"{path} not found")
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise row.error("image", f"{name} is not an image ({', '.join(sorted(IMAGE_SUFFIXES))})")
    try:
        with Image.open(path) as img:
            img.draft("RGB", (max(1, img.width // 8), max(1, img.height // 8)))
            img.load()
    except (OSError, SyntaxError) as exc:
        raise row.error("image", f"cannot decode {path} ({exc})") from exc
    return path


def _position(row: _Cells, columns: tuple[str, ...], origin: GeodeticOrigin | None) -> tuple[float, float, float]:
    first, second, third = (row.number(column) for column in columns)
    if columns == WGS84_COLUMNS:
        if not (-90.0 <= first <= 90.0):
            raise row.error("latitude_deg", f"out of [-90, 90]: {first}")
        if not (-180.0 <= second <= 180.0):
            raise row.error("longitude_deg", f"out of [-180, 180]: {second}")
        return first, second, third
    assert origin is not None  # _check_header refuses ENU columns without an origin
    latitude, longitude, height = geodetic_from_enu(np.array([first, second, third]), origin)
    return float(latitude[0]), float(longitude[0]), float(height[0])


def _attitude(row: _Cells, columns: tuple[str, ...]) -> tuple[float, float, float]:
    if columns == ANGLE_COLUMNS:
        yaw, pitch, roll = (row.number(column) for column in columns)
        return yaw, pitch, roll
    w, x, y, z = (row.number(column) for column in columns)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if abs(norm - 1.0) > _QUATERNION_NORM_TOLERANCE:
        raise row.error("qw", f"the quaternion (qw, qx, qy, qz) has norm {norm:.6f}, expected 1")
    yaw_deg, pitch_deg, roll_deg = dji_angles_from_rotation(Rotation.from_quat([x, y, z, w]).as_matrix())
    return float(yaw_deg[0]), float(pitch_deg[0]), float(roll_deg[0])


def _timestamp(row: _Cells, zone: timezone) -> datetime | None:
    text = row.cells.get("timestamp", "").strip()
    if not text:
        return None
    try:
        stamp = datetime.fromisoformat(text)
    except ValueError:
        raise row.error("timestamp", f"not an ISO 8601 time: {text!r}") from None
    return stamp if stamp.tzinfo is not None else stamp.replace(tzinfo=zone)


def _is_system_file(path: Path) -> bool:
    name = path.name.lower()
    return name in _SYSTEM_NAMES or name.startswith("._")
