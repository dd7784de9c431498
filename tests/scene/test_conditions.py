"""Pose conditions pick translation and rotation from independent sources."""

from __future__ import annotations

import numpy as np
import pytest

from pivot_testbed.distance.scene_matrix import trajectory_pose_set
from pivot_testbed.scene.conditions import PoseCondition, select_pose
from pivot_testbed.scene.enums import PoseSource, UnregisteredPolicy
from pivot_testbed.scene.example import example_scene


def test_parse_and_print() -> None:
    condition = PoseCondition.parse("om")
    assert (condition.translation, condition.rotation) == (PoseSource.OPTIMIZED, PoseSource.MEASURED)
    assert str(condition) == "OM"
    assert PoseCondition.parse("TT").sources == {PoseSource.TRUE}
    for bad in ("O", "OX", "OOO", ""):
        with pytest.raises(ValueError, match="translation then rotation"):
            PoseCondition.parse(bad)


@pytest.mark.parametrize("code", ["OO", "OM", "MO", "MM", "TT", "TM"])
def test_parts_come_from_the_named_sources(code: str) -> None:
    frame = example_scene(frames_per_trajectory=4).trajectories[0].frames[1]
    condition = PoseCondition.parse(code)
    chosen = select_pose(frame, condition)
    assert chosen is not None and not chosen.fell_back(condition)
    np.testing.assert_array_equal(chosen.world_from_cam[:3, 3], frame.poses[condition.translation].position_m)
    np.testing.assert_array_equal(chosen.world_from_cam[:3, :3], frame.poses[condition.rotation].rotation)
    np.testing.assert_array_equal(chosen.world_from_cam[3], [0, 0, 0, 1])


def test_unregistered_frame_policies() -> None:
    frame = example_scene(frames_per_trajectory=6).trajectories[1].frames[3]
    assert not frame.registered
    condition = PoseCondition.parse("OM")
    assert select_pose(frame, condition, UnregisteredPolicy.DROP) is None
    chosen = select_pose(frame, condition, UnregisteredPolicy.FALLBACK_MEASURED)
    assert chosen is not None and chosen.fell_back(condition)
    assert (chosen.translation_source, chosen.rotation_source) == (PoseSource.MEASURED, PoseSource.MEASURED)
    np.testing.assert_array_equal(chosen.world_from_cam, frame.poses[PoseSource.MEASURED].matrix)


def test_a_position_only_measured_rotation_is_never_used() -> None:
    scene = example_scene(frames_per_trajectory=6)
    registered = scene.trajectories[0].frames[1]
    unregistered = scene.trajectories[1].frames[3]
    for frame in (registered, unregistered):
        frame.poses[PoseSource.MEASURED].rotation_unknown = True
    assert select_pose(registered, PoseCondition.parse("OM")) is None
    assert select_pose(registered, PoseCondition.parse("MM")) is None
    chosen = select_pose(registered, PoseCondition.parse("MO"))  # its measured position still serves
    assert chosen is not None
    np.testing.assert_array_equal(chosen.world_from_cam[:3, 3], registered.poses[PoseSource.MEASURED].position_m)
    assert select_pose(unregistered, PoseCondition.parse("OO"), UnregisteredPolicy.FALLBACK_MEASURED) is None


def test_position_only_measured_poses_stay_out_of_the_distances() -> None:
    scene = example_scene(frames_per_trajectory=6)
    trajectory = scene.trajectories[0]
    before = len(trajectory_pose_set(trajectory, PoseSource.MEASURED))
    trajectory.frames[2].poses[PoseSource.MEASURED].rotation_unknown = True
    assert len(trajectory_pose_set(trajectory, PoseSource.MEASURED)) == before - 1
