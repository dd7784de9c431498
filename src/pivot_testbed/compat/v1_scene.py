"""Read and validate a processed PIVOT v1 scene (`scene_data.json` and its images) into typed records.

A v1 processed scene folder, as released::

    scene_data.json
    trajectories/<trajectory>/frame_000000.JPG ...
    sparse_model.ply              COLMAP's sparse points (NED world), named by `pointcloud`
    PYCOLMAP_soft_prior/          database.db, sparse/<n>/ COLMAP models (NED world)

`scene_data.json` is one object: `trajectories` maps each name to its catalogue metadata
(`mandatory_level` ... `capture_mode`, `capture_device`, as in `trajectories_metadata.json`), v1's own
fields (`color_name`, `sampling_method`, `fov_h`, the `average_*` errors, `missing_colmap_frames` ...),
`camera_intrinsic_calibration`, `camera_intrinsic_colmap`, `frames` and `trajectory_metrics`; beside
it sit scene fields (`pointcloud`, `total_frames_number`, `scene_diameter`, `aabb_diagonal`,
`colmap_reg_frames_number`, `pointcloud_number`, `mean_track_length`, `mean_reprojection_error_px` ...).

The file's conventions, which this module keeps (it parses and checks; `v1_import` converts):

- a frame's `measured_pose_c2w` and, when COLMAP registered it, `colmap_pose_c2w` are camera-to-world
  4x4 matrices in a NED world (metres, about the GPS position of one reference image, which the file
  does not record) with OpenGL camera axes (x right, y up, z backward);
- `file_name` is the image path relative to the scene folder (`trajectories/<t>/frame_000000.JPG`;
  early v1 wrote `<t>/frame_000000.JPG`, relative to `trajectories/`, which is also accepted);
- an intrinsics dict has `camera_type`, `w`, `h`, `fl_x`, `fl_y`, `cx`, `cy`, `k1`, `k2`, `k3`, `p1`,
  `p2` (pixels). `camera_intrinsic_calibration` copies the calibration file (numbers, OpenCV principal
  point; for `OPENCV_FISHEYE` v1 kept k1 k2 k3 and dropped k4); `camera_intrinsic_colmap` was read from
  COLMAP's `cameras.txt`, so every value is a string, the principal point is COLMAP's, and for
  `OPENCV_FISHEYE` COLMAP's k3 and k4 sit under `p1` and `p2`. It is null for a trajectory without a
  registered frame. Numbers given as strings are parsed wherever a number is expected;
- `trajectory_metrics[reference]` holds `directed_norm_chamfer_{t,r,tr}_distance`, the directed
  Chamfer distance D(this trajectory -> reference) of COLMAP poses, rounded to 3 decimals.

Every problem raises `V1SceneError` naming the file, the trajectory, the frame (index and file name),
the field, what was expected and what was found; a missing folder or `scene_data.json` raises
`FileNotFoundError`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pivot_testbed import jsonio
from pivot_testbed.compat.v1_metadata import metadata_from_v1
from pivot_testbed.scene.model import TrajectoryMetadata, check_rotation

SCENE_DATA_FILE = "scene_data.json"
TRAJECTORIES_DIR = "trajectories"
DEFAULT_POINTCLOUD = "sparse_model.ply"
COLMAP_DIR = "PYCOLMAP_soft_prior"

FRAME_ERROR_FIELDS = (
    "rot_error",
    "rot_error_yaw",
    "rot_error_pitch",
    "rot_error_roll",
    "camera_center_error_distance",
    "camera_center_error_x",
    "camera_center_error_y",
    "camera_center_error_z",
)
"""v1's per-frame measured-vs-COLMAP differences (degrees, metres in NED), checked to be numbers."""

CHAMFER_KEYS = {
    "t": "directed_norm_chamfer_t_distance",
    "r": "directed_norm_chamfer_r_distance",
    "tr": "directed_norm_chamfer_tr_distance",
}
"""Variant -> key of `trajectory_metrics[reference]`."""

_METADATA_KEYS = (set(TrajectoryMetadata.model_fields) - {"resolution"}) | {"res"}
_STRUCTURE_KEYS = {"frames", "camera_intrinsic_calibration", "camera_intrinsic_colmap", "trajectory_metrics"}
_FOCAL_KEYS = {"fx": ("fl_x", "fx"), "fy": ("fl_y", "fy")}
_DISTORTION_KEYS = ("k1", "k2", "k3", "k4", "k5", "k6", "p1", "p2")
_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")

