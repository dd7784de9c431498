"""Trajectory roles and the per-frame split of an export.

Every frame of a training or evaluation trajectory gets one `FrameSplit`:

- `train`: a training frame (pose under the training pose condition);
- `seen`: held out of a training trajectory for evaluation (pose under the evaluation pose condition);
- `unseen`: a frame of an evaluation trajectory (pose under the evaluation pose condition);
- `dropped`: lacks an asked-for pose source and the policy is `drop` (an unregistered frame under `O?`);
- `skipped`: usable, but left out by `max_frames` (or, in an unseen trajectory, `max_unseen_frames`).

Frames are drawn over the *usable* frames of a trajectory (those with a pose under the condition): first
`max_frames` of them evenly spaced, then the held-out share. The seeded draw ranks all frames of a
trajectory by one permutation that depends only on the seed and the trajectory's name, and holds out the
first ones of that ranking that are usable, so two conditions with almost the same usable frames hold out
almost the same frames.

With `eval_aligned`, the evaluation poses (e.g. the true ones) are then mapped into the training poses' frame
(e.g. the measured ones) by one similarity fitted on the training frames alone (`EvalAlignment`): a model
trained on the condition's poses lives in their frame, and the reference poses must be asked for there; no
evaluation frame takes part in the fit, so nothing of what is scored leaks into it.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from pivot_testbed.export.condition import ExportCondition, Roles
from pivot_testbed.geometry.alignment import Similarity
from pivot_testbed.geometry.camera_alignment import align_centres, residual_rms_m
from pivot_testbed.scene.conditions import ChosenPose, PoseCondition, select_pose
from pivot_testbed.scene.enums import AltitudeBand, CameraDirection, MotionType
from pivot_testbed.scene.model import Frame, Intrinsics, Scene, Trajectory


class FrameSplit(StrEnum):
    TRAIN = "train"
    SEEN = "seen"
    UNSEEN = "unseen"
    DROPPED = "dropped"
    SKIPPED = "skipped"

    @property
    def exported(self) -> bool:
        return self in (FrameSplit.TRAIN, FrameSplit.SEEN, FrameSplit.UNSEEN)

    @property
    def is_eval(self) -> bool:
        return self in (FrameSplit.SEEN, FrameSplit.UNSEEN)


_DEFAULT_TRAVERSAL_DIRECTIONS = frozenset({"forward", "left", "right"})
DEFAULT_TRAIN_RULE = (
    "inward orbits (motion orbit, camera scene_inward) and low traversals named forward/left/right "
    "(motion traversal, altitude low), else the first trajectory"
)


def is_default_train(trajectory: Trajectory) -> bool:
    """Whether a trajectory belongs to the BM1-style default training set (see `DEFAULT_TRAIN_RULE`)."""
    metadata = trajectory.metadata
    if metadata.motion_type is MotionType.ORBIT and metadata.camera_direction is CameraDirection.SCENE_INWARD:
        return True
    return (
        metadata.motion_type is MotionType.TRAVERSAL
        and metadata.altitude_band is AltitudeBand.LOW
        and bool(_DEFAULT_TRAVERSAL_DIRECTIONS & set(trajectory.name.lower().split("_")))
    )


@dataclass(frozen=True)
class ResolvedRoles:
    """The trajectories of each role, in scene order, and which lists came from the defaults."""

    train: tuple[str, ...]
    eval: tuple[str, ...]
    unused: tuple[str, ...]
    train_defaulted: bool
    eval_defaulted: bool

    def role_of(self, name: str) -> str:
        return "train" if name in self.train else "eval" if name in self.eval else "unused"

    def describe(self) -> str:
        """One line saying what was chosen and why, for the screen."""
        train_how = f"default: {DEFAULT_TRAIN_RULE}" if self.train_defaulted else "given"
        eval_how = "default: every other trajectory" if self.eval_defaulted else "given"
        unused = f"; unused: {', '.join(self.unused)}" if self.unused else ""
        return (
            f"train: {', '.join(self.train)} ({train_how}); "
            f"eval: {', '.join(self.eval) or '(none)'} ({eval_how}){unused}"
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "train": list(self.train),
            "eval": list(self.eval),
            "unused": list(self.unused),
            "train_chosen_by": f"default ({DEFAULT_TRAIN_RULE})" if self.train_defaulted else "given",
            "eval_chosen_by": "default (every trajectory that does not train)" if self.eval_defaulted else "given",
        }


def _checked_names(scene: Scene, names: Sequence[str], option: str, allow_empty: bool = False) -> tuple[str, ...]:
    unique = tuple(dict.fromkeys(names))
    if not unique and not allow_empty:
        raise ValueError(f"{option}: the list of trajectories is empty")
    unknown = [name for name in unique if name not in scene.trajectory_names]
    if unknown:
        raise ValueError(
            f"{option}: unknown trajectory {', '.join(repr(n) for n in unknown)}; "
            f"scene {scene.name!r} has: {', '.join(scene.trajectory_names)}"
        )
    return unique


def resolve_roles(scene: Scene, roles: Roles) -> ResolvedRoles:
    """Check the given trajectory lists against the scene and fill in the defaults."""
    if not scene.trajectories:
        raise ValueError(f"scene {scene.name!r} has no trajectories")
    given_train = None if roles.train is None else set(_checked_names(scene, roles.train, "train"))
    # an explicit empty evaluation list means: no unseen trajectory, the held-out frames only
    given_eval = None if roles.eval is None else set(_checked_names(scene, roles.eval, "eval", allow_empty=True))
    if given_train is not None and given_eval is not None:
        overlap = [name for name in scene.trajectory_names if name in given_train & given_eval]
        if overlap:
            raise ValueError(f"trajectories listed both to train and to evaluate: {', '.join(overlap)}")
    if given_train is None:
        excluded = given_eval or set()
        candidates = [t.name for t in scene.trajectories if t.name not in excluded]
        if not candidates:
            raise ValueError("every trajectory of the scene is listed to evaluate: none is left to train")
        train_set = {t.name for t in scene.trajectories if is_default_train(t) and t.name not in excluded}
        train_set = train_set or {candidates[0]}
    else:
        train_set = given_train
    eval_set = given_eval if given_eval is not None else set(scene.trajectory_names) - train_set
    in_order = scene.trajectory_names
    return ResolvedRoles(
        train=tuple(n for n in in_order if n in train_set),
        eval=tuple(n for n in in_order if n in eval_set),
        unused=tuple(n for n in in_order if n not in train_set | eval_set),
        train_defaulted=given_train is None,
        eval_defaulted=given_eval is None,
    )


@dataclass(frozen=True)
class PlannedFrame:
    """One frame of a training or evaluation trajectory, its split and (if exported) its chosen pose."""

    frame: Frame
    split: FrameSplit
    pose: ChosenPose | None
    """`world_from_cam` in the scene's ENU world (OpenCV axes) and the sources used; None unless exported."""
    condition: PoseCondition
    """The pose condition the frame was asked under (training or evaluation)."""

    @property
    def fell_back(self) -> bool:
        return self.pose is not None and self.pose.fell_back(self.condition)


