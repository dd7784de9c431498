"""Read and write the PIVOT v1 calibration JSON (`*_calibration.json`), the format v1 users have.

A v1 file is one flat JSON object::

    {"camera_type": "OPENCV", "h": 3024, "w": 4032, "fx": ..., "fy": ..., "cx": ..., "cy": ...,
     "k1": ..., "k2": ..., "p1": ..., "p2": ..., "k3": ..., "RMS": ...}

`camera_type` and the keys each one needs (`V1_CAMERA_TYPES`, `V1_PINHOLE_KEYS`; documented for users in
`docs/calibration.md`):

| `camera_type`    | pinhole keys      | distortion keys      | `RMS`    |
| ---------------- | ----------------- | -------------------- | -------- |
| `OPENCV`         | `fx fy cx cy`     | `k1 k2 p1 p2 k3`     | required |
| `OPENCV_FISHEYE` | `fx fy cx cy`     | `k1 k2 k3 k4`        | required |
| `PINHOLE`        | `fx fy cx cy`     | none                 | optional |
| `SIMPLE_PINHOLE` | `f cx cy`         | none                 | optional |
| `SIMPLE_RADIAL`  | `f cx cy`         | `k1`                 | optional |

`OPENCV` is OpenCV's pinhole model with its 5-term distortion, `OPENCV_FISHEYE` OpenCV's fisheye model;
the other three are COLMAP's models of the same names (a calibration from another tool, or a lens known to
be distortion-free). `w` and `h` are the image size and `RMS` the reprojection RMS of the calibration, all
in pixels. The first two are v1's own types, whose files always carry an `RMS`; the others were added for
calibrations from elsewhere, which may not state one (`RMS` absent or null). Keys may come in any order;
unknown keys are ignored.

Mapping to `Intrinsics` (COLMAP models, source `calibrated`, `rms_px` = `RMS`):

- `OPENCV` with `k3 == 0` becomes COLMAP `OPENCV` (fx fy cx cy k1 k2 p1 p2);
- `OPENCV` with `k3 != 0` becomes COLMAP `FULL_OPENCV` (fx fy cx cy k1 k2 p1 p2 k3 0 0 0), which is the
  same polynomial, so nothing is lost. COLMAP has no model with exactly `k1 k2 p1 p2 k3`, and its mapper
  frees or holds the distortion of every camera at once, never k4-k6 alone: so `pivot process` holds such
  a camera constant by default (`sfm.mapping.RefineIntrinsics.AUTO`), which keeps k3 and keeps k4-k6 at 0;
- `OPENCV_FISHEYE` becomes COLMAP `OPENCV_FISHEYE` with all four k (v1's own export dropped k4);
- `PINHOLE`, `SIMPLE_PINHOLE` and `SIMPLE_RADIAL` (`k1` is COLMAP's `k`) become the COLMAP models of the
  same names.

Principal point convention. v1 calibrations come from OpenCV, where the centre of the top-left pixel is
at (0, 0); COLMAP, and so `Intrinsics`, put it at (0.5, 0.5). Reading therefore adds half a pixel,
`cx_colmap = cx_v1 + 0.5` and `cy_colmap = cy_v1 + 0.5`, and writing subtracts it again. Focal lengths and
distortion coefficients are the same in both conventions. The subtraction is exact in floating point
for any cx, cy >= 1 px, so `Intrinsics -> file -> Intrinsics` gives back identical numbers; the other
way round (`file -> Intrinsics -> file`) is exact whenever `cx_v1 + 0.5` is representable, which holds
for every principal point of a real image (it fails only within one ulp below a power of two).

The writer emits the layout of the v1 files (4-space indent, keys `camera_type h w fx fy cx cy`, then
the distortion, then `RMS`) and writes atomically.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pivot_testbed import jsonio
from pivot_testbed.fsutil import atomic_write_text
from pivot_testbed.geometry.camera_models import PIXEL_CENTRE_OFFSET
from pivot_testbed.scene.enums import CameraModel, CaptureMode, IntrinsicsSource, LensType
from pivot_testbed.scene.model import Intrinsics

V1_CAMERA_TYPES: dict[str, tuple[str, ...]] = {
    "OPENCV": ("k1", "k2", "p1", "p2", "k3"),
    "OPENCV_FISHEYE": ("k1", "k2", "k3", "k4"),
    "PINHOLE": (),
    "SIMPLE_PINHOLE": (),
    "SIMPLE_RADIAL": ("k1",),
}
"""The `camera_type` values and the distortion keys each one carries."""

V1_PINHOLE_KEYS: dict[str, tuple[str, ...]] = {
    "OPENCV": ("fx", "fy", "cx", "cy"),
    "OPENCV_FISHEYE": ("fx", "fy", "cx", "cy"),
    "PINHOLE": ("fx", "fy", "cx", "cy"),
    "SIMPLE_PINHOLE": ("f", "cx", "cy"),
    "SIMPLE_RADIAL": ("f", "cx", "cy"),
}
"""The pinhole keys of each `camera_type` (one focal length `f` for the SIMPLE_* models)."""

RMS_REQUIRED = frozenset({"OPENCV", "OPENCV_FISHEYE"})
"""The camera types whose files must state `RMS` (v1's own; the others may leave it out)."""


def calibration_keys_help() -> str:
    """One line listing every `camera_type` with its keys, for error messages."""
    parts = []
    for camera_type, distortion in V1_CAMERA_TYPES.items():
        rms = "RMS" if camera_type in RMS_REQUIRED else "[RMS]"
        parts.append(f"{camera_type}: {' '.join(('w', 'h', *V1_PINHOLE_KEYS[camera_type], *distortion, rms))}")
    return "; ".join(parts)


MISSING_CALIBRATION_HINT = (
    "Give a file with `pivot process --calibration TRAJECTORY=FILE`, or put one of that name in the capture "
    f"folder (a JSON object; keys by camera_type: {calibration_keys_help()}; docs/calibration.md)"
)
"""How a user supplies a calibration, for the errors that find none."""

_FILE_SUFFIX = "_calibration.json"


class V1CalibrationError(ValueError):
    """A v1 calibration file that cannot be read, or intrinsics that v1 cannot represent."""


def _number(path: Path, data: Mapping[str, Any], key: str) -> float:
    if key not in data:
        raise V1CalibrationError(f"{path}: missing key {key!r}")
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise V1CalibrationError(f"{path}: key {key!r} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise V1CalibrationError(f"{path}: key {key!r} must be finite, got {value!r}")
    return float(value)


def _size(path: Path, data: Mapping[str, Any], key: str) -> int:
    value = _number(path, data, key)
    if not value.is_integer():
        raise V1CalibrationError(f"{path}: key {key!r} must be a whole number of pixels, got {data[key]!r}")
    if value <= 0:
        raise V1CalibrationError(f"{path}: key {key!r} must be a positive image size in pixels, got {data[key]!r}")
    return int(value)


def read_v1_calibration(path: str | os.PathLike[str]) -> Intrinsics:
    """Read a v1 calibration file as `Intrinsics` (source `calibrated`, COLMAP pixel convention).

    Raises `V1CalibrationError` naming the file and the key on a missing key, a non-numeric or
    non-finite value, an unknown `camera_type` or a non-positive image size; `FileNotFoundError` when
    the file does not exist.
    """
    source = Path(path)
    try:
        data = jsonio.read_json(source)
    except jsonio.JsonFileError as error:
        raise V1CalibrationError(str(error)) from error
    if not isinstance(data, dict):
        raise V1CalibrationError(f"{source}: expected a JSON object, got {type(data).__name__}")
    if "camera_type" not in data:
        raise V1CalibrationError(f"{source}: missing key 'camera_type'")
    camera_type = data["camera_type"]
    if camera_type not in V1_CAMERA_TYPES:
        known = ", ".join(V1_CAMERA_TYPES)
        raise V1CalibrationError(f"{source}: key 'camera_type' is {camera_type!r}; expected one of {known}")
    width = _size(source, data, "w")
    height = _size(source, data, "h")
    pinhole = {key: _number(source, data, key) for key in V1_PINHOLE_KEYS[camera_type]}
    fx, fy = (pinhole["f"], pinhole["f"]) if "f" in pinhole else (pinhole["fx"], pinhole["fy"])
    distortion = {key: _number(source, data, key) for key in V1_CAMERA_TYPES[camera_type]}
    optional_rms = camera_type not in RMS_REQUIRED and data.get("RMS") is None
    rms_px = None if optional_rms else _number(source, data, "RMS")
    try:
        return intrinsics_from_v1(
            camera_type, width, height, (fx, fy, pinhole["cx"], pinhole["cy"]), distortion, rms_px
        )
    except ValueError as error:
        raise V1CalibrationError(f"{source}: {error}") from error


def intrinsics_from_v1(
    camera_type: str,
    width: int,
    height: int,
    pinhole_opencv: tuple[float, float, float, float],
    distortion: Mapping[str, float],
    rms_px: float | None = None,
) -> Intrinsics:
    """Calibrated `Intrinsics` from v1 calibration values (the mapping described in the module docstring).

    `pinhole_opencv` is fx fy cx cy with the principal point in OpenCV's convention (as v1 stores it; for the
    SIMPLE_* types fx must equal fy); `distortion` holds the keys `V1_CAMERA_TYPES[camera_type]` lists.
    Raises ValueError for an unknown camera type, a missing distortion key or values `Intrinsics` rejects.
    """
    if camera_type not in V1_CAMERA_TYPES:
        raise ValueError(f"camera type {camera_type!r}; expected one of {', '.join(V1_CAMERA_TYPES)}")
    missing = [key for key in V1_CAMERA_TYPES[camera_type] if key not in distortion]
    if missing:
        raise ValueError(f"{camera_type} calibration lacks distortion key(s) {', '.join(missing)}")
    fx, fy, cx, cy = pinhole_opencv
    pinhole = [fx, fy, cx + PIXEL_CENTRE_OFFSET, cy + PIXEL_CENTRE_OFFSET]
    if camera_type in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL"):
        if fx != fy:
            raise ValueError(f"{camera_type} has one focal length, got fx={fx} and fy={fy}")
        model = CameraModel(camera_type)
        params = pinhole[1:] + [distortion[k] for k in V1_CAMERA_TYPES[camera_type]]
    elif camera_type == "PINHOLE":
        model = CameraModel.PINHOLE
        params = pinhole
    elif camera_type == "OPENCV_FISHEYE":
        model = CameraModel.OPENCV_FISHEYE
        params = pinhole + [distortion[k] for k in ("k1", "k2", "k3", "k4")]
    elif distortion["k3"] == 0.0:
        model = CameraModel.OPENCV
        params = pinhole + [distortion[k] for k in ("k1", "k2", "p1", "p2")]
    else:
        model = CameraModel.FULL_OPENCV
        params = pinhole + [distortion[k] for k in ("k1", "k2", "p1", "p2", "k3")] + [0.0, 0.0, 0.0]
    return Intrinsics(
        model=model, width=width, height=height, params=params, source=IntrinsicsSource.CALIBRATED, rms_px=rms_px
    )


def _v1_fields(intrinsics: Intrinsics) -> tuple[str, dict[str, float]]:
    """The v1 camera type and distortion keys (in file order) of `intrinsics`."""
    d = intrinsics.distortion
    if intrinsics.model in (CameraModel.PINHOLE, CameraModel.SIMPLE_PINHOLE):
        return intrinsics.model.value, {}
    if intrinsics.model is CameraModel.SIMPLE_RADIAL:
        return "SIMPLE_RADIAL", {"k1": d["k"]}
    if intrinsics.model is CameraModel.OPENCV_FISHEYE:
        return "OPENCV_FISHEYE", {k: d[k] for k in ("k1", "k2", "k3", "k4")}
    if intrinsics.model is CameraModel.OPENCV:
        return "OPENCV", {"k1": d["k1"], "k2": d["k2"], "p1": d["p1"], "p2": d["p2"], "k3": 0.0}
    if intrinsics.model is CameraModel.FULL_OPENCV:
        extra = {k: d[k] for k in ("k4", "k5", "k6") if d[k] != 0.0}
        if extra:
            raise V1CalibrationError(
                f"FULL_OPENCV intrinsics with rational terms {extra} cannot be written as a v1 OPENCV calibration "
                "(v1 stores k1 k2 p1 p2 k3 only)"
            )
        return "OPENCV", {k: d[k] for k in ("k1", "k2", "p1", "p2", "k3")}
    raise V1CalibrationError(
        f"camera model {intrinsics.model.value} has no calibration file form "
        "(use OPENCV, FULL_OPENCV, OPENCV_FISHEYE, PINHOLE, SIMPLE_PINHOLE or SIMPLE_RADIAL)"
    )


def v1_calibration_document(intrinsics: Intrinsics) -> dict[str, Any]:
    """The v1 JSON object for `intrinsics` (principal point moved to OpenCV's convention).

    Raises `V1CalibrationError` for a model v1 cannot store or when `rms_px` is unknown for a type that
    requires `RMS` (OPENCV, OPENCV_FISHEYE); the other types leave `RMS` out when it is unknown.
    """
    camera_type, distortion = _v1_fields(intrinsics)
    if intrinsics.rms_px is None and camera_type in RMS_REQUIRED:
        raise V1CalibrationError("v1 calibration files require an RMS; the intrinsics have rms_px=None")
    focal = {"f": intrinsics.fx} if "f" in V1_PINHOLE_KEYS[camera_type] else {"fx": intrinsics.fx, "fy": intrinsics.fy}
    document: dict[str, Any] = {
        "camera_type": camera_type,
        "h": intrinsics.height,
        "w": intrinsics.width,
        **focal,
        "cx": intrinsics.cx - PIXEL_CENTRE_OFFSET,
        "cy": intrinsics.cy - PIXEL_CENTRE_OFFSET,
        **distortion,
    }
    if intrinsics.rms_px is not None:
        document["RMS"] = intrinsics.rms_px
    return document


def write_v1_calibration(path: str | os.PathLike[str], intrinsics: Intrinsics) -> None:
    """Write `intrinsics` as a v1 calibration file, atomically (the inverse of `read_v1_calibration`)."""
    document = v1_calibration_document(intrinsics)
    atomic_write_text(path, jsonio.dumps(document, str(path), indent=4) + "\n")


def v1_calibration_name(capture_mode: CaptureMode | str, aspect_ratio: str, lens_type: LensType | str) -> str:
    """The v1 file name for a capture mode, an aspect ratio (`16:9`, `4:3`) and a lens type.

    For example `(video_frames, 16:9, wide_fov)` gives `video_camera_16_9_WFOV_calibration.json` and
    `(photos, 4:3, standard_fov)` gives `images_camera_4_3_calibration.json`.
    """
    mode = CaptureMode(capture_mode)
    lens = LensType(lens_type)
    parts = aspect_ratio.split(":")
    if len(parts) != 2 or not all(part.isdigit() for part in parts):
        raise ValueError(f"aspect ratio {aspect_ratio!r} is not of the form 'W:H' (e.g. '16:9')")
    prefix = "video_camera_" if mode is CaptureMode.VIDEO_FRAMES else "images_camera_"
    lens_tag = "WFOV_" if lens is LensType.WIDE_FOV else ""
    return f"{prefix}{parts[0]}_{parts[1]}_{lens_tag}calibration.json"


def find_v1_calibration(
    folder: str | os.PathLike[str], capture_mode: CaptureMode | str, aspect_ratio: str, lens_type: LensType | str
) -> Path:
    """The path of the v1 calibration file for these capture settings in `folder`.

    Raises `FileNotFoundError` naming the expected file, listing the calibration files that are there, and
    saying how to give one (`--calibration TRAJECTORY=FILE`) and which keys a file holds.
    """
    directory = Path(folder)
    name = v1_calibration_name(capture_mode, aspect_ratio, lens_type)
    candidate = directory / name
    if candidate.is_file():
        return candidate
    if not directory.is_dir():
        raise FileNotFoundError(f"calibration folder {directory} does not exist (looking for {name})")
    present = sorted(p.name for p in directory.glob(f"*{_FILE_SUFFIX}"))
    listing = ", ".join(present) if present else f"no *{_FILE_SUFFIX} files"
    raise FileNotFoundError(f"no {name} in {directory}; it has: {listing}. {MISSING_CALIBRATION_HINT}")
