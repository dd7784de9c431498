"""What one export is: the experimental condition, the trajectory roles and split, and the output options.

A condition fixes which pose source gives each frame's translation and rotation (`PoseCondition`), which
intrinsics source every camera uses, and what happens to frames that lack an asked-for pose source. It may
apply a different pose condition to the evaluation frames than to the training frames (by default the
same, as in PIVOT v1), and bring those evaluation poses into the training poses' frame (`eval_aligned`).
Optimized poses under other intrinsics than the optimized ones are either the scene's own (`PoseFit.REUSED`,
PIVOT v1) or refit with those intrinsics held fixed (`PoseFit.MATCHED`, `sfm.refit`). The roles say which
trajectories train (with a held-out share of their frames for "seen" evaluation) and which only evaluate
("unseen"); every other trajectory is left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from pivot_testbed.scene.conditions import PoseCondition
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource, UnregisteredPolicy


class ExportFormat(StrEnum):
    """What a reconstruction method reads."""

    NERFSTUDIO = "nerfstudio"
    """`transforms.json` (OpenGL camera axes), images, `sparse_pc.ply`."""
    COLMAP = "colmap"
    """A binary COLMAP model in `sparse/0/` (OpenCV axes, `cam_from_world`), images."""


class MixedModels(StrEnum):
    """What the nerfstudio writer does when the exported cameras need more than one nerfstudio camera model."""

    ERROR = "error"
    """Refuse, naming the models and this option."""
    PER_FRAME = "per-frame"
    """Write `camera_model` on every frame (for the PIVOT dataparser plugin, not the stock parser)."""
    UNDISTORT = "undistort"
    """Undistort every image transforms.json lists to PINHOLE with OpenCV (for the stock parser);
    `eval_cameras.json` keeps the captured images and their models as the ground truth."""


class PoseFit(StrEnum):
    """Which optimized poses go with intrinsics other than the optimized ones (`calibrated`, `true`)."""

    MATCHED = "matched"
    """Refit with those intrinsics held fixed (`sfm.refit`): a pose and intrinsics pair fitted together, as the
    optimized poses are with the optimized intrinsics."""
    REUSED = "reused"
    """The scene's optimized poses as COLMAP fitted them, with the optimized intrinsics (PIVOT v1)."""


@dataclass(frozen=True)
class ExportCondition:
    """Pose and intrinsics sources of an export, and the policy for frames lacking a pose source."""

    poses: PoseCondition
    """Pose condition of the training frames (translation source, rotation source)."""
    intrinsics: IntrinsicsSource
    """Intrinsics source of every exported camera, training and evaluation alike."""
    eval_poses: PoseCondition | None = None
    """Pose condition of the evaluation frames (seen and unseen); None = the same as `poses`."""
    unregistered: UnregisteredPolicy = UnregisteredPolicy.DROP
    """A frame lacking an asked-for source is dropped, or takes the measured pose for that part."""
    pose_fit: PoseFit = PoseFit.REUSED
    """Optimized poses with non-optimized intrinsics: the scene's own (reused) or refit with them (matched)."""
    eval_intrinsics: IntrinsicsSource | None = None
    """Intrinsics source of the evaluation cameras; None = `intrinsics` (with `eval_aligned`, the reference
    camera is a pose and intrinsics pair: TT with the true intrinsics, OO with the optimized ones)."""
    eval_aligned: bool = False
    """Map the evaluation poses by the similarity (`geometry.camera_alignment`) that takes the training frames' camera
    centres under `eval_poses` onto theirs under `poses`, fitted on training frames only: evaluation at a
    reference pose source, in the frame a model trained on `poses` lives in. Needs `eval_poses`."""

    def __post_init__(self) -> None:
        if self.eval_aligned and self.eval_poses is None:
            raise ValueError("eval_aligned needs eval_poses (the pose condition to align onto the training poses)")

    @property
    def refits_poses(self) -> bool:
        """Whether the export uses optimized poses refit with its intrinsics (`PoseFit.MATCHED`)."""
        uses_optimized = PoseSource.OPTIMIZED in self.poses.sources | self.eval_pose_condition.sources
        return self.pose_fit is PoseFit.MATCHED and self.intrinsics is not IntrinsicsSource.OPTIMIZED and uses_optimized

    @classmethod
    def parse(
        cls,
        poses: str,
        intrinsics: str,
        eval_poses: str | None = None,
        unregistered: str = UnregisteredPolicy.DROP.value,
    ) -> ExportCondition:
        """Build from the command-line spellings (`OM`, `optimized`, `MM`, `drop`)."""
        try:
            intrinsics_source = IntrinsicsSource(intrinsics)
        except ValueError:
            known = ", ".join(s.value for s in IntrinsicsSource)
            raise ValueError(f"unknown intrinsics source {intrinsics!r}: expected one of {known}") from None
        try:
            policy = UnregisteredPolicy(unregistered)
        except ValueError:
            known = ", ".join(p.value for p in UnregisteredPolicy)
            raise ValueError(f"unknown unregistered-frame policy {unregistered!r}: expected one of {known}") from None
        return cls(
            poses=PoseCondition.parse(poses),
            intrinsics=intrinsics_source,
            eval_poses=None if eval_poses is None else PoseCondition.parse(eval_poses),
            unregistered=policy,
        )

    @property
    def eval_pose_condition(self) -> PoseCondition:
        return self.poses if self.eval_poses is None else self.eval_poses

    @property
    def eval_intrinsics_source(self) -> IntrinsicsSource:
        return self.intrinsics if self.eval_intrinsics is None else self.eval_intrinsics

    @property
    def code(self) -> str:
        """A short label, e.g. `OM/optimized` or `MM+eval:OO/calibrated`."""
        poses = self.poses.code
        if self.eval_pose_condition != self.poses or self.eval_aligned:
            poses += f"+eval:{self.eval_pose_condition.code}" + ("@aligned" if self.eval_aligned else "")
        if self.refits_poses:
            poses += "+refit"
        intrinsics = self.intrinsics.value
        if self.eval_intrinsics_source is not self.intrinsics:
            intrinsics += f"+eval:{self.eval_intrinsics_source.value}"
        return f"{poses}/{intrinsics}"

    def as_dict(self) -> dict[str, Any]:
        def pose_dict(condition: PoseCondition) -> dict[str, str]:
            return {
                "code": condition.code,
                "translation": condition.translation.value,
                "rotation": condition.rotation.value,
            }

        return {
            "code": self.code,
            "train_poses": pose_dict(self.poses),
            "eval_poses": pose_dict(self.eval_pose_condition),
            "intrinsics": self.intrinsics.value,
            "eval_intrinsics": self.eval_intrinsics_source.value,
            "unregistered": self.unregistered.value,
            "pose_fit": self.pose_fit.value,
            "optimized_poses_refit": self.refits_poses,
            "eval_aligned": self.eval_aligned,
        }