FloatArray = NDArray[np.float64]


class V1SceneError(ValueError):
    """A v1 scene that cannot be imported; the message names the file, trajectory, frame and field."""


@dataclass(frozen=True)
class V1Camera:
    """One `camera_intrinsic_*` dict, parsed: pixels, principal point as v1 stored it."""

    camera_type: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: dict[str, float]
    """The distortion keys present (`k1 k2 k3 p1 p2`, and `k4` ... where given), under v1's names."""


@dataclass(frozen=True)
class V1Frame:
    """One entry of a trajectory's `frames`, in capture order."""

    index: int
    file_name: str
    """As recorded (relative to the scene folder, or early v1: to `trajectories/`)."""
    image: Path
    """The image file it names (checked to exist)."""
    measured_c2w: FloatArray
    """(4, 4) camera-to-world, NED world, OpenGL camera axes."""
    colmap_c2w: FloatArray | None
    """Same conventions; None when COLMAP did not register the frame."""
    errors: dict[str, float] = field(default_factory=dict)
    """The `FRAME_ERROR_FIELDS` present, as recorded."""


@dataclass(frozen=True)
class V1Trajectory:
    name: str
    metadata: TrajectoryMetadata
    calibration: V1Camera
    colmap: V1Camera | None
    frames: tuple[V1Frame, ...]
    chamfer: dict[str, dict[str, float]]
    """Reference trajectory -> variant (`t`, `r`, `tr`) -> D(this -> reference), as recorded (may be NaN)."""
    recorded: dict[str, Any]
    """v1's other trajectory fields (colour, sampling, fields of view, average errors ...), as recorded."""


@dataclass(frozen=True)
class V1Scene:
    folder: Path
    file: Path
    trajectories: tuple[V1Trajectory, ...]
    pointcloud: Path | None
    """The sparse point cloud (`pointcloud`, else `sparse_model.ply` if present); checked to exist."""
    recorded: dict[str, Any]
    """Every scene field other than `trajectories`, as recorded."""
    sparse_points: int | None
    mean_track_length: float | None
    mean_reprojection_error_px: float | None


def _problem(file: Path, where: str, message: str) -> V1SceneError:
    return V1SceneError(f"{file}: {where}: {message}")


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def parse_number(value: Any, file: Path, where: str, finite: bool = True) -> float:
    """A JSON number, or a string holding one (v1 stores some numbers as strings)."""
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise _problem(file, where, f"expected a number, got {_shown(value)}")
    if isinstance(value, str):
        try:
            number = float(value.strip())
        except ValueError:
            raise _problem(file, where, f"expected a number (or a string holding one), got {_shown(value)}") from None
    else:
        number = float(value)
    if finite and not math.isfinite(number):
        raise _problem(file, where, f"expected a finite number, got {_shown(value)}")
    return number


def parse_size(value: Any, file: Path, where: str) -> int:
    """A positive whole number of pixels (a number or a string holding one)."""
    number = parse_number(value, file, where)
    if not number.is_integer() or number <= 0:
        raise _problem(file, where, f"expected a positive whole number of pixels, got {_shown(value)}")
    return int(number)


def parse_count(value: Any, file: Path, where: str) -> int:
    """A whole number >= 0 (a number or a string holding one)."""
    number = parse_number(value, file, where)
    if not number.is_integer() or number < 0:
        raise _problem(file, where, f"expected a whole number >= 0, got {_shown(value)}")
    return int(number)


def parse_pose(value: Any, file: Path, where: str) -> FloatArray:
    """A rigid 4x4 camera-to-world matrix (list of 4 rows of 4 numbers, last row 0 0 0 1)."""
    expected = "expected a 4x4 matrix (a list of 4 rows of 4 numbers)"
    if not isinstance(value, list):
        raise _problem(file, where, f"{expected}, got {_shown(value)}")
    if len(value) != 4:
        raise _problem(file, where, f"{expected}, got {len(value)} rows")
    for r, row in enumerate(value):
        if not isinstance(row, list) or len(row) != 4:
            got = f"{len(row)} entries" if isinstance(row, list) else _shown(row)
            raise _problem(file, where, f"{expected}, row {r} has {got}")
    matrix = np.array(
        [[parse_number(x, file, f"{where}[{r}][{c}]") for c, x in enumerate(row)] for r, row in enumerate(value)]
    )
    if not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise _problem(file, where, f"expected a rigid transform with last row [0, 0, 0, 1], got {matrix[3].tolist()}")
    try:
        check_rotation(matrix[:3, :3])
    except ValueError as error:
        raise _problem(file, where, f"expected a rigid transform: {error}") from None
    return matrix


