"""Evaluation at reference cameras: poses aligned onto the training poses by the training frames alone."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from pivot_testbed.export import ExportCondition, ExportFormat, ExportOptions, Holdout, Roles, export_scene
from pivot_testbed.export.condition import PoseFit
from pivot_testbed.export.split import plan_split
from pivot_testbed.geometry.alignment import umeyama
from pivot_testbed.geometry.camera_alignment import align_centres
from pivot_testbed.scene.conditions import PoseCondition
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.model import Pose, Scene

TRAIN = ("orbit_inward_low", "orbit_inward_mid")
ROLES = Roles(train=TRAIN, eval=("orbit_outward_low",), holdout=Holdout(fraction=0.25), seed=0)


def _reference_condition() -> ExportCondition:
    """MM training, evaluated at the true cameras (TT poses, true intrinsics) aligned onto the MM frame."""
    return ExportCondition(
        poses=PoseCondition.parse("MM"),
        intrinsics=IntrinsicsSource.OPTIMIZED,
        eval_poses=PoseCondition.parse("TT"),
        eval_intrinsics=IntrinsicsSource.TRUE,
        eval_aligned=True,
    )


def _shifted_measured(scene: Scene) -> Scene:
    """The scene with every measured pose moved by one similarity (a GPS datum offset, a scale, a yaw) plus noise:
    what the alignment must take out, and only from the training frames."""
    out = scene.model_copy(deep=True)
    rng = np.random.default_rng(3)
    yaw = np.deg2rad(4.0)
    rotation = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    for frame in out.frames():
        true = frame.poses[PoseSource.TRUE].matrix
        moved = np.eye(4)
        moved[:3, :3] = rotation @ true[:3, :3]
        moved[:3, 3] = 1.02 * rotation @ true[:3, 3] + np.array([3.0, -2.0, 1.5]) + rng.normal(0.0, 0.05, 3)
        frame.poses[PoseSource.MEASURED] = Pose.from_matrix(moved)
    return Scene.model_validate(out.model_dump())


def test_reference_cameras_land_where_the_training_poses_put_them(scene: Scene) -> None:
    scene = _shifted_measured(scene)
    plan = plan_split(scene, _reference_condition(), ROLES)
    assert plan.eval_alignment is not None
    train = [f for f in plan.frames if f.split.value == "train"]
    assert plan.eval_alignment.frames == len(train)
    similarity = plan.eval_alignment.train_from_eval
    assert similarity.scale == pytest.approx(1.02, abs=2e-3)
    assert plan.eval_alignment.rmse_m < 0.2
    evaluated = [f for f in plan.frames if f.split.is_eval]
    assert {f.split.value for f in evaluated} == {"seen", "unseen"}
    for planned in evaluated:
        assert planned.pose is not None
        expected = similarity.apply_poses(planned.frame.poses[PoseSource.TRUE].matrix)
        np.testing.assert_allclose(planned.pose.world_from_cam, expected, atol=1e-9)
        # the aligned true pose sits near the measured one (the noise apart), not where the true pose is
        measured = planned.frame.poses[PoseSource.MEASURED].position_m
        assert np.linalg.norm(planned.pose.world_from_cam[:3, 3] - measured) < 0.3
        assert plan.intrinsics_of(planned).source is IntrinsicsSource.TRUE
    assert all(plan.intrinsics_of(f).source is IntrinsicsSource.OPTIMIZED for f in train)


def test_the_alignment_is_fitted_on_training_frames_only(scene: Scene) -> None:
    scene = _shifted_measured(scene)
    before = plan_split(scene, _reference_condition(), ROLES)
    held = [f.frame.id for f in before.frames if f.split.is_eval]
    moved = scene.model_copy(deep=True)
    for frame in moved.frames():
        if frame.id in held:  # an evaluation frame's true pose far off: it must not move the fit
            pose = frame.poses[PoseSource.TRUE].matrix.copy()
            pose[:3, 3] += 50.0
            frame.poses[PoseSource.TRUE] = Pose.from_matrix(pose)
    after = plan_split(moved, _reference_condition(), ROLES)
    assert before.eval_alignment is not None and after.eval_alignment is not None
    np.testing.assert_allclose(
        after.eval_alignment.train_from_eval.matrix, before.eval_alignment.train_from_eval.matrix
    )


def test_centre_alignment_is_its_own_inverse_unlike_umeyama() -> None:
    """Fitting A onto B and B onto A compose to the identity (the oracle's placement undoes the evaluation
    alignment); Umeyama's least-squares scale shrinks both ways when the points are noisy."""
    rng = np.random.default_rng(0)
    a = rng.normal(0.0, 10.0, (40, 3))
    b = 1.3 * a + rng.normal(0.0, 2.0, a.shape) + 5.0
    forward, backward = align_centres(a, b), align_centres(b, a)
    np.testing.assert_allclose(backward.matrix @ forward.matrix, np.eye(4), atol=1e-9)
    ls_forward, ls_backward = umeyama(a, b, with_scale=True), umeyama(b, a, with_scale=True)
    assert ls_forward.scale * ls_backward.scale < 0.99


def test_the_export_records_the_alignment_and_the_evaluation_intrinsics(
    scene: Scene, make_scene_dir: Callable[..., Path], tmp_path: Path
) -> None:
    scene_dir = make_scene_dir(_shifted_measured(scene))
    options = ExportOptions(format=ExportFormat.COLMAP, condition=_reference_condition(), roles=ROLES)
    result = export_scene(scene_dir, tmp_path / "export", options)
    manifest = json.loads((result.out / "manifest.json").read_text())
    assert manifest["condition"]["code"] == "MM+eval:TT@aligned/optimized+eval:true"
    assert manifest["eval_alignment"]["frames"] > 0 and manifest["pose_refit"] is None
    assert set(manifest["eval_intrinsics"]) == {*TRAIN, "orbit_outward_low"}
    cameras = json.loads((result.out / "eval_cameras.json").read_text())["cameras"]
    assert cameras and {c["intrinsics"]["source"] for c in cameras} == {"true"}


def test_alignment_without_evaluation_poses_and_refit_without_a_model_are_refused(
    scene: Scene, make_scene_dir: Callable[..., Path], tmp_path: Path
) -> None:
    with pytest.raises(ValueError, match="eval_aligned needs eval_poses"):
        ExportCondition(poses=PoseCondition.parse("MM"), intrinsics=IntrinsicsSource.OPTIMIZED, eval_aligned=True)
    matched = ExportCondition(
        poses=PoseCondition.parse("OO"), intrinsics=IntrinsicsSource.CALIBRATED, pose_fit=PoseFit.MATCHED
    )
    assert matched.refits_poses and matched.code == "OO+refit/calibrated"
    options = ExportOptions(format=ExportFormat.COLMAP, condition=matched, roles=ROLES)
    with pytest.raises(ValueError, match=r"need its COLMAP model \(none recorded\).*pose_fit = \"reused\""):
        export_scene(make_scene_dir(scene), tmp_path / "export", options)
    assert not (tmp_path / "export").exists()
