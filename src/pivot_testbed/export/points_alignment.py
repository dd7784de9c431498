"""The similarity that brings the scene's sparse points into the frame of a condition's training cameras.

The scene's points were triangulated with the optimized poses and lie in their frame: geo-registered, near the
truth but off it by the SfM's placement error (the optimized training cameras of the demo scene's inward orbits
sit 0.29 m from the true ones, of the tiny scene's 1.2 m). Under a condition whose training cameras are another
pose source (TT, MM, MO) a method that starts from the points (gsplat, splatfacto) would start from points
displaced from where its cameras see them, and a short training does not move them back. So the export maps
them by the similarity `condition_from_optimized` fitted on the training frames alone: their optimized camera
centres onto their centres under the condition (`geometry.camera_alignment`, the fit `eval_aligned` uses the
other way round). A condition whose training translations are the optimized ones (OO, OM) keeps the points
as they are: its camera centres are the frame the points were triangulated in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pivot_testbed.export.condition import ExportCondition
from pivot_testbed.export.split import MIN_ALIGNMENT_FRAMES, FrameSplit, SplitPlan
from pivot_testbed.geometry.alignment import Similarity
from pivot_testbed.geometry.camera_alignment import align_centres, residual_rms_m
from pivot_testbed.scene.enums import PoseSource


@dataclass(frozen=True)
class PointsAlignment:
    """The similarity `condition_from_optimized` (scene ENU, metres) applied to every sparse point, and its fit."""

    condition_from_optimized: Similarity
    frames: int
    """Training frames the fit used (those with an optimized pose)."""
    rmse_m: float
    """RMS distance of the mapped optimized training centres from their centres under the condition (metres)."""

    def as_dict(self) -> dict[str, Any]:
        return {
            "fitted_on": "training frames only: their optimized camera centres onto their centres under the "
            "training pose condition (Umeyama's rotation, the symmetric scale of geometry.camera_alignment)",
            "scale": self.condition_from_optimized.scale,
            "rotation": self.condition_from_optimized.rotation.tolist(),
            "translation_m": self.condition_from_optimized.translation.tolist(),
            "frames": self.frames,
            "rmse_m": self.rmse_m,
        }


def points_alignment(scene_name: str, plan: SplitPlan, condition: ExportCondition) -> PointsAlignment | None:
    """The similarity for the points of an export under `condition` (module docstring); None for OO and OM.

    `plan`'s frames carry the scene's optimized poses (refit ones where the export refits them, the frame
    their points are in). Raises ValueError when fewer than 3 training frames have an optimized pose.
    """
    if condition.poses.translation is PoseSource.OPTIMIZED:
        return None
    optimized_centres, condition_centres = [], []
    for planned in plan.frames:
        optimized = planned.frame.pose(PoseSource.OPTIMIZED)
        if planned.split is FrameSplit.TRAIN and planned.pose is not None and optimized is not None:
            optimized_centres.append(optimized.position_m)
            condition_centres.append(planned.pose.world_from_cam[:3, 3])
    if len(optimized_centres) < MIN_ALIGNMENT_FRAMES:
        raise ValueError(
            f"scene {scene_name!r}: bringing the sparse points (optimized poses' frame) onto the "
            f"{condition.poses.code} training poses needs {MIN_ALIGNMENT_FRAMES} training frames with an optimized "
            f"pose, got {len(optimized_centres)}"
        )
    source, target = np.asarray(optimized_centres), np.asarray(condition_centres)
    similarity = align_centres(source, target)
    rmse = residual_rms_m(similarity, source, target)
    return PointsAlignment(similarity, len(optimized_centres), rmse)