def parse_camera(value: Any, file: Path, where: str) -> V1Camera:
    """A `camera_intrinsic_*` dict (numbers or numeric strings; `fl_x`/`fl_y`, or `fx`/`fy`)."""
    if not isinstance(value, dict):
        raise _problem(file, where, f"expected an object of intrinsics fields, got {_shown(value)}")
    camera_type = value.get("camera_type")
    if not isinstance(camera_type, str) or not camera_type.strip():
        raise _problem(file, f"{where}.camera_type", f"expected a camera model name, got {_shown(camera_type)}")
    for key in ("w", "h", "cx", "cy"):
        if key not in value:
            raise _problem(file, where, f"missing field {key!r}")
    focal: dict[str, float] = {}
    for name, keys in _FOCAL_KEYS.items():
        found = next((k for k in keys if k in value), None)
        if found is None:
            raise _problem(file, where, f"missing field {keys[0]!r}")
        focal[name] = parse_number(value[found], file, f"{where}.{found}")
    return V1Camera(
        camera_type=camera_type.strip(),
        width=parse_size(value["w"], file, f"{where}.w"),
        height=parse_size(value["h"], file, f"{where}.h"),
        fx=focal["fx"],
        fy=focal["fy"],
        cx=parse_number(value["cx"], file, f"{where}.cx"),
        cy=parse_number(value["cy"], file, f"{where}.cy"),
        distortion={k: parse_number(value[k], file, f"{where}.{k}") for k in _DISTORTION_KEYS if k in value},
    )


def _image_path(folder: Path, file_name: Any, file: Path, where: str) -> tuple[str, Path]:
    if not isinstance(file_name, str) or not file_name:
        raise _problem(file, f"{where}.file_name", f"expected an image path, got {_shown(file_name)}")
    relative = PurePosixPath(file_name)
    if "\\" in file_name or relative.is_absolute() or ".." in relative.parts:
        raise _problem(file, f"{where}.file_name", f"image path {file_name!r} must stay inside the scene folder")
    candidates = [folder / relative]
    if relative.parts[0] != TRAJECTORIES_DIR:
        candidates.append(folder / TRAJECTORIES_DIR / relative)
    for candidate in candidates:
        if candidate.is_file():
            return file_name, candidate
    looked = " or ".join(str(c) for c in candidates)
    raise _problem(file, f"{where}.file_name", f"image {file_name!r} not found (looked for {looked})")


def _frame(folder: Path, trajectory: str, index: int, entry: Any, file: Path) -> V1Frame:
    where = f"trajectory {trajectory!r}, frames[{index}]"
    if not isinstance(entry, dict):
        raise _problem(file, where, f"expected a frame object, got {_shown(entry)}")
    file_name, image = _image_path(folder, entry.get("file_name"), file, where)
    where = f"{where} ({file_name})"
    if "measured_pose_c2w" not in entry:
        raise _problem(file, where, "missing field 'measured_pose_c2w'")
    measured = parse_pose(entry["measured_pose_c2w"], file, f"{where}.measured_pose_c2w")
    colmap_value = entry.get("colmap_pose_c2w")
    colmap = None if colmap_value is None else parse_pose(colmap_value, file, f"{where}.colmap_pose_c2w")
    errors = {
        key: parse_number(entry[key], file, f"{where}.{key}", finite=False)
        for key in FRAME_ERROR_FIELDS
        if entry.get(key) is not None
    }
    return V1Frame(index, file_name, image, measured, colmap, errors)


def _chamfer(value: Any, names: set[str], file: Path, where: str) -> dict[str, dict[str, float]]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise _problem(
            file, where, f"expected an object mapping reference trajectories to distances, got {_shown(value)}"
        )
    out: dict[str, dict[str, float]] = {}
    for reference, entry in value.items():
        here = f"{where}.{reference}"
        if reference not in names:
            raise _problem(file, here, f"unknown reference trajectory {reference!r}")
        if not isinstance(entry, dict):
            raise _problem(file, here, f"expected an object of distances, got {_shown(entry)}")
        out[reference] = {
            variant: parse_number(entry[key], file, f"{here}.{key}", finite=False)
            for variant, key in CHAMFER_KEYS.items()
            if entry.get(key) is not None
        }
    return out


