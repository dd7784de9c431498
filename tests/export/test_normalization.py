"""One normalization per benchmark: computed from reference training centres, exact to undo, reusable."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pivot_testbed.export import Normalization, compute_normalization, default_reference_condition, load_normalization
from pivot_testbed.scene.conditions import PoseCondition, select_pose
from pivot_testbed.scene.model import Scene
from tests.export.scenes import without

TRAIN = ("orbit_inward_low", "orbit_inward_mid", "traversal_forward_low")


def _centres(scene: Scene, condition: PoseCondition) -> np.ndarray:
    poses = [select_pose(f, condition) for name in TRAIN for f in scene.trajectory(name).frames]
    return np.array([p.world_from_cam[:3, 3] for p in poses if p is not None])


def test_centre_and_scale_fit_the_reference_training_centres_into_unit_box(scene: Scene) -> None:
    normalization = compute_normalization(scene, TRAIN)
    centres = _centres(scene, PoseCondition.parse("OO"))
    assert normalization.reference_condition == "OO" and normalization.reference_frames == len(centres) == 23
    np.testing.assert_allclose(normalization.centre_m, centres.mean(axis=0))
    exported = normalization.points_to_export(centres)
    np.testing.assert_allclose(exported.mean(axis=0), 0.0, atol=1e-12)
    assert np.abs(exported).max() == pytest.approx(1.0)
    assert normalization.rotation == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def test_reference_condition_is_optimized_when_present_else_measured(scene: Scene) -> None:
    assert default_reference_condition(scene).code == "OO"
    measured_only = without(scene, pose_source="optimized")
    assert default_reference_condition(measured_only).code == "MM"
    normalization = compute_normalization(measured_only, TRAIN)
    assert normalization.reference_condition == "MM" and normalization.reference_frames == 24
    np.testing.assert_allclose(normalization.centre_m, _centres(scene, PoseCondition.parse("MM")).mean(axis=0))
    explicit = compute_normalization(scene, TRAIN, PoseCondition.parse("TT"))
    assert explicit.reference_condition == "TT" and explicit.reference_frames == 24


def test_poses_and_points_transform_consistently_and_undo_exactly(scene: Scene) -> None:
    rotation = Rotation.from_euler("zyx", [30, -10, 5], degrees=True).as_matrix()
    normalization = Normalization.from_arrays(centre_m=[1.0, -2.0, 3.0], scale=0.05, rotation=rotation)
    world_from_cam = np.stack([f.poses[next(iter(f.poses))].matrix for f in scene.frames()])
    export_from_cam = normalization.pose_to_export(world_from_cam)
    # Rigid (orthonormal rotation), camera centres moved like points, camera axes rotated.
    np.testing.assert_allclose(
        np.einsum("nji,njk->nik", export_from_cam[:, :3, :3], export_from_cam[:, :3, :3]),
        np.broadcast_to(np.eye(3), (len(world_from_cam), 3, 3)),
        atol=1e-12,
    )
    np.testing.assert_allclose(export_from_cam[:, :3, 3], normalization.points_to_export(world_from_cam[:, :3, 3]))
    np.testing.assert_allclose(normalization.pose_from_export(export_from_cam), world_from_cam, atol=1e-12)
    similarity = normalization.export_from_world
    homogeneous = np.c_[world_from_cam[:, :3, 3], np.ones(len(world_from_cam))]
    np.testing.assert_allclose((homogeneous @ similarity.T)[:, :3], export_from_cam[:, :3, 3], atol=1e-12)


def test_record_round_trip_and_loading(tmp_path: Path, scene: Scene) -> None:
    normalization = compute_normalization(scene, TRAIN)
    assert Normalization.from_dict(normalization.as_dict()) == normalization
    (tmp_path / "manifest.json").write_text(json.dumps({"normalization": normalization.as_dict()}))
    assert load_normalization(tmp_path) == normalization
    assert load_normalization(tmp_path / "manifest.json") == normalization
    with pytest.raises(FileNotFoundError, match="normalization file not found"):
        load_normalization(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text(json.dumps({"normalization": {"scale": 2.0}}))
    with pytest.raises(ValueError, match=r"bad\.json: not a normalization record"):
        load_normalization(tmp_path / "bad.json")


def test_invalid_normalizations(scene: Scene) -> None:
    with pytest.raises(ValueError, match="scale must be a positive"):
        Normalization(scale=0.0)
    with pytest.raises(ValueError, match="not orthonormal"):
        Normalization(rotation=((2.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))
    with pytest.raises(ValueError, match="no frame of orbit_outward_low has TT poses"):
        compute_normalization(without(scene, pose_source="true"), ["orbit_outward_low"], PoseCondition.parse("TT"))
