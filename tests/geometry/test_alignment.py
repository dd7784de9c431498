"""Umeyama least-squares alignment (SE(3) and Sim(3))."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from pivot_testbed.geometry import Similarity, make_pose, umeyama

from .strategies import SETTINGS, pose_batches, rotations, seeds, vectors

scales = st.floats(min_value=0.05, max_value=20.0)
point_clouds = st.tuples(seeds, st.integers(min_value=3, max_value=30)).map(
    lambda s: np.random.default_rng(s[0]).normal(scale=50.0, size=(s[1], 3))
)
"""(N, 3) well-spread points in metres (Gaussian, so almost surely not collinear)."""


def _residual(transform: Similarity, source: np.ndarray, target: np.ndarray) -> float:
    return float(np.sum((transform.apply_points(source) - target) ** 2))


@SETTINGS
@given(point_clouds, rotations, vectors, scales)
def test_recovers_a_similarity_from_noiseless_points(
    source: np.ndarray, rotation: Rotation, translation: np.ndarray, scale: float
) -> None:
    truth = Similarity(rotation=rotation.as_matrix(), translation=translation, scale=scale)
    estimate = umeyama(source, truth.apply_points(source), with_scale=True)
    np.testing.assert_allclose(estimate.rotation, truth.rotation, atol=1e-8)
    np.testing.assert_allclose(estimate.translation, truth.translation, atol=1e-6)
    assert estimate.scale == pytest.approx(scale, rel=1e-9)


@SETTINGS
@given(point_clouds, rotations, vectors)
def test_recovers_a_rigid_transform_with_scale_one(
    source: np.ndarray, rotation: Rotation, translation: np.ndarray
) -> None:
    truth = Similarity(rotation=rotation.as_matrix(), translation=translation)
    target = truth.apply_points(source)
    estimate = umeyama(source, target, with_scale=False)
    assert estimate.scale == 1.0
    np.testing.assert_allclose(estimate.rotation, truth.rotation, atol=1e-8)
    np.testing.assert_allclose(estimate.translation, truth.translation, atol=1e-6)
    # SE(3) mode keeps scale 1 even when the target is scaled
    assert umeyama(source, 3.0 * target, with_scale=False).scale == 1.0


@SETTINGS
@given(point_clouds, rotations, vectors, scales, seeds, st.booleans())
def test_noisy_residual_is_at_most_that_of_identity_and_truth(
    source: np.ndarray, rotation: Rotation, translation: np.ndarray, scale: float, seed: int, with_scale: bool
) -> None:
    truth = Similarity(rotation=rotation.as_matrix(), translation=translation, scale=scale if with_scale else 1.0)
    noise = np.random.default_rng(seed).normal(scale=2.0, size=source.shape)
    target = truth.apply_points(source) + noise
    estimate = umeyama(source, target, with_scale=with_scale)
    residual = _residual(estimate, source, target)
    identity = Similarity(rotation=np.eye(3), translation=np.zeros(3))
    tolerance = 1e-9 * max(1.0, float(np.sum(target**2)))
    assert residual <= _residual(identity, source, target) + tolerance
    assert residual <= _residual(truth, source, target) + tolerance
    assert np.linalg.det(estimate.rotation) == pytest.approx(1.0)


def test_reflection_is_corrected_to_a_proper_rotation() -> None:
    source = np.random.default_rng(0).normal(size=(20, 3))
    mirrored = source * [-1.0, 1.0, 1.0]
    estimate = umeyama(source, mirrored, with_scale=True)
    assert np.linalg.det(estimate.rotation) == pytest.approx(1.0)
    np.testing.assert_allclose(estimate.rotation.T @ estimate.rotation, np.eye(3), atol=1e-12)
    assert estimate.scale > 0.0


def test_planar_points_mirrored_in_plane_are_a_rotation() -> None:
    # For coplanar points (rank-2 covariance) a mirror x -> -x equals a half turn about y: Umeyama's
    # det(U) det(V) rule recovers it exactly.
    source = np.random.default_rng(1).normal(size=(10, 3)) * [1.0, 1.0, 0.0]
    target = source * [-1.0, 1.0, 1.0]
    estimate = umeyama(source, target, with_scale=True)
    np.testing.assert_allclose(estimate.rotation, np.diag([-1.0, 1.0, -1.0]), atol=1e-12)
    np.testing.assert_allclose(estimate.apply_points(source), target, atol=1e-12)
    assert estimate.scale == pytest.approx(1.0)


def test_three_points_are_enough() -> None:
    source = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    truth = Similarity(rotation=Rotation.from_euler("z", 90, degrees=True).as_matrix(), translation=np.ones(3))
    estimate = umeyama(source, truth.apply_points(source), with_scale=False)
    np.testing.assert_allclose(estimate.rotation, truth.rotation, atol=1e-12)
    np.testing.assert_allclose(estimate.translation, truth.translation, atol=1e-12)


@SETTINGS
@given(rotations, vectors, scales, pose_batches)
def test_apply_poses_moves_centres_and_rotates_orientations(
    rotation: Rotation, translation: np.ndarray, scale: float, poses: np.ndarray
) -> None:
    transform = Similarity(rotation=rotation.as_matrix(), translation=translation, scale=scale)
    moved = transform.apply_poses(poses)
    assert moved.shape == poses.shape
    np.testing.assert_allclose(moved[:, :3, 3], transform.apply_points(poses[:, :3, 3]))
    np.testing.assert_allclose(moved[:, :3, :3], transform.rotation @ poses[:, :3, :3], atol=1e-12)
    np.testing.assert_allclose(moved[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (len(poses), 1)))
    homogeneous = np.c_[poses[:, :3, 3], np.ones(len(poses))]
    np.testing.assert_allclose((homogeneous @ transform.matrix.T)[:, :3], moved[:, :3, 3])


def test_aligning_poses_recovers_the_reference() -> None:
    rng = np.random.default_rng(2)
    reference = make_pose(Rotation.random(12, rng=rng).as_matrix(), rng.normal(scale=30.0, size=(12, 3)))
    truth = Similarity(rotation=Rotation.random(rng=rng).as_matrix(), translation=rng.normal(size=3), scale=0.4)
    drifted = truth.apply_poses(reference)
    estimate = umeyama(drifted[:, :3, 3], reference[:, :3, 3], with_scale=True)
    np.testing.assert_allclose(estimate.apply_poses(drifted), reference, atol=1e-8)


def test_rejects_too_few_points() -> None:
    with pytest.raises(ValueError, match="at least 3"):
        umeyama(np.zeros((2, 3)), np.zeros((2, 3)), with_scale=True)


def test_rejects_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match="differ in shape"):
        umeyama(np.zeros((4, 3)), np.zeros((5, 3)), with_scale=True)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        umeyama(np.zeros((4, 2)), np.zeros((4, 2)), with_scale=True)


@pytest.mark.parametrize("with_scale", [False, True])
def test_rejects_collinear_and_coincident_points(with_scale: bool) -> None:
    line = np.outer(np.arange(6.0), [1.0, 2.0, 3.0]) + np.array([10.0, 0.0, -5.0])
    with pytest.raises(ValueError, match="collinear"):
        umeyama(line, line + 1.0, with_scale=with_scale)
    spread = np.random.default_rng(3).normal(size=(6, 3))
    with pytest.raises(ValueError, match="collinear"):
        umeyama(spread, line, with_scale=with_scale)  # a collinear target is degenerate too
    with pytest.raises(ValueError, match="coincident"):
        umeyama(np.ones((5, 3)), spread[:5], with_scale=with_scale)


def test_rejects_non_finite_points() -> None:
    points = np.random.default_rng(4).normal(size=(5, 3))
    bad = points.copy()
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        umeyama(bad, points, with_scale=False)