@dataclass(frozen=True)
class TrajectoryCounts:
    role: str
    frames: int
    train: int
    seen: int
    unseen: int
    dropped: int
    skipped: int
    fallback: int
    """Exported frames whose pose fell back to the measured source for a part."""

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class EvalAlignment:
    """The similarity `train_from_eval` (scene ENU, metres) applied to every evaluation pose, and its fit."""

    train_from_eval: Similarity
    frames: int
    """Training frames the fit used (those with both the training and the evaluation pose sources)."""
    rmse_m: float
    """RMS distance of the mapped training centres from their training-condition centres (metres)."""

    def as_dict(self) -> dict[str, Any]:
        return {
            "fitted_on": "training frames only: their evaluation-condition camera centres onto their "
            "training-condition ones (Umeyama's rotation, the symmetric scale of geometry.camera_alignment); "
            "orientations follow the similarity's rotation",
            "scale": self.train_from_eval.scale,
            "rotation": self.train_from_eval.rotation.tolist(),
            "translation_m": self.train_from_eval.translation.tolist(),
            "frames": self.frames,
            "rmse_m": self.rmse_m,
        }


@dataclass(frozen=True)
class SplitPlan:
    roles: ResolvedRoles
    frames: tuple[PlannedFrame, ...]
    """Every frame of the training and evaluation trajectories, in scene order."""
    intrinsics: dict[str, Intrinsics]
    """The condition's intrinsics of each training and evaluation trajectory."""
    eval_intrinsics: dict[str, Intrinsics] = field(default_factory=dict)
    """The evaluation cameras' intrinsics of each trajectory where they differ from `intrinsics`."""
    eval_alignment: EvalAlignment | None = None
    """How the evaluation poses were brought into the training poses' frame (`eval_aligned`), else None."""

    def intrinsics_of(self, planned: PlannedFrame) -> Intrinsics:
        """The intrinsics a frame is exported with: the evaluation cameras' for a seen or unseen frame."""
        name = planned.frame.trajectory_name
        if planned.split.is_eval and name in self.eval_intrinsics:
            return self.eval_intrinsics[name]
        return self.intrinsics[name]

    @property
    def exported(self) -> tuple[PlannedFrame, ...]:
        return tuple(f for f in self.frames if f.split.exported)

    def counts(self) -> dict[str, TrajectoryCounts]:
        out = {}
        for name in (*self.roles.train, *self.roles.eval):
            mine = [f for f in self.frames if f.frame.trajectory_name == name]
            out[name] = TrajectoryCounts(
                role=self.roles.role_of(name),
                frames=len(mine),
                fallback=sum(f.fell_back for f in mine),
                **{split.value: sum(f.split is split for f in mine) for split in FrameSplit},
            )
        return out