def _trajectory(folder: Path, name: str, entry: Any, names: set[str], file: Path) -> V1Trajectory:
    where = f"trajectory {name!r}"
    if not _NAME.match(name):
        raise _problem(file, where, "a trajectory name may hold only letters, digits, '_', '.' and '-'")
    if not isinstance(entry, dict):
        raise _problem(file, where, f"expected an object of trajectory fields, got {_shown(entry)}")
    try:
        metadata = metadata_from_v1(name, {k: v for k, v in entry.items() if k in _METADATA_KEYS}, file)
    except ValueError as error:
        raise V1SceneError(str(error)) from None
    if "camera_intrinsic_calibration" not in entry:
        raise _problem(file, where, "missing field 'camera_intrinsic_calibration'")
    calibration = parse_camera(entry["camera_intrinsic_calibration"], file, f"{where}, camera_intrinsic_calibration")
    colmap_value = entry.get("camera_intrinsic_colmap")
    colmap = None if colmap_value is None else parse_camera(colmap_value, file, f"{where}, camera_intrinsic_colmap")
    frames_value = entry.get("frames")
    if not isinstance(frames_value, list) or not frames_value:
        raise _problem(file, f"{where}.frames", f"expected a non-empty list of frames, got {_shown(frames_value)}")
    frames = tuple(_frame(folder, name, i, frame, file) for i, frame in enumerate(frames_value))
    seen: dict[str, int] = {}
    for frame in frames:
        basename = frame.image.name
        if basename in seen:
            raise _problem(
                file,
                f"{where}, frames[{frame.index}] ({frame.file_name})",
                f"image name {basename!r} already used by frames[{seen[basename]}]",
            )
        seen[basename] = frame.index
    chamfer = _chamfer(entry.get("trajectory_metrics"), names, file, f"{where}.trajectory_metrics")
    recorded = {k: v for k, v in entry.items() if k not in _METADATA_KEYS and k not in _STRUCTURE_KEYS}
    return V1Trajectory(name, metadata, calibration, colmap, frames, chamfer, recorded)


def _optional_number(document: dict[str, Any], key: str, file: Path) -> float | None:
    value = document.get(key)
    return None if value is None else parse_number(value, file, key)


def _pointcloud(folder: Path, document: dict[str, Any], file: Path) -> Path | None:
    name = document.get("pointcloud")
    if name is None:
        default = folder / DEFAULT_POINTCLOUD
        return default if default.is_file() else None
    if not isinstance(name, str) or not name or ".." in PurePosixPath(name).parts or PurePosixPath(name).is_absolute():
        raise _problem(file, "pointcloud", f"expected a file name inside the scene folder, got {_shown(name)}")
    path = folder / name
    if not path.is_file():
        raise _problem(file, "pointcloud", f"point cloud {name!r} not found (looked for {path})")
    return path


def read_v1_scene(folder: str | Path) -> V1Scene:
    """Read `folder/scene_data.json` and check it and the files it names (see the module docstring)."""
    root = Path(folder)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: not a folder (expected a PIVOT v1 processed scene folder)")
    file = root / SCENE_DATA_FILE
    try:
        text = file.read_bytes().decode("utf-8")
    except UnicodeDecodeError as error:
        raise V1SceneError(f"{file}: not UTF-8 text (byte {error.start}: {error.reason})") from None
    except FileNotFoundError:
        raise FileNotFoundError(
            f"{file}: not found (a PIVOT v1 processed scene folder holds {SCENE_DATA_FILE})"
        ) from None
    try:
        document = jsonio.loads(text, str(file))
    except jsonio.JsonFileError as error:
        raise V1SceneError(str(error)) from None
    if not isinstance(document, dict):
        raise V1SceneError(f"{file}: expected a JSON object with a 'trajectories' field")
    entries = document.get("trajectories")
    if not isinstance(entries, dict) or not entries:
        raise _problem(
            file, "trajectories", f"expected an object mapping trajectory names to their data, got {_shown(entries)}"
        )
    names = set(entries)
    trajectories = tuple(_trajectory(root, name, entry, names, file) for name, entry in entries.items())
    points = document.get("pointcloud_number")
    return V1Scene(
        folder=root,
        file=file,
        trajectories=trajectories,
        pointcloud=_pointcloud(root, document, file),
        recorded={k: v for k, v in document.items() if k != "trajectories"},
        sparse_points=None if points is None else parse_count(points, file, "pointcloud_number"),
        mean_track_length=_optional_number(document, "mean_track_length", file),
        mean_reprojection_error_px=_optional_number(document, "mean_reprojection_error_px", file),
    )
