"""Ground truth from outside the simulator: a survey's or a benchmark's true cameras against a scene.

`pivot info --ground-truth FILE` takes, besides a synthetic capture's `ground_truth.json`:

- a **poses CSV** in the generic adapter's columns (`capture.generic`): ``image``, a position
  (``latitude_deg, longitude_deg, height_m`` or ``east_m, north_m, up_m`` with a ``# origin:`` line) and
  an attitude (``yaw_deg, pitch_deg, roll_deg`` DJI angles or ``qw, qx, qy, qz`` world_from_cam in ENU,
  OpenCV axes); the adapter's optional columns (``timestamp``, accuracies) are allowed and ignored. The
  poses are re-expressed in the scene's ENU world exactly (through WGS84); the attitude is taken in the
  ENU frame of the CSV's origin (for WGS84 rows: of the scene's origin; the tangent frames of points a few
  hundred metres apart differ by about 5e-5 rad).
- a **COLMAP model folder** of true cameras (``cameras``, ``images``, ``points3D`` as .bin or .txt),
  taken as is: its unaligned errors mean something only if the model is in the scene's ENU world; the
  Sim3-aligned and relative errors hold in any frame and scale.

Frames are matched by image name: a truth image named like a frame's image below `images/`
(``<trajectory>/<file>``), its source file (relative to the raw capture folder), or the source file's
name alone when that names one frame only. Frames without a true camera are left out (and counted).
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
import pycolmap
from scipy.spatial.transform import Rotation

from pivot_testbed.geometry.alignment import umeyama
from pivot_testbed.geometry.dji import enu_from_cam_rotation
from pivot_testbed.geometry.errors import pose_errors, summarize
from pivot_testbed.geometry.frames import invert_pose, make_pose
from pivot_testbed.geometry.geodesy import enu_from_geodetic, reexpress_poses
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.model import GeodeticOrigin, Scene

TRUTH_WGS84 = ("latitude_deg", "longitude_deg", "height_m")
TRUTH_ENU = ("east_m", "north_m", "up_m")
TRUTH_ANGLES = ("yaw_deg", "pitch_deg", "roll_deg")
TRUTH_QUATERNION = ("qw", "qx", "qy", "qz")
TRUTH_IGNORED = ("timestamp", "horizontal_accuracy_m", "vertical_accuracy_m")
_TRUTH_KNOWN = ("image", *TRUTH_WGS84, *TRUTH_ENU, *TRUTH_ANGLES, *TRUTH_QUATERNION, *TRUTH_IGNORED)
MIN_ALIGNED_FRAMES = 3
"""Fewest matched frames for the Sim3-aligned errors."""


def _csv_origin(table: Path, line: int, text: str) -> GeodeticOrigin:
    try:
        latitude, longitude, height = (float(part) for part in text.split(","))
    except ValueError:
        raise ValueError(
            f"{table}:{line}: expected '# origin: latitude_deg, longitude_deg, height_m', got {text.strip()!r}"
        ) from None
    return GeodeticOrigin(latitude_deg=latitude, longitude_deg=longitude, height_m=height)


def _column_set(table: Path, header: list[str], what: str, choices: tuple[tuple[str, ...], ...]) -> tuple[str, ...]:
    full = [columns for columns in choices if set(columns) <= set(header)]
    if len(full) != 1:
        expected = " or ".join(", ".join(columns) for columns in choices)
        problem = "two given" if full else "missing"
        raise ValueError(f"{table}: {what} columns {problem}: expected one of {expected}")
    return full[0]


def _number(table: Path, line: int, cells: dict[str, str], column: str) -> float:
    try:
        value = float(cells[column])
    except ValueError:
        raise ValueError(f"{table}:{line}: column {column!r}: not a number: {cells[column]!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{table}:{line}: column {column!r}: not finite: {cells[column]!r}")
    return value


def read_truth_csv(table: Path, scene_origin: GeodeticOrigin) -> dict[str, np.ndarray]:
    """Image name -> true world_from_cam (4, 4) in the scene's ENU world, from a poses CSV (module doc)."""
    origin: GeodeticOrigin | None = None
    rows: list[tuple[int, str]] = []
    for number, text in enumerate(table.read_text(encoding="utf-8-sig").splitlines(), start=1):
        stripped = text.strip()
        if stripped.startswith("#"):
            key, colon, value = stripped[1:].partition(":")
            if colon and key.strip().lower() == "origin":
                origin = _csv_origin(table, number, value)
        elif stripped:
            rows.append((number, text))
    if not rows:
        raise ValueError(f"{table}: no header line (expected the generic adapter's poses.csv columns)")
    header = [name.strip() for name in next(csv.reader([rows[0][1]]))]
    unknown = [name for name in header if name not in _TRUTH_KNOWN]
    if unknown or "image" not in header:
        raise ValueError(
            f"{table}:{rows[0][0]}: unknown column(s) {unknown} or no 'image' column; known: {list(_TRUTH_KNOWN)}"
        )
    position = _column_set(table, header, "position", (TRUTH_WGS84, TRUTH_ENU))
    attitude = _column_set(table, header, "attitude", (TRUTH_ANGLES, TRUTH_QUATERNION))
    if position == TRUTH_ENU and origin is None:
        raise ValueError(f"{table}: ENU columns need a '# origin: latitude_deg, longitude_deg, height_m' line")
    names: list[str] = []
    poses: list[np.ndarray] = []
    for line, text in rows[1:]:
        values = next(csv.reader([text]))
        if len(values) != len(header):
            raise ValueError(f"{table}:{line}: {len(values)} fields, the header names {len(header)}")
        cells = dict(zip(header, values, strict=True))

        if attitude == TRUTH_ANGLES:
            angles = (_number(table, line, cells, c) for c in TRUTH_ANGLES)
            rotation = np.asarray(enu_from_cam_rotation(*angles)).reshape(3, 3)
        else:
            w, x, y, z = (_number(table, line, cells, c) for c in TRUTH_QUATERNION)
            norm = math.sqrt(w * w + x * x + y * y + z * z)
            if abs(norm - 1.0) > 1e-3:
                raise ValueError(f"{table}:{line}: the quaternion (qw, qx, qy, qz) has norm {norm:.6f}, expected 1")
            rotation = Rotation.from_quat([x, y, z, w]).as_matrix()
        coordinates = [_number(table, line, cells, c) for c in position]
        name = cells["image"].strip()
        if name in names:
            raise ValueError(f"{table}:{line}: image {name!r} is listed twice")
        names.append(name)
        poses.append(make_pose(rotation, coordinates).reshape(4, 4))
    stacked = np.array(poses).reshape(-1, 4, 4)
    if position == TRUTH_ENU:
        assert origin is not None
        stacked = reexpress_poses(stacked, origin, scene_origin)
    else:
        stacked[:, :3, 3] = enu_from_geodetic(stacked[:, 0, 3], stacked[:, 1, 3], stacked[:, 2, 3], scene_origin)
    return dict(zip(names, stacked, strict=True))