def _check_sources(scene: Scene, condition: ExportCondition, roles: ResolvedRoles) -> None:
    available = scene.pose_sources()
    needed = condition.poses.sources | condition.eval_pose_condition.sources
    missing = sorted(source.value for source in needed - available)
    if missing:
        have = ", ".join(sorted(source.value for source in available)) or "none"
        raise ValueError(
            f"pose condition {condition.poses.code}/{condition.eval_pose_condition.code} needs {', '.join(missing)} "
            f"poses, which scene {scene.name!r} lacks (it has: {have})"
        )
    for source in dict.fromkeys((condition.intrinsics, condition.eval_intrinsics_source)):
        lacking = []
        for name in (*roles.train, *roles.eval):
            trajectory = scene.trajectory(name)
            if source not in trajectory.intrinsics:
                have = ", ".join(sorted(s.value for s in trajectory.intrinsics)) or "none"
                lacking.append(f"{name} (it has: {have})")
        if lacking:
            raise ValueError(f"intrinsics source {source.value!r} missing for {'; '.join(lacking)}")


def evenly_spaced(count: int, keep: int | None) -> list[int]:
    """Indices of `keep` of `count` items evenly spaced from the first to the last, halves rounded up
    (all if keep is None)."""
    if keep is None or keep >= count:
        return list(range(count))
    if keep == 1:
        return [0]
    return [int(i) for i in np.floor(np.linspace(0.0, count - 1.0, keep) + 0.5)]


def _ranking(trajectory: Trajectory, seed: int) -> list[int]:
    """A permutation of the trajectory's frame positions that depends only on the seed and its name."""
    rng = np.random.default_rng([seed, zlib.crc32(trajectory.name.encode("utf-8"))])
    return [int(i) for i in rng.permutation(len(trajectory.frames))]


def _train_trajectory(trajectory: Trajectory, condition: ExportCondition, roles: Roles) -> list[PlannedFrame]:
    train_condition, eval_condition = condition.poses, condition.eval_pose_condition
    train_poses = [select_pose(f, train_condition, condition.unregistered) for f in trajectory.frames]
    usable = [i for i, pose in enumerate(train_poses) if pose is not None]
    kept = [usable[j] for j in evenly_spaced(len(usable), roles.max_frames)]
    eval_poses = {i: select_pose(trajectory.frames[i], eval_condition, condition.unregistered) for i in kept}
    eligible = {i for i in kept if eval_poses[i] is not None}
    holdout = roles.holdout
    if holdout.every is not None:
        held = {i for position, i in enumerate(kept) if position % holdout.every == 0 and i in eligible}
    else:
        share = holdout.fraction or 0.0
        wanted = min(math.floor(share * len(kept) + 0.5), len(eligible))
        held = set([i for i in _ranking(trajectory, roles.seed) if i in eligible][:wanted])
    planned = []
    kept_set = set(kept)
    for i, frame in enumerate(trajectory.frames):
        if train_poses[i] is None:
            planned.append(PlannedFrame(frame, FrameSplit.DROPPED, None, train_condition))
        elif i not in kept_set:
            planned.append(PlannedFrame(frame, FrameSplit.SKIPPED, None, train_condition))
        elif i in held:
            planned.append(PlannedFrame(frame, FrameSplit.SEEN, eval_poses[i], eval_condition))
        else:
            planned.append(PlannedFrame(frame, FrameSplit.TRAIN, train_poses[i], train_condition))
    return planned


