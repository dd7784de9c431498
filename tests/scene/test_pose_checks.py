"""The pose checks' fast paths change nothing: every matrix is accepted or rejected, with the same message, as
by the numpy checks alone (written out here as the reference), near the tolerances included."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.spatial.transform import Rotation

from pivot_testbed.scene.model import (
    ROTATION_TOLERANCE,
    Pose,
    _check_square,
    _plainly_diagonal_psd,
    _plainly_rigid,
    check_rotation,
)


def reference_rigid(rows: list[list[float]]) -> None:
    matrix = _check_square(rows, 4)
    if not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise ValueError(f"last row must be [0, 0, 0, 1], got {matrix[3].tolist()}")
    check_rotation(matrix[:3, :3])


def reference_covariance(rows: list[list[float]]) -> None:
    matrix = _check_square(rows, 3)
    if not np.allclose(matrix, matrix.T, atol=1e-9):
        raise ValueError("position covariance is not symmetric")
    if float(np.linalg.eigvalsh(matrix).min()) < -1e-9:
        raise ValueError("position covariance is not positive semi-definite")


def outcome_of_reference(check: Callable[[list[list[float]]], None], rows: list[list[float]]) -> str | None:
    try:
        check(rows)
    except ValueError as error:
        return str(error)
    return None


def outcome_of_pose(**fields: list[list[float]]) -> str | None:
    try:
        Pose(**fields)
    except ValidationError as error:
        (item,) = error.errors(include_url=False)
        return str(item["msg"]).removeprefix("Value error, ")
    return None


def rigid_candidates() -> list[list[list[float]]]:
    """Rigid transforms, and ones off by a little or a lot: around each tolerance, reflected, non-finite, misshapen."""
    rng = np.random.default_rng(0)
    candidates = []
    for k in range(400):
        matrix = np.eye(4)
        matrix[:3, :3] = Rotation.random(random_state=k).as_matrix()
        matrix[:3, 3] = rng.normal(scale=100.0, size=3)
        kind = k % 8
        if kind == 1:  # noise from well inside to well outside the tolerance
            matrix[:3, :3] += rng.normal(size=(3, 3)) * ROTATION_TOLERANCE * 10.0 ** rng.uniform(-2.0, 1.0)
        elif kind == 2:  # scaled: det and column norms near 1 +- tolerance
            matrix[:3, :3] *= 1.0 + ROTATION_TOLERANCE * rng.uniform(-1.5, 1.5) / 3.0
        elif kind == 3:
            matrix[:3, :3] *= -1.0
        elif kind == 4:
            matrix[3, rng.integers(4)] += 10.0 ** rng.uniform(-11.0, -4.0) * rng.choice([-1.0, 1.0])
        elif kind == 5:
            matrix[rng.integers(4), rng.integers(4)] = rng.choice([math.nan, math.inf, -math.inf])
        elif kind == 6:
            matrix[:3, :3] = np.diag(rng.choice([-1.0, 1.0], size=3))
        candidates.append(matrix.tolist())
    candidates.append([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    candidates.append([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    return candidates


def covariance_candidates() -> list[list[list[float]]]:
    rng = np.random.default_rng(1)
    candidates = [
        np.diag([2.25, 2.25, 6.25]),
        np.diag([0.0, 0.0, 0.0]),
        np.diag([1.0, -1e-10, 1.0]),
        np.diag([1.0, -1e-8, 1.0]),
        np.diag([1.0, math.inf, 1.0]),
        np.diag([1.0, math.nan, 1.0]),
        np.array([[1.0, 0.5, 0.0], [0.5, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        np.array([[1.0, 1e-3, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
    ]
    for _ in range(50):
        root = rng.normal(size=(3, 3))
        candidates.append(root @ root.T - np.eye(3) * rng.uniform(-0.5, 0.5))
    return [c.tolist() for c in candidates]


@pytest.mark.parametrize("rows", rigid_candidates())
def test_rigid_check_matches_the_numpy_check(rows: list[list[float]]) -> None:
    assert outcome_of_pose(world_from_cam=rows) == outcome_of_reference(reference_rigid, rows)


@pytest.mark.parametrize("rows", covariance_candidates())
def test_covariance_check_matches_the_numpy_check(rows: list[list[float]]) -> None:
    identity = np.eye(4).tolist()
    expected = outcome_of_reference(reference_covariance, rows)
    assert outcome_of_pose(world_from_cam=identity, position_covariance_m2=rows) == expected


def test_fast_paths_take_the_common_case_only() -> None:
    """They accept the poses and covariances scenes hold, and nothing the numpy checks would reject."""
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_euler("zyx", [30.0, -80.0, 2.0], degrees=True).as_matrix()
    matrix[:3, 3] = [1e4, -2e3, 120.0]
    assert _plainly_rigid(matrix.tolist())
    assert _plainly_diagonal_psd(np.diag([2.25, 2.25, 6.25]).tolist())
    for rows in rigid_candidates():
        if _plainly_rigid(rows):
            assert outcome_of_reference(reference_rigid, rows) is None
    for rows in covariance_candidates():
        if _plainly_diagonal_psd(rows):
            assert outcome_of_reference(reference_covariance, rows) is None