COLMAP_MODEL_FILES = ("cameras", "images", "points3D")
"""The files of a COLMAP model folder (each `.bin` or `.txt`)."""


def read_truth_colmap(model_dir: Path) -> dict[str, np.ndarray]:
    """Image name -> world_from_cam (4, 4) of every posed image of a COLMAP model, in the model's frame."""
    try:
        reconstruction = pycolmap.Reconstruction(str(model_dir))
    except (RuntimeError, ValueError) as error:
        raise ValueError(f"{model_dir}: not a readable COLMAP model ({error})") from None
    out: dict[str, np.ndarray] = {}
    for image in reconstruction.images.values():
        if image.has_pose:
            cam_from_world = np.eye(4)
            cam_from_world[:3, :] = image.cam_from_world().matrix()
            out[image.name] = invert_pose(cam_from_world).reshape(4, 4)
    if not out:
        raise ValueError(f"{model_dir}: the COLMAP model has no posed image")
    return out


def match_truth(scene: Scene, truth_by_name: dict[str, np.ndarray], source: Path) -> dict[str, np.ndarray]:
    """Frame id -> true pose, matching truth image names to frames (module doc); an error if none match or
    a name is ambiguous."""
    keys: dict[str, list[str]] = defaultdict(list)
    for frame in scene.frames():
        own = {frame.image.removeprefix("images/")}
        if frame.source_file is not None:
            own |= {frame.source_file, PurePosixPath(frame.source_file).name}
        for key in own:
            keys[key].append(frame.id)
    out: dict[str, np.ndarray] = {}
    for name, pose in truth_by_name.items():
        frames = sorted(set(keys.get(name, [])))
        if len(frames) > 1:
            raise ValueError(
                f"{source}: true image {name!r} matches {len(frames)} frames ({', '.join(frames[:3])} ...); "
                "name it by its path in the capture folder (<trajectory>/<file>)"
            )
        if frames:
            out[frames[0]] = pose
    if not out:
        example = next(iter(truth_by_name), "")
        raise ValueError(
            f"{source}: none of its {len(truth_by_name)} images (e.g. {example!r}) names a frame of scene "
            f"{scene.name!r} (by image path below images/, source file, or source file name)"
        )
    return out


