"""A scene's summary as plain data (what `pivot info --json` prints)."""

from __future__ import annotations

import statistics
from collections.abc import Iterable
from typing import Any

from pivot_testbed.geometry.errors import POSE_ERROR_FIELDS
from pivot_testbed.scene.model import Frame, Scene


def _rate(registered: int, frames: int) -> float:
    return registered / frames if frames else 0.0


def error_medians(frames: Iterable[Frame]) -> dict[str, Any] | None:
    """Medians of the stored (measured vs optimized) pose errors, absolute values for the signed ones, and
    the frame count; None without any stored errors. A field no frame has (tilt and heading of a scene
    written before schema 2 and not re-read) is None."""
    records = [f.errors for f in frames if f.errors is not None]
    if not records:
        return None
    out: dict[str, Any] = {"frames": len(records)}
    for name in POSE_ERROR_FIELDS:  # signed ones as medians of absolute values
        values = [abs(v) for r in records if (v := getattr(r, name)) is not None]
        out[name] = statistics.median(values) if values else None
    return out


def scene_summary(scene: Scene) -> dict[str, Any]:
    """Trajectories with their frame counts, registration rates (in [0, 1]) and the sources present."""
    trajectories: list[dict[str, Any]] = []
    for trajectory in scene.trajectories:
        registered = len(trajectory.registered_frames())
        sources = sorted({s.value for f in trajectory.frames for s in f.poses})
        trajectories.append(
            {
                "name": trajectory.name,
                "motion_type": trajectory.metadata.motion_type.value,
                "camera_direction": trajectory.metadata.camera_direction.value,
                "capture_mode": trajectory.metadata.capture_mode.value,
                "frames": len(trajectory.frames),
                "registered": registered,
                "registration_rate": _rate(registered, len(trajectory.frames)),
                "pose_sources": sources,
                "intrinsics_sources": sorted(s.value for s in trajectory.intrinsics),
                "calibration_source": None if trajectory.camera is None else trajectory.camera.calibration_source.value,
                "calibration_file": None if trajectory.camera is None else trajectory.camera.calibration_file,
                "sfm_models": sorted({f.sfm_model for f in trajectory.frames if f.sfm_model is not None}),
                "error_medians": error_medians(trajectory.frames),
            }
        )
    frames = sum(t["frames"] for t in trajectories)
    registered = sum(t["registered"] for t in trajectories)
    return {
        "name": scene.name,
        "schema_version": scene.schema_version,
        "origin": scene.origin.model_dump(),
        "world_frame": scene.world_frame,
        "frames": frames,
        "registered": registered,
        "registration_rate": _rate(registered, frames),
        "pose_sources": sorted(s.value for s in scene.pose_sources()),
        "intrinsics_sources": sorted(s.value for s in scene.intrinsics_sources()),
        "trajectories": trajectories,
        "error_medians": error_medians(scene.frames()),
        "sfm_models": {str(index): path for index, path in scene.sfm_models.items()},
        "stats": None if scene.stats is None else scene.stats.model_dump(),
    }
