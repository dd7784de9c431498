"""Tilt and heading errors: well defined at nadir, where DJI yaw and roll differences are not."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pivot_testbed.geometry.dji import enu_from_cam_rotation
from pivot_testbed.geometry.errors import heading_azimuth_deg, pose_errors
from pivot_testbed.geometry.frames import make_pose


def _pose(yaw_deg: float, pitch_deg: float, roll_deg: float = 0.0) -> np.ndarray:
    rotation = np.asarray(enu_from_cam_rotation(yaw_deg, pitch_deg, roll_deg)).reshape(3, 3)
    return make_pose(rotation, [1.0, 2.0, 30.0]).reshape(4, 4)


def _about_up(angle_deg: float) -> np.ndarray:
    """World rotation about ENU up, counter-clockwise from above for a positive angle."""
    return Rotation.from_euler("z", angle_deg, degrees=True).as_matrix()


def test_heading_at_nadir_is_the_turn_about_the_vertical_whatever_yaw_and_roll_say() -> None:
    rng = np.random.default_rng(7)
    reference = _pose(-20.0, -90.0)
    for turn_deg in rng.uniform(-170, 170, size=20):
        tilt = Rotation.from_rotvec(np.radians([0.6, -0.4, 0.0])).as_matrix()
        compared = reference.copy()
        compared[:3, :3] = tilt @ _about_up(-turn_deg) @ reference[:3, :3]  # clockwise turn by turn_deg
        errors = pose_errors(compared, reference)
        # the tilt moves the optical axis' share of the forward-up bisector: at most the tilt itself
        assert errors.heading_deg[0] == pytest.approx(turn_deg, abs=np.hypot(0.6, 0.4))
        assert errors.heading_deg[0] != pytest.approx(turn_deg, abs=1e-6) or turn_deg == 0
        assert errors.tilt_deg[0] == pytest.approx(np.hypot(0.6, 0.4), abs=1e-6)


def test_near_nadir_yaw_and_roll_blow_up_while_tilt_and_heading_stay_small() -> None:
    """The issue's H20T case: cameras 0.5 deg apart across nadir differ by about 180 deg in DJI yaw and roll."""
    reference = _pose(10.0, -89.75)
    compared = reference.copy()
    # tip the camera 0.5 deg about its own x axis (image right): through nadir to the other side
    compared[:3, :3] = reference[:3, :3] @ Rotation.from_euler("x", -0.5, degrees=True).as_matrix()
    errors = pose_errors(compared, reference)
    assert abs(errors.yaw_deg[0]) > 170.0 and abs(errors.roll_deg[0]) > 170.0  # meaningless here
    assert errors.rotation_deg[0] == pytest.approx(0.5, abs=1e-9)
    assert errors.tilt_deg[0] == pytest.approx(0.5, abs=1e-9)
    assert abs(errors.heading_deg[0]) < 0.5


def test_heading_equals_the_yaw_difference_at_any_pitch_and_tilt_the_pitch_difference() -> None:
    for pitch in (-90.0, -60.0, -30.0, 0.0, 20.0):
        errors = pose_errors(_pose(95.0, pitch), _pose(90.0, pitch))
        assert errors.heading_deg[0] == pytest.approx(5.0, abs=1e-9)
        tilted = pose_errors(_pose(90.0, pitch - 3.0), _pose(90.0, pitch))
        assert tilted.tilt_deg[0] == pytest.approx(3.0, abs=1e-9)
        assert tilted.heading_deg[0] == pytest.approx(0.0, abs=1e-9)


def test_heading_azimuth_is_clockwise_from_north_and_wraps() -> None:
    rotations = enu_from_cam_rotation(np.array([0.0, 90.0, 179.0, -179.0]), np.full(4, -90.0), np.zeros(4))
    assert heading_azimuth_deg(rotations) == pytest.approx([0.0, 90.0, 179.0, -179.0], abs=1e-9)
    errors = pose_errors(_pose(-179.0, -90.0), _pose(179.0, -90.0))
    assert errors.heading_deg[0] == pytest.approx(2.0, abs=1e-9)  # across the wrap, not -358


def test_heading_is_nan_where_the_forward_up_bisector_is_vertical() -> None:
    errors = pose_errors(_pose(0.0, 45.0), _pose(0.0, 0.0))  # looking 45 deg up, unrolled: z - y points up
    assert np.isnan(errors.heading_deg[0]) and errors.tilt_deg[0] == pytest.approx(45.0)
