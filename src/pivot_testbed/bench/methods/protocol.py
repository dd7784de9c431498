"""What a reconstruction method is to the benchmark: a small typed protocol, as in NerfBaselines.

A method reads one export (the format it names: nerfstudio's `transforms.json` or a COLMAP model), trains
into a work folder of its own, and renders the evaluation cameras of `eval_cameras.json`. The evaluation
cameras are given to it as `EvalCamera`s, parsed and checked here once, so every method (and the scoring)
sees the same poses and intrinsics.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path, PurePosixPath
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from PIL import Image
from pydantic import ValidationError

from pivot_testbed.export.layout import EVAL_CAMERAS
from pivot_testbed.fsutil import atomic_write_bytes, resolve_inside
from pivot_testbed.jsonio import JsonFileError, read_json
from pivot_testbed.scene.model import Intrinsics, check_rotation

ROLES = ("seen", "unseen")
"""Evaluation roles: held out of a training trajectory, or from a trajectory that does not train."""
_CAMERA_ID = re.compile(r"^(?P<trajectory>[A-Za-z0-9_.-]+)/\d+$")
"""`<trajectory>/<index>`: safe as a relative render path (no `..`, no absolute path)."""


@dataclass(frozen=True)
class EvalCamera:
    """One camera of `eval_cameras.json`: render it at `intrinsics` from `world_from_cam`, score against `image`."""

    id: str
    """Frame id `<trajectory>/<index>`; the render goes to `<out_dir>/<id>.png`."""
    trajectory: str
    role: str
    """`seen` or `unseen` (see `ROLES`)."""
    image: str
    """Ground-truth image, relative to the export folder (POSIX)."""
    intrinsics: Intrinsics
    """COLMAP model, params, width and height of the captured image (distortion included)."""
    world_from_cam: NDArray[np.float64] = field(compare=False, repr=False)
    """(4, 4) camera-to-world in the export's normalized world, OpenCV camera axes (x right, y down, z forward)."""


class EvalCamerasError(ValueError):
    """`eval_cameras.json` is missing or malformed; the message names the file, the camera and the field."""


class Method(Protocol):
    """A reconstruction method the benchmark can train and render."""

    name: str
    """Its name in the registry; what it reads and needs is its `MethodSpec` (`registry.method_spec(name)`)."""

    def settings(self) -> dict[str, Any]:
        """Everything that changes its results (recorded in the run manifest and the run fingerprint)."""
        ...

    def train(self, export_dir: Path, work_dir: Path, seed: int) -> None:
        """Train on the export's training frames; keep whatever `render` needs in `work_dir`."""
        ...

    def render(self, export_dir: Path, work_dir: Path, cameras: Sequence[EvalCamera], out_dir: Path) -> None:
        """Write `out_dir/<camera.id>.png` for every camera: 8-bit RGB, exactly its width x height."""
        ...


def write_render(out_dir: Path, camera_id: str, image: NDArray[np.uint8]) -> Path:
    """Write one rendering as `out_dir/<camera_id>.png` (8-bit RGB), atomically; returns its path."""
    buffer = BytesIO()
    # Lossless either way; level 1 encodes several times faster than Pillow's default 6.
    Image.fromarray(image).save(buffer, format="PNG", compress_level=1)
    target = Path(out_dir) / f"{camera_id}.png"
    target.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(target, buffer.getvalue())
    return target


def _field(record: dict[str, Any], name: str, where: str) -> Any:
    if name not in record:
        raise EvalCamerasError(f"{where}: missing field {name!r}")
    return record[name]


def _string(record: dict[str, Any], name: str, where: str) -> str:
    value = _field(record, name, where)
    if not isinstance(value, str) or not value:
        raise EvalCamerasError(f"{where}.{name}: expected a non-empty string, got {value!r}")
    return value


