"""A synthetic capture's ground truth against (and inside) a processed scene.

`pivot process` never reads `ground_truth.json`. Afterwards, two explicit steps may: `accuracy`
compares the measured and optimized poses with the truth (`pivot info --ground-truth`), and
`attach_ground_truth` adds the true poses and intrinsics as the `true` sources (for the TT conditions
of BM2 and the true intrinsics of BM3). Frames are matched by their source: the photo file, or the
video file and frame number. The truth is re-expressed from its own ENU origin into the scene's
(exactly, through WGS84), so no alignment is involved.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pivot_testbed.geometry.geodesy import reexpress_poses
from pivot_testbed.scene.enums import CaptureMode, IntrinsicsSource, PoseSource
from pivot_testbed.scene.model import Frame, Intrinsics, Pose, Scene, Trajectory
from pivot_testbed.synth.ground_truth import GroundTruth
from pivot_testbed.synth.outside_truth import accuracy_against


def _truth_key(trajectory: Trajectory, frame: Frame) -> tuple[str, int | None]:
    if frame.source_file is None:
        raise ValueError(f"frame {frame.id}: no source file recorded, cannot match it to the ground truth")
    video = trajectory.metadata.capture_mode is CaptureMode.VIDEO_FRAMES
    return frame.source_file, frame.source_index if video else None


def true_poses_in_scene(scene: Scene, truth: GroundTruth) -> dict[str, np.ndarray]:
    """Frame id -> true `world_from_cam` (4, 4) in the scene's ENU world."""
    by_key = {(f.file, f.frame_index): f.world_from_cam for f in truth.frames}
    ids, poses = [], []
    for trajectory in scene.trajectories:
        for frame in trajectory.frames:
            key = _truth_key(trajectory, frame)
            if key not in by_key:
                raise ValueError(f"frame {frame.id}: no ground-truth frame for {key[0]} (frame {key[1]})")
            ids.append(frame.id)
            poses.append(by_key[key])
    moved = reexpress_poses(np.array(poses), truth.origin, scene.origin)
    return dict(zip(ids, moved, strict=True))


def _scaled(intrinsics: Intrinsics, width: int, height: int) -> Intrinsics:
    if (intrinsics.width, intrinsics.height) != (width, height):
        raise ValueError(
            f"true intrinsics are {intrinsics.width}x{intrinsics.height}, the scene's images {width}x{height}"
        )
    return intrinsics.model_copy(update={"source": IntrinsicsSource.TRUE})


def attach_ground_truth(scene: Scene, truth: GroundTruth) -> Scene:
    """The scene with `true` poses on every frame and `true` intrinsics on every trajectory."""
    poses = true_poses_in_scene(scene, truth)
    out = scene.model_copy(deep=True)
    for trajectory in out.trajectories:
        calibrated = trajectory.intrinsics[IntrinsicsSource.CALIBRATED]
        trajectory.intrinsics[IntrinsicsSource.TRUE] = _scaled(
            truth.trajectory(trajectory.name).true_intrinsics, calibrated.width, calibrated.height
        )
        for frame in trajectory.frames:
            frame.poses[PoseSource.TRUE] = Pose.from_matrix(poses[frame.id])
    out.provenance["ground_truth"] = {"seed": truth.seed, "preset": truth.preset, "attached": True}
    return Scene.model_validate(out.model_dump())


def accuracy(scene: Scene, truth: GroundTruth) -> dict[str, Any]:
    """Measured and optimized poses against the truth: medians and RMSEs (metres, degrees), no alignment.

    `after_sim3` adds the medians once the poses are Sim3-aligned to the truth, which separates the
    shape of the reconstruction from its placement (which the GPS priors decide); `relative` the errors
    between consecutive frames (`synth.outside_truth.accuracy_against`).
    """
    return accuracy_against(scene, true_poses_in_scene(scene, truth))
