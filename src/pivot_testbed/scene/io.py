"""Load and save `scene.json`, reporting every problem with the file, the JSON path and what was expected."""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import ValidationError

from pivot_testbed.documents import DocumentError, document_json_schema, validation_problems
from pivot_testbed.fsutil import atomic_write_text, regular_file, resolve_inside
from pivot_testbed.geometry.errors import pose_errors
from pivot_testbed.jsonio import non_finite_path
from pivot_testbed.scene.model import SCHEMA_VERSION, Frame, Scene

SCENE_FILE = "scene.json"


class SceneFileError(DocumentError):
    """A scene document that cannot be used; `problems` lists each one as `<JSON path>: <message>`."""


def scene_file(path: str | Path) -> Path:
    """`path` itself if it is a file, else `path/scene.json`."""
    path = Path(path)
    return path / SCENE_FILE if path.is_dir() or path.suffix != ".json" else path


def _named(document: Any, loc: tuple[int | str, ...]) -> str:
    """` (trajectory 'x', frame 'x/0003')` for a location inside a trajectory or frame, else ''."""
    names = []
    try:
        if loc[:1] == ("trajectories",) and isinstance(loc[1], int):
            trajectory = document["trajectories"][loc[1]]
            names.append(f"trajectory {trajectory['name']!r}")
            if loc[2:3] == ("frames",) and isinstance(loc[3], int):
                names.append(f"frame {trajectory['frames'][loc[3]]['id']!r}")
    except (IndexError, KeyError, TypeError):
        pass
    return f" ({', '.join(names)})" if names else ""


def format_validation_error(error: ValidationError, document: Any = None) -> list[str]:
    """One line per pydantic error: the JSON path (with the trajectory and frame named), message and value."""
    return validation_problems(error, document, _named)


OLDER_SCHEMA_VERSIONS = (1,)
"""Versions of `scene.json` still read (`upgrade_document`)."""


def _filled_errors(frame: dict[str, Any]) -> None:
    """A version-1 frame's pose errors with `tilt_deg` and `heading_deg`, from the two poses they compare."""
    errors, poses = frame.get("errors"), frame.get("poses")
    if not isinstance(errors, dict) or not isinstance(poses, dict) or "tilt_deg" in errors:
        return
    try:
        compared = np.asarray(poses[errors["compared"]]["world_from_cam"], dtype=np.float64)
        reference = np.asarray(poses[errors["reference"]]["world_from_cam"], dtype=np.float64)
        computed = pose_errors(compared, reference)
    except (KeyError, TypeError, ValueError):
        return  # a malformed record: validation names it
    errors["tilt_deg"] = float(computed.tilt_deg[0])
    heading = float(computed.heading_deg[0])
    if math.isfinite(heading):
        errors["heading_deg"] = heading


def upgrade_document(document: dict[str, Any]) -> dict[str, Any]:
    """A decoded version-1 scene document as version 2 (a copy; a current one is returned as it is).

    Version 2 added the tilt and heading pose errors, which are computed here from the frame's two poses,
    the per-frame SfM model (left unset: a version-1 scene kept one model, `sfm_model`) and the registration
    check (left unset).
    """
    if document.get("schema_version") not in OLDER_SCHEMA_VERSIONS:
        return document
    upgraded = copy.deepcopy(document)
    upgraded["schema_version"] = SCHEMA_VERSION
    for trajectory in upgraded.get("trajectories") or []:
        for frame in (trajectory.get("frames") or []) if isinstance(trajectory, dict) else []:
            if isinstance(frame, dict):
                _filled_errors(frame)
    return upgraded


