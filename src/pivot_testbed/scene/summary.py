"""A scene's summary as plain data (what `pivot info --json` prints)."""

from __future__ import annotations

from typing import Any

from pivot_testbed.scene.model import Scene


def _rate(registered: int, frames: int) -> float:
    return registered / frames if frames else 0.0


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
        "stats": None if scene.stats is None else scene.stats.model_dump(),
    }