@dataclass(frozen=True)
class Holdout:
    """The held-out ("seen") share of each training trajectory: a seeded fraction, or every n-th frame."""

    fraction: float | None = 0.1
    """Share of a training trajectory's usable frames drawn (with the seed) for seen evaluation."""
    every: int | None = None
    """Instead of a fraction: usable frames 0, n, 2n, ... of each training trajectory (nerfstudio's interval)."""

    def __post_init__(self) -> None:
        if (self.fraction is None) == (self.every is None):
            raise ValueError("holdout: give either a fraction or every n-th frame, not both and not neither")
        if self.fraction is not None and not (math.isfinite(self.fraction) and 0.0 <= self.fraction < 1.0):
            raise ValueError(f"holdout fraction must be in [0, 1), got {self.fraction}")
        if self.every is not None and self.every < 2:
            raise ValueError(f"holdout every n-th frame needs n >= 2, got {self.every}")

    def as_dict(self) -> dict[str, Any]:
        if self.every is not None:
            return {"mode": "every", "every": self.every}
        return {"mode": "fraction", "fraction": self.fraction}


@dataclass(frozen=True)
class Roles:
    """Which trajectories train and which evaluate, and how frames are drawn from them."""

    train: tuple[str, ...] | None = None
    """Training trajectories; None = the BM1-style default (inward orbits + low forward/left/right traversals)."""
    eval: tuple[str, ...] | None = None
    """Unseen evaluation trajectories; None = every trajectory that does not train."""
    holdout: Holdout = field(default_factory=Holdout)
    seed: int = 0
    """Seed of the held-out draw (ignored by `every`)."""
    max_frames: int | None = None
    """At most this many frames per trajectory, evenly spaced over its usable frames."""
    max_unseen_frames: int | None = None
    """At most this many frames per unseen (evaluation-only) trajectory, evenly spaced: an evaluation budget
    that leaves training and the held-out frames alone (None: `max_frames` alone)."""

    def __post_init__(self) -> None:
        for name in ("max_frames", "max_unseen_frames"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"{name} must be at least 1, got {value}")
        if self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed}")


@dataclass(frozen=True)
class ExportOptions:
    """Everything an export needs besides the scene, the output folder and the normalization."""

    format: ExportFormat
    condition: ExportCondition
    roles: Roles = field(default_factory=Roles)
    mixed_models: MixedModels = MixedModels.ERROR
    """nerfstudio only: what to do when the cameras need more than one nerfstudio camera model."""
    downscales: tuple[int, ...] = ()
    """Also write `images_<n>/` for each factor n (nerfstudio's `downscale_factor` folders)."""

    def __post_init__(self) -> None:
        if any(n < 2 for n in self.downscales):
            raise ValueError(f"downscale factors must be integers >= 2, got {list(self.downscales)}")
        if len(set(self.downscales)) != len(self.downscales):
            raise ValueError(f"downscale factors repeat: {list(self.downscales)}")