def parse_scene(document: Any, path: Path) -> Scene:
    """Validate a decoded scene document (version 2, or an older one upgraded); `path` names it in errors."""
    if not isinstance(document, dict):
        raise SceneFileError(path, ["$: expected a JSON object"])
    version = document.get("schema_version")
    if version != SCHEMA_VERSION and version not in OLDER_SCHEMA_VERSIONS:
        readable = ", ".join(str(v) for v in OLDER_SCHEMA_VERSIONS)
        raise SceneFileError(
            path, [f"$.schema_version: expected {SCHEMA_VERSION} (or an older {readable}), got {version!r}"]
        )
    document = upgrade_document(document)
    try:
        return Scene.model_validate(document)
    except ValidationError as error:
        raise SceneFileError(path, format_validation_error(error, document)) from None


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene from a scene folder or a `scene.json` file."""
    file = scene_file(path)
    try:
        data = file.read_bytes()
    except FileNotFoundError:
        raise SceneFileError(file, ["file not found (expected a processed scene folder or scene.json)"]) from None
    except IsADirectoryError:
        raise SceneFileError(file, ["is a folder (expected a processed scene folder or scene.json)"]) from None
    try:
        document = json.loads(data.decode("utf-8"))
    except json.JSONDecodeError as error:
        raise SceneFileError(
            file, [f"not valid JSON: {error.msg} at line {error.lineno} column {error.colno}"]
        ) from None
    except UnicodeDecodeError as error:
        raise SceneFileError(file, [f"not UTF-8 text (byte {error.start}: {error.reason})"]) from None
    except RecursionError:
        raise SceneFileError(file, ["JSON nested too deeply to read"]) from None
    return parse_scene(document, file)


def _image_json_paths(scene: Scene) -> Iterator[tuple[Frame, str]]:
    for t, trajectory in enumerate(scene.trajectories):
        for f, frame in enumerate(trajectory.frames):
            yield frame, f"$.trajectories[{t}].frames[{f}].image (frame {frame.id!r})"


def frame_image_paths(scene: Scene, scene_dir: Path, frames: Iterable[Frame] | None = None) -> dict[str, Path]:
    """Every frame's image (of `frames`, default all), resolved, by frame id; each must be a file in `scene_dir`.

    The scene's paths are checked as text by the model (relative, no `..`); here they are resolved with
    their symlinks, so an image that links to a file outside the scene folder is refused like `../x.jpg`.
    Raises ValueError (FileNotFoundError for a missing image) naming `scene.json` and the JSON path.
    """
    wanted = None if frames is None else {frame.id for frame in frames}
    file = scene_dir / SCENE_FILE
    out = {}
    for frame, where in _image_json_paths(scene):
        if wanted is None or frame.id in wanted:
            label = f"{file}: {where}"
            resolved = resolve_inside(scene_dir, frame.image, label)
            out[frame.id] = regular_file(resolved, f"{label}: {frame.image!r}", "image")
    return out


def scene_file_path(scene: Scene, scene_dir: Path, field: Literal["points", "sfm_model"]) -> Path | None:
    """The scene's `points` file or `sfm_model` folder resolved inside `scene_dir` (None where not recorded)."""
    value = getattr(scene, field)
    if value is None:
        return None
    return resolve_inside(scene_dir, value, f"{scene_dir / SCENE_FILE}: $.{field}")


def dump_scene(scene: Scene, what: str = "scene") -> str:
    """The scene as `scene.json` text; a ValueError naming `what` and the JSON path of any NaN or infinity.

    (Pydantic would write a non-finite number as `null`, which no reader of the document would take.)
    """
    where = non_finite_path(scene.model_dump())
    if where is not None:
        raise ValueError(f"{what}: not written: {where} is not a finite number (JSON has no NaN or infinity)")
    return scene.model_dump_json(indent=1, exclude_none=True) + "\n"


def save_scene(scene: Scene, folder: str | Path) -> Path:
    """Write `folder/scene.json` atomically (re-validating first, so no invalid document is written).

    A NaN or infinite number anywhere (statistics included: pydantic would write it as `null`) is refused
    with its JSON path.
    """
    Scene.model_validate(scene.model_dump())
    file = Path(folder) / SCENE_FILE
    atomic_write_text(file, dump_scene(scene, str(file)))
    return file


def scene_json_schema() -> dict[str, Any]:
    """The JSON Schema of `scene.json` (draft 2020-12), as published in `schemas/scene.schema.json`."""
    return document_json_schema(Scene)
