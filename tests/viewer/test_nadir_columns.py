"""The viewer's tilt and heading errors: stored ones shown as stored, else computed from the poses alike."""

from __future__ import annotations

import numpy as np
import pytest

from pivot_testbed.geometry.errors import pose_errors
from pivot_testbed.process.stats_stage import run_stats_stage
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.viewer.layers import frame_details, trajectory_poses
from pivot_testbed.viewer.markdown import frame_markdown, trajectory_table
from pivot_testbed.viewer.tables import trajectory_row


def test_tilt_and_heading_columns_agree_stored_or_computed() -> None:
    raw = example_scene(frames_per_trajectory=6)
    stored = run_stats_stage(raw)
    trajectory = raw.trajectory("orbit_inward_low")
    frames = [f for f in trajectory.frames if f.registered]
    expected = pose_errors(
        np.array([f.poses[PoseSource.MEASURED].matrix for f in frames]),
        np.array([f.poses[PoseSource.OPTIMIZED].matrix for f in frames]),
    )
    computed = trajectory_row(trajectory, trajectory_poses(trajectory))
    from_stats = trajectory_row(
        stored.trajectory(trajectory.name), trajectory_poses(stored.trajectory(trajectory.name))
    )
    assert computed.mean_tilt_error_deg == pytest.approx(float(np.mean(expected.tilt_deg)))
    assert computed.mean_heading_error_deg == pytest.approx(float(np.mean(np.abs(expected.heading_deg))))
    assert from_stats.mean_tilt_error_deg == pytest.approx(computed.mean_tilt_error_deg)
    assert from_stats.mean_heading_error_deg == pytest.approx(computed.mean_heading_error_deg)
    assert 0.0 < computed.mean_tilt_error_deg < 6.0  # the example's 2-degree attitude noise
    assert "tilt (°)" in trajectory_table([computed]) and "heading (°)" in trajectory_table([computed])


def test_frame_panel_lists_tilt_and_heading() -> None:
    scene = run_stats_stage(example_scene(frames_per_trajectory=6))
    frame = next(f for f in scene.frames() if f.registered)
    details = frame_details(frame)
    assert frame.errors is not None and details["errors"]["tilt_deg"] == frame.errors.tilt_deg
    text = frame_markdown(details)
    assert "tilt_deg" in text and "heading_deg" in text


def test_a_position_only_frame_shows_its_position_errors_and_no_rotation_errors() -> None:
    """A measured pose without attitude (`rotation_unknown`) carries a placeholder rotation: the viewer shows its
    translation errors and leaves every rotation error empty, in the frame panel and the trajectory table."""
    scene = example_scene(frames_per_trajectory=6)
    trajectory = scene.trajectory("orbit_inward_low")
    for frame in trajectory.frames:
        frame.poses[PoseSource.MEASURED].rotation_unknown = True
    frame = next(f for f in trajectory.frames if f.registered)
    errors = frame_details(frame)["errors"]
    assert errors["translation_m"] is not None and errors["translation_m"] > 0.0
    for name in ("rotation_deg", "tilt_deg", "heading_deg", "yaw_deg", "pitch_deg", "roll_deg"):
        assert errors[name] is None, name
    poses = trajectory_poses(trajectory)
    assert np.isnan(poses.rotation_error_deg).all() and np.isfinite(poses.translation_error_m[poses.registered]).all()
    row = trajectory_row(trajectory, poses)
    assert row.mean_rotation_error_deg is None and row.mean_tilt_error_deg is None
    assert row.mean_translation_error_m is not None