def _eval_trajectory(trajectory: Trajectory, condition: ExportCondition, roles: Roles) -> list[PlannedFrame]:
    eval_condition = condition.eval_pose_condition
    poses = [select_pose(f, eval_condition, condition.unregistered) for f in trajectory.frames]
    usable = [i for i, pose in enumerate(poses) if pose is not None]
    budgets = [b for b in (roles.max_frames, roles.max_unseen_frames) if b is not None]
    kept = {usable[j] for j in evenly_spaced(len(usable), min(budgets) if budgets else None)}
    planned = []
    for i, frame in enumerate(trajectory.frames):
        if poses[i] is None:
            planned.append(PlannedFrame(frame, FrameSplit.DROPPED, None, eval_condition))
        elif i not in kept:
            planned.append(PlannedFrame(frame, FrameSplit.SKIPPED, None, eval_condition))
        else:
            planned.append(PlannedFrame(frame, FrameSplit.UNSEEN, poses[i], eval_condition))
    return planned


MIN_ALIGNMENT_FRAMES = 3


def _align_eval_poses(
    scene: Scene, condition: ExportCondition, frames: list[PlannedFrame]
) -> tuple[list[PlannedFrame], EvalAlignment]:
    """`frames` with every evaluation pose mapped by the similarity fitted on the training frames (see module)."""
    eval_condition = condition.eval_pose_condition
    train_centres, eval_centres = [], []
    for planned in frames:
        if planned.split is not FrameSplit.TRAIN or planned.pose is None:
            continue
        reference = select_pose(planned.frame, eval_condition, condition.unregistered)
        if reference is not None:
            train_centres.append(planned.pose.world_from_cam[:3, 3])
            eval_centres.append(reference.world_from_cam[:3, 3])
    if len(train_centres) < MIN_ALIGNMENT_FRAMES:
        raise ValueError(
            f"scene {scene.name!r}: aligning the {eval_condition.code} evaluation poses onto the "
            f"{condition.poses.code} training poses needs {MIN_ALIGNMENT_FRAMES} training frames with both, "
            f"got {len(train_centres)}"
        )
    source, target = np.asarray(eval_centres), np.asarray(train_centres)
    similarity = align_centres(source, target)
    rmse = residual_rms_m(similarity, source, target)
    aligned = []
    for planned in frames:
        pose = planned.pose
        if planned.split.is_eval and pose is not None:
            world_from_cam = similarity.apply_poses(pose.world_from_cam)
            moved = ChosenPose(world_from_cam, pose.translation_source, pose.rotation_source)
            planned = PlannedFrame(planned.frame, planned.split, moved, planned.condition)
        aligned.append(planned)
    return aligned, EvalAlignment(similarity, len(train_centres), rmse)


def plan_split(scene: Scene, condition: ExportCondition, roles: Roles) -> SplitPlan:
    """Resolve the roles, check the scene has every source the condition needs, and split every frame.

    Raises ValueError for an unknown trajectory, overlapping lists, a missing pose or intrinsics source,
    or a condition under which no training frame is left.
    """
    resolved = resolve_roles(scene, roles)
    _check_sources(scene, condition, resolved)
    frames: list[PlannedFrame] = []
    for trajectory in scene.trajectories:
        if trajectory.name in resolved.train:
            frames += _train_trajectory(trajectory, condition, roles)
        elif trajectory.name in resolved.eval:
            frames += _eval_trajectory(trajectory, condition, roles)
    alignment = None
    if condition.eval_aligned and any(f.split is FrameSplit.TRAIN for f in frames):
        frames, alignment = _align_eval_poses(scene, condition, frames)
    plan = SplitPlan(
        roles=resolved,
        frames=tuple(frames),
        intrinsics={
            name: scene.trajectory(name).intrinsics[condition.intrinsics] for name in (*resolved.train, *resolved.eval)
        },
        eval_intrinsics={
            name: scene.trajectory(name).intrinsics[condition.eval_intrinsics_source]
            for name in (*resolved.train, *resolved.eval)
            if condition.eval_intrinsics_source is not condition.intrinsics
        },
        eval_alignment=alignment,
    )
    if not any(f.split is FrameSplit.TRAIN for f in plan.frames):
        usable = ", ".join(
            f"{name} ({counts.frames - counts.dropped} of {counts.frames} usable)"
            for name, counts in plan.counts().items()
            if counts.role == "train"
        )
        raise ValueError(
            f"no training frame under pose condition {condition.poses.code} with unregistered frames "
            f"{condition.unregistered.value!r}: {usable}"
        )
    return plan
