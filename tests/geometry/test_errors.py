"""Pose errors between pose sets, and their summaries."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pivot_testbed.geometry import make_pose, measured_world_from_cam, pose_errors, summarize

from .strategies import SETTINGS, pitches, pose_batches, poses, rolls, vectors, yaws

FIELDS = ("translation_m", "horizontal_m", "vertical_m", "rotation_deg", "yaw_deg", "pitch_deg", "roll_deg")


@SETTINGS
@given(pose_batches)
def test_pose_against_itself_is_zero(poses: np.ndarray) -> None:
    errors = pose_errors(poses, poses)
    for field in FIELDS:
        values = getattr(errors, field)
        assert values.shape == (len(poses),)
        np.testing.assert_allclose(values, 0.0, atol=1e-5, err_msg=field)


@SETTINGS
@given(st.lists(st.tuples(poses, poses), min_size=1, max_size=6))
def test_translation_and_rotation_are_symmetric(pairs: list[tuple[np.ndarray, np.ndarray]]) -> None:
    a = np.stack([first for first, _ in pairs])
    b = np.stack([second for _, second in pairs])
    ab, ba = pose_errors(a, b), pose_errors(b, a)
    np.testing.assert_allclose(ab.translation_m, ba.translation_m)
    np.testing.assert_allclose(ab.horizontal_m, ba.horizontal_m)
    np.testing.assert_allclose(ab.vertical_m, -ba.vertical_m)
    np.testing.assert_allclose(ab.rotation_deg, ba.rotation_deg, atol=1e-6)
    assert np.all(ab.horizontal_m <= ab.translation_m + 1e-12)


@SETTINGS
@given(yaws, pitches, rolls, st.floats(min_value=-179.0, max_value=179.0), vectors)
def test_pure_yaw_offset(yaw: float, pitch: float, roll: float, offset: float, position: np.ndarray) -> None:
    reference = measured_world_from_cam(position, yaw, pitch, roll)
    compared = measured_world_from_cam(position, yaw + offset, pitch, roll)
    errors = pose_errors(compared, reference)
    assert errors.rotation_deg[0] == pytest.approx(abs(offset), abs=1e-5)
    assert errors.yaw_deg[0] == pytest.approx(offset, abs=1e-5)
    assert errors.pitch_deg[0] == pytest.approx(0.0, abs=1e-5)
    assert errors.translation_m[0] == 0.0


def test_yaw_difference_wraps_across_north() -> None:
    reference = measured_world_from_cam(np.zeros(3), 170.0, -45.0, 0.0)
    compared = measured_world_from_cam(np.zeros(3), -170.0, -45.0, 0.0)
    errors = pose_errors(compared, reference)
    assert errors.yaw_deg[0] == pytest.approx(20.0)
    assert errors.rotation_deg[0] == pytest.approx(20.0)


def test_translation_components_and_sign() -> None:
    reference = make_pose(np.eye(3), np.array([0.0, 0.0, 100.0]))
    compared = make_pose(np.eye(3), np.array([3.0, 4.0, 98.0]))
    errors = pose_errors(compared, reference)
    assert errors.horizontal_m[0] == pytest.approx(5.0)
    assert errors.vertical_m[0] == pytest.approx(-2.0)  # compared is 2 m below the reference
    assert errors.translation_m[0] == pytest.approx(np.sqrt(29.0))


def test_rejects_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match="differ in shape"):
        pose_errors(np.stack([np.eye(4)] * 2), np.stack([np.eye(4)] * 3))
    with pytest.raises(ValueError, match="4, 4"):
        pose_errors(np.eye(3), np.eye(3))


def test_summarize() -> None:
    summary = summarize([1.0, -1.0, 3.0])
    assert summary.mean == pytest.approx(1.0)
    assert summary.median == pytest.approx(1.0)
    assert summary.rmse == pytest.approx(np.sqrt(11.0 / 3.0))
    mean, median, rmse = summarize(np.array([2.0]))
    assert (mean, median, rmse) == (2.0, 2.0, 2.0)
    with pytest.raises(ValueError, match="empty"):
        summarize([])
    with pytest.raises(ValueError, match="non-finite"):
        summarize([1.0, float("nan")])