def _pose(value: Any, where: str) -> NDArray[np.float64]:
    """A rigid (4, 4) camera-to-world matrix, or an error saying what is wrong with it."""
    try:
        matrix = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise EvalCamerasError(f"{where}: expected a 4x4 matrix of numbers") from None
    if matrix.shape != (4, 4):
        raise EvalCamerasError(f"{where}: expected a 4x4 matrix, got shape {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise EvalCamerasError(f"{where}: matrix has a non-finite entry")
    if not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise EvalCamerasError(f"{where}: last row must be [0, 0, 0, 1], got {matrix[3].tolist()}")
    try:
        check_rotation(matrix[:3, :3])
    except ValueError as error:
        raise EvalCamerasError(f"{where}: {error}") from None
    return matrix


def _intrinsics(value: Any, where: str) -> Intrinsics:
    if not isinstance(value, dict):
        raise EvalCamerasError(f"{where}: expected an object with model, params, width, height, source")
    for name in ("model", "params", "width", "height", "source"):
        _field(value, name, where)
    try:
        return Intrinsics.model_validate(value)
    except ValidationError as error:
        problems = "; ".join(f"{'.'.join(str(p) for p in e['loc']) or 'value'}: {e['msg']}" for e in error.errors())
        raise EvalCamerasError(f"{where}: {problems}") from None


def _camera(record: Any, where: str) -> EvalCamera:
    if not isinstance(record, dict):
        raise EvalCamerasError(f"{where}: expected an object")
    role = _string(record, "role", where)
    if role not in ROLES:
        raise EvalCamerasError(f"{where}.role: expected one of {', '.join(ROLES)}, got {role!r}")
    camera_id, trajectory = _string(record, "id", where), _string(record, "trajectory", where)
    match = _CAMERA_ID.match(camera_id)
    if match is None or match["trajectory"] in (".", ".."):
        raise EvalCamerasError(f"{where}.id: expected '<trajectory>/<index>', got {camera_id!r}")
    if match["trajectory"] != trajectory:
        raise EvalCamerasError(f"{where}.trajectory: {trajectory!r} does not match the id {camera_id!r}")
    image = _string(record, "image", where)
    path = PurePosixPath(image)
    if path.is_absolute() or ".." in path.parts:
        raise EvalCamerasError(f"{where}.image: {image!r} must be a path inside the export folder")
    return EvalCamera(
        id=camera_id,
        trajectory=trajectory,
        role=role,
        image=image,
        intrinsics=_intrinsics(_field(record, "intrinsics", where), f"{where}.intrinsics"),
        world_from_cam=_pose(_field(record, "world_from_cam", where), f"{where}.world_from_cam"),
    )


def read_eval_cameras(export_dir: Path) -> list[EvalCamera]:
    """The evaluation cameras of the export in `export_dir`, in file order, validated.

    Raises `EvalCamerasError` (a ValueError) naming the file, the camera (index and id) and the field at
    the first problem: a missing file, invalid JSON, a missing field, an id that is not
    `<trajectory>/<index>`, a bad intrinsics record, a pose that is not a rigid 4x4 matrix, or a repeated id.
    """
    path = Path(export_dir) / EVAL_CAMERAS
    if not path.is_file():
        raise EvalCamerasError(f"{path}: evaluation cameras not found (is {export_dir} an export folder?)")
    try:
        document = read_json(path)
    except JsonFileError as error:
        raise EvalCamerasError(str(error)) from None
    if not isinstance(document, dict):
        raise EvalCamerasError(f"{path}: expected a JSON object")
    records = _field(document, "cameras", str(path))
    if not isinstance(records, list):
        raise EvalCamerasError(f"{path}: 'cameras' must be a list")
    cameras: list[EvalCamera] = []
    seen_ids: set[str] = set()
    for index, record in enumerate(records):
        label = record.get("id") if isinstance(record, dict) else None
        where = f"{path}: cameras[{index}]" + (f" ({label})" if isinstance(label, str) else "")
        camera = _camera(record, where)
        try:  # the ground truth is read through this path: a symlink out of the export is refused
            resolve_inside(export_dir, camera.image, f"{where}.image")
        except ValueError as error:
            raise EvalCamerasError(str(error)) from None
        if camera.id in seen_ids:
            raise EvalCamerasError(f"{where}.id: {camera.id!r} appears twice")
        seen_ids.add(camera.id)
        cameras.append(camera)
    return cameras