def read_outside_truth(path: Path, scene: Scene) -> tuple[dict[str, np.ndarray], str]:
    """Frame id -> true pose from a poses CSV or a COLMAP model folder, and which kind it was."""
    if path.is_dir():
        if not any((path / f"{name}{ext}").is_file() for name in COLMAP_MODEL_FILES for ext in (".bin", ".txt")):
            raise ValueError(
                f"{path}: neither a synthetic capture ({path / 'ground_truth.json'} not found) nor a COLMAP model "
                f"({', '.join(COLMAP_MODEL_FILES)} .bin or .txt not found)"
            )
        return match_truth(scene, read_truth_colmap(path), path), "colmap_model"
    if path.suffix.lower() == ".csv":
        return match_truth(scene, read_truth_csv(path, scene.origin), path), "poses_csv"
    raise ValueError(f"{path}: expected a ground_truth.json, a poses CSV (.csv) or a COLMAP model folder")


def _relative(estimated: np.ndarray, true: np.ndarray, ids: list[str]) -> dict[str, float] | None:
    """Consecutive-frame (within a trajectory) relative pose errors: translation (truth units) and rotation."""
    pairs = [i for i in range(len(ids) - 1) if ids[i].rsplit("/", 1)[0] == ids[i + 1].rsplit("/", 1)[0]]
    if not pairs:
        return None
    first, second = np.array(pairs), np.array(pairs) + 1
    estimated_step = invert_pose(estimated[first]) @ estimated[second]
    true_step = invert_pose(true[first]) @ true[second]
    errors = pose_errors(estimated_step, true_step)
    return {
        "pairs": len(pairs),
        "translation_median_m": float(np.median(errors.translation_m)),
        "rotation_median_deg": float(np.median(errors.rotation_deg)),
    }


def accuracy_against(scene: Scene, truth: dict[str, np.ndarray]) -> dict[str, Any]:
    """Measured and optimized poses against true poses by frame id (metres, degrees).

    Per pose source: unaligned medians and RMSEs (translation, rotation, tilt, heading), `after_sim3`
    (once Sim3-aligned to the truth by their centres: the shape without the placement) and `relative`
    (consecutive frames of a trajectory, after the Sim3, so in the truth's units).
    """
    out: dict[str, Any] = {}
    for source in (PoseSource.MEASURED, PoseSource.OPTIMIZED):
        frames = [f for f in scene.frames() if source in f.poses and f.id in truth]
        if not frames:
            continue
        estimated = np.array([f.poses[source].matrix for f in frames])
        true = np.array([truth[f.id] for f in frames])
        errors = pose_errors(estimated, true)
        translation, rotation = summarize(errors.translation_m), summarize(errors.rotation_deg)
        heading = errors.heading_deg[np.isfinite(errors.heading_deg)]
        record: dict[str, Any] = {
            "frames": len(frames),
            "translation_median_m": translation.median,
            "translation_rmse_m": translation.rmse,
            "rotation_median_deg": rotation.median,
            "rotation_rmse_deg": rotation.rmse,
            "horizontal_median_m": float(np.median(errors.horizontal_m)),
            "vertical_median_m": float(np.median(np.abs(errors.vertical_m))),
            "tilt_median_deg": float(np.median(errors.tilt_deg)),
            "heading_median_deg": float(np.median(np.abs(heading))) if heading.size else None,
        }
        if len(frames) >= MIN_ALIGNED_FRAMES:
            similarity = umeyama(estimated[:, :3, 3], true[:, :3, 3], with_scale=True)
            aligned = similarity.apply_poses(estimated)
            after = pose_errors(aligned, true)
            record["after_sim3"] = {
                "translation_median_m": float(np.median(after.translation_m)),
                "rotation_median_deg": float(np.median(after.rotation_deg)),
                "tilt_median_deg": float(np.median(after.tilt_deg)),
                "scale": float(similarity.scale),
            }
            record["relative"] = _relative(aligned, true, [f.id for f in frames])
        out[source.value] = record
    return out
