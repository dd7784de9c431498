"""What a reconstruction method is to the benchmark: a small typed protocol, as in NerfBaselines.

A method reads one export (the format it names: nerfstudio's `transforms.json` or a COLMAP model), trains
into a work folder of its own, and renders the evaluation cameras of `eval_cameras.json`. The evaluation
cameras are given to it as `EvalCamera`s, parsed and checked here once, so every method (and the scoring)
sees the same poses and intrinsics.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from pivot_testbed.documents import DocumentError, read_document
from pivot_testbed.export.eval_cameras import EvalCamerasDocument, camera_named
from pivot_testbed.export.layout import EVAL_CAMERAS
from pivot_testbed.fsutil import atomic_write_bytes, resolve_inside
from pivot_testbed.scene.model import Intrinsics


@dataclass(frozen=True)
class EvalCamera:
    """One camera of `eval_cameras.json`: render it at `intrinsics` from `world_from_cam`, score against `image`."""

    id: str
    """Frame id `<trajectory>/<index>`; the render goes to `<out_dir>/<id>.png`."""
    trajectory: str
    role: str
    """`seen` or `unseen` (`export.eval_cameras.Role`)."""
    image: str
    """Ground-truth image, relative to the export folder (POSIX)."""
    intrinsics: Intrinsics
    """COLMAP model, params, width and height of the captured image (distortion included)."""
    world_from_cam: NDArray[np.float64] = field(compare=False, repr=False)
    """(4, 4) camera-to-world in the export's normalized world, OpenCV camera axes (x right, y down, z forward)."""


class EvalCamerasError(DocumentError):
    """`eval_cameras.json` is missing or malformed; the message names the file, the JSON path and the camera."""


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


def read_eval_cameras(export_dir: Path) -> list[EvalCamera]:
    """The evaluation cameras of the export in `export_dir`, in file order, validated.

    The file is validated with its model (`export.eval_cameras.EvalCamerasDocument`: ids `<trajectory>/<index>`,
    intrinsics, rigid poses, no repeated id); each ground-truth image must then resolve inside the export.
    Raises `EvalCamerasError` (a ValueError) naming the file and the JSON path (and camera) of every problem.
    """
    path = Path(export_dir) / EVAL_CAMERAS
    if not path.is_file():
        raise EvalCamerasError(path, [f"evaluation cameras not found (is {export_dir} an export folder?)"])
    document = read_document(path, EvalCamerasDocument, camera_named, EvalCamerasError)
    cameras: list[EvalCamera] = []
    for index, record in enumerate(document.cameras):
        where = f"$.cameras[{index}].image (camera {record.id!r})"
        try:  # the ground truth is read through this path: a symlink out of the export is refused
            resolve_inside(export_dir, record.image, where)
        except ValueError as error:
            raise EvalCamerasError(path, [str(error)]) from None
        cameras.append(
            EvalCamera(
                id=record.id,
                trajectory=record.trajectory,
                role=record.role,
                image=record.image,
                intrinsics=record.intrinsics.as_intrinsics(),
                world_from_cam=np.asarray(record.world_from_cam, dtype=np.float64),
            )
        )
    return cameras
