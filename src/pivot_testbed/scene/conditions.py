"""Pose conditions: which source gives a frame's translation and which its rotation.

A condition is two letters, translation first: `OM` = COLMAP-optimized camera centre with the
device-measured orientation. Frames that lack an asked-for source (an unregistered frame has no
optimized pose) are handled by an explicit `UnregisteredPolicy`, and the choice actually made is
returned with the pose so that consumers can record it per frame. A position-only measured pose
(`Pose.rotation_unknown`) has no rotation to give: a condition that needs it drops the frame.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.geometry.frames import make_pose
from pivot_testbed.scene.enums import PoseSource, UnregisteredPolicy
from pivot_testbed.scene.model import Frame

_CONDITION = re.compile(r"^[MOT]{2}$")


@dataclass(frozen=True)
class PoseCondition:
    """Translation source and rotation source of a pose condition."""

    translation: PoseSource
    rotation: PoseSource

    @classmethod
    def parse(cls, code: str) -> PoseCondition:
        """Parse `OO`, `OM`, `MO`, `MM`, `TT`, ... (case-insensitive)."""
        text = code.strip().upper()
        if not _CONDITION.match(text):
            raise ValueError(
                f"pose condition {code!r}: expected two letters, translation then rotation, "
                "each M (measured), O (optimized) or T (true), e.g. OO, OM, MO, MM, TT"
            )
        return cls(PoseSource.from_letter(text[0]), PoseSource.from_letter(text[1]))

    @property
    def code(self) -> str:
        return self.translation.letter + self.rotation.letter

    @property
    def sources(self) -> frozenset[PoseSource]:
        return frozenset((self.translation, self.rotation))

    def __str__(self) -> str:
        return self.code


@dataclass(frozen=True)
class ChosenPose:
    """A frame's pose under a condition, with the sources that were actually used."""

    world_from_cam: NDArray[np.float64]
    translation_source: PoseSource
    rotation_source: PoseSource

    def fell_back(self, condition: PoseCondition) -> bool:
        return (self.translation_source, self.rotation_source) != (condition.translation, condition.rotation)


def _source_for(frame: Frame, wanted: PoseSource, policy: UnregisteredPolicy) -> PoseSource | None:
    if wanted in frame.poses:
        return wanted
    if policy is UnregisteredPolicy.FALLBACK_MEASURED and PoseSource.MEASURED in frame.poses:
        return PoseSource.MEASURED
    return None


def select_pose(
    frame: Frame, condition: PoseCondition, policy: UnregisteredPolicy = UnregisteredPolicy.DROP
) -> ChosenPose | None:
    """The frame's `world_from_cam` under `condition`, or None when the policy drops the frame.

    With `fallback-measured`, a missing source is replaced by the measured pose for that part
    (translation or rotation) alone; the returned sources say which was used. A rotation that would come
    from a position-only measured pose drops the frame (its rotation is a placeholder).
    """
    translation_source = _source_for(frame, condition.translation, policy)
    rotation_source = _source_for(frame, condition.rotation, policy)
    if rotation_source is not None and frame.poses[rotation_source].rotation_unknown:
        rotation_source = None
    if translation_source is None or rotation_source is None:
        return None
    translation = frame.poses[translation_source].position_m
    rotation = frame.poses[rotation_source].rotation
    return ChosenPose(make_pose(rotation, translation), translation_source, rotation_source)
