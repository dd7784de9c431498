"""The directed pose Chamfer distance: its definition, its parameters and its errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pivot_testbed.distance import (
    ChamferParams,
    PoseSet,
    Variant,
    chamfer_matrices,
    directed_chamfer,
    nearest_mean_distances,
    scene_distances,
    symmetric_chamfer,
)
from pivot_testbed.geometry.frames import make_pose
from pivot_testbed.geometry.rotations import geodesic_angle_deg
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.example import example_scene


def poses(rotations_deg: list[float], centres: list[list[float]]) -> np.ndarray:
    rotation = Rotation.from_euler("z", np.array(rotations_deg)[:, None], degrees=True).as_matrix()
    return make_pose(rotation, np.array(centres, dtype=float))


def brute_force(a: np.ndarray, b: np.ndarray, params: ChamferParams, variant: Variant) -> float:
    total = 0.0
    for pose_a in a:
        distances = []
        for pose_b in b:
            d_t = math.dist(pose_a[:3, 3], pose_b[:3, 3]) / params.scale_t_m
            d_r = float(geodesic_angle_deg(pose_a[:3, :3], pose_b[:3, :3])) / params.scale_r_deg
            d = {Variant.T: d_t, Variant.R: d_r, Variant.TR: params.weight_t * d_t + params.weight_r * d_r}[variant]
            distances.append(d)
        total += float(np.mean(sorted(distances)[: params.k]))
    return total / len(a)


def test_hand_computed_case() -> None:
    a = poses([0.0, 90.0], [[0, 0, 0], [10, 0, 0]])
    b = poses([0.0, 0.0, 180.0], [[0, 0, 0], [4, 0, 0], [10, 0, 0]])
    params = ChamferParams(scale_t_m=10.0, scale_r_deg=180.0)
    # d_t: a0 -> 0; a1 -> 0 (b2). d_r: a0 -> 0; a1 -> 90 deg = 0.5.
    assert directed_chamfer(a, b, params, "t") == pytest.approx(0.0)
    assert directed_chamfer(a, b, params, "r") == pytest.approx(0.25)
    # d_tr takes its own nearest neighbour: a1 to b2 costs 0.5 * 0 + 0.5 * 0.5 = 0.25, to b1: 0.5 * 0.6 + 0.5 * 0.5
    assert directed_chamfer(a, b, params, "tr") == pytest.approx((0.0 + 0.25) / 2)


def test_each_variant_has_its_own_neighbours() -> None:
    a = poses([0.0], [[0, 0, 0]])
    b = poses([180.0, 0.0], [[0.5, 0, 0], [5, 0, 0]])
    params = ChamferParams(scale_t_m=10.0)
    d_t, d_r, d_tr = (directed_chamfer(a, b, params, v) for v in ("t", "r", "tr"))
    assert d_t == pytest.approx(0.05) and d_r == pytest.approx(0.0)
    assert d_tr == pytest.approx(min(0.5 * 0.05 + 0.5 * 1.0, 0.5 * 0.5 + 0.0))
    assert d_tr > 0.5 * d_t + 0.5 * d_r


@pytest.mark.parametrize("k", [1, 3])
def test_matches_the_definition_on_random_poses(k: int) -> None:
    rng = np.random.default_rng(3)
    a = make_pose(Rotation.random(17, random_state=rng).as_matrix(), rng.normal(size=(17, 3)) * 5)
    b = make_pose(Rotation.random(23, random_state=rng).as_matrix(), rng.normal(size=(23, 3)) * 5)
    params = ChamferParams(scale_t_m=12.0, scale_r_deg=90.0, k=k, weight_t=0.3, weight_r=0.7)
    for variant in Variant:
        assert directed_chamfer(a, b, params, variant) == pytest.approx(brute_force(a, b, params, variant), abs=1e-13)


def test_chunking_does_not_change_the_values() -> None:
    rng = np.random.default_rng(5)
    a = PoseSet.from_poses(make_pose(Rotation.random(50, random_state=rng).as_matrix(), rng.normal(size=(50, 3))))
    b = PoseSet.from_poses(make_pose(Rotation.random(40, random_state=rng).as_matrix(), rng.normal(size=(40, 3))))
    params = ChamferParams(scale_t_m=3.0, k=2)
    whole = nearest_mean_distances(a, b, params)
    tiny = nearest_mean_distances(a, b, params, chunk_elements=7)
    for variant in Variant:
        np.testing.assert_allclose(whole[variant], tiny[variant], rtol=1e-13, atol=0)  # BLAS order only


def test_matrix_equals_pairwise_directed_distances() -> None:
    rng = np.random.default_rng(7)
    groups = [
        make_pose(Rotation.random(n, random_state=rng).as_matrix(), rng.normal(size=(n, 3)) * 4) for n in (5, 9, 3)
    ]
    params = ChamferParams(scale_t_m=8.0, k=2)
    matrices = chamfer_matrices([PoseSet.from_poses(g) for g in groups], params, chunk_elements=10)
    for i, a in enumerate(groups):
        for j, b in enumerate(groups):
            for variant in Variant:
                assert matrices[variant][i, j] == pytest.approx(directed_chamfer(a, b, params, variant), abs=1e-12)


def test_symmetric_is_the_mean_of_both_directions() -> None:
    a = poses([0.0, 30.0], [[0, 0, 0], [1, 0, 0]])
    b = poses([0.0], [[3, 0, 0]])
    params = ChamferParams(scale_t_m=1.0)
    expected = (directed_chamfer(a, b, params) + directed_chamfer(b, a, params)) / 2
    assert symmetric_chamfer(a, b, params) == pytest.approx(expected)
    assert directed_chamfer(a, b, params) != pytest.approx(directed_chamfer(b, a, params))


def test_empty_sets_and_large_k_are_errors() -> None:
    a = poses([0.0], [[0, 0, 0]])
    empty = np.zeros((0, 4, 4))
    params = ChamferParams(scale_t_m=1.0)
    with pytest.raises(ValueError, match="evaluated pose set A is empty"):
        directed_chamfer(empty, a, params)
    with pytest.raises(ValueError, match="reference pose set B is empty"):
        directed_chamfer(a, empty, params)
    with pytest.raises(ValueError, match=r"k = 2 is larger than the reference set \(\|B\| = 1\)"):
        directed_chamfer(a, a, ChamferParams(scale_t_m=1.0, k=2))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"scale_t_m": 0.0}, "scale_t_m"),
        ({"scale_t_m": 1.0, "scale_r_deg": -1.0}, "scale_r_deg"),
        ({"scale_t_m": 1.0, "k": 0}, "k must be"),
        ({"scale_t_m": 1.0, "weight_t": 0.0, "weight_r": 0.0}, "weights"),
    ],
)
def test_bad_parameters(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ChamferParams(**kwargs)  # type: ignore[arg-type]


def test_scene_matrix_uses_the_scene_scale_and_records_it() -> None:
    scene = example_scene(frames_per_trajectory=8)
    result = scene_distances(scene, source=PoseSource.OPTIMIZED)
    centres = np.array([f.poses[PoseSource.OPTIMIZED].position_m for f in scene.frames() if f.registered])
    assert result.params.scale_t_m == pytest.approx(np.linalg.norm(centres.max(0) - centres.min(0)))
    assert np.allclose(np.diag(result.matrices[Variant.TR]), 0.0)
    record = result.to_records()[0]
    assert (record.k, record.scale_r_deg, record.weight_t, record.pose_source) == (1, 180.0, 0.5, PoseSource.OPTIMIZED)
    # the measured matrix uses the same scale: scene-time and evaluation-time numbers are one quantity
    assert scene_distances(scene, source=PoseSource.MEASURED).params == result.params


def test_scene_matrix_skips_trajectories_without_poses_of_the_source() -> None:
    scene = example_scene(frames_per_trajectory=4)
    result = scene_distances(scene, source=PoseSource.OPTIMIZED, k=3)
    assert "orbit_outward_low" in result.skipped  # 2 of its 4 frames are unregistered
    assert "orbit_outward_low" not in result.trajectories
