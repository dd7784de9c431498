"""The sparse points follow the training cameras when those are not the optimized ones (`points_alignment`)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pycolmap
import pytest

from pivot_testbed.export import (
    ExportCondition,
    ExportFormat,
    ExportOptions,
    Holdout,
    Normalization,
    Roles,
    export_scene,
)
from pivot_testbed.export.points_alignment import points_alignment
from pivot_testbed.export.split import plan_split
from pivot_testbed.geometry.alignment import Similarity
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.model import Pose, Scene
from pivot_testbed.scene.points import read_points_ply
from tests.export.roundtrip import undo_points
from tests.export.scenes import POINTS

ROLES = Roles(train=("orbit_inward_low", "orbit_inward_mid"), eval=("orbit_outward_low",), holdout=Holdout(0.25))

YAW = np.deg2rad(3.0)
TRUE_FROM_OPTIMIZED = Similarity(
    rotation=np.array([[np.cos(YAW), -np.sin(YAW), 0.0], [np.sin(YAW), np.cos(YAW), 0.0], [0.0, 0.0, 1.0]]),
    translation=np.array([1.5, -0.8, 0.4]),
    scale=1.01,
)
"""An SfM placement error (a datum offset, a yaw, a scale) between the optimized poses and the truth."""


def _truth_off_the_optimized(scene: Scene) -> Scene:
    """The scene with every true pose the optimized one moved by `TRUE_FROM_OPTIMIZED`: the points the SfM
    triangulated with the optimized poses sit, for the true cameras, exactly where that similarity puts them."""
    out = scene.model_copy(deep=True)
    for frame in out.frames():
        optimized = frame.poses.get(PoseSource.OPTIMIZED)
        if optimized is not None:
            frame.poses[PoseSource.TRUE] = Pose.from_matrix(TRUE_FROM_OPTIMIZED.apply_poses(optimized.matrix))
    return Scene.model_validate(out.model_dump())


def _export_points(scene_dir: Path, out: Path, poses: str) -> tuple[np.ndarray, dict[str, object]]:
    """The exported points back in the scene's world (metres) and the manifest."""
    intrinsics = "true" if poses == "TT" else "optimized"
    condition = ExportCondition.parse(poses, intrinsics)
    export_scene(scene_dir, out, ExportOptions(format=ExportFormat.COLMAP, condition=condition, roles=ROLES))
    manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    model = pycolmap.Reconstruction(str(out / "sparse" / "0"))
    exported = np.array([model.points3D[i].xyz for i in sorted(model.points3D)])
    export_from_world = Normalization.from_dict(manifest["normalization"]).export_from_world[:3]
    return undo_points(export_from_world, exported), manifest


def test_true_cameras_get_the_points_where_they_see_them(
    scene: Scene, make_scene_dir: Callable[..., Path], tmp_path: Path
) -> None:
    scene_dir = make_scene_dir(_truth_off_the_optimized(scene))
    original = read_points_ply(scene_dir / POINTS).positions_m
    points_m, manifest = _export_points(scene_dir, tmp_path / "tt", "TT")
    np.testing.assert_allclose(points_m, TRUE_FROM_OPTIMIZED.apply_points(original), atol=1e-6)
    record = manifest["points_alignment"]
    assert isinstance(record, dict)
    registered = {f.id for f in scene.frames() if f.registered}
    train = [f["id"] for f in manifest["frames"] if f["split"] == "train"]  # type: ignore[attr-defined]
    assert 3 <= record["frames"] == len(registered.intersection(train)) < len(train)  # one is unregistered
    assert record["rmse_m"] < 1e-9
    assert record["scale"] == pytest.approx(1.01, abs=1e-9)
    np.testing.assert_allclose(record["translation_m"], TRUE_FROM_OPTIMIZED.translation, atol=1e-9)


@pytest.mark.parametrize("poses", ["OO", "OM"])
def test_optimized_translations_keep_the_points_as_they_are(
    scene: Scene, make_scene_dir: Callable[..., Path], tmp_path: Path, poses: str
) -> None:
    scene_dir = make_scene_dir(_truth_off_the_optimized(scene))
    condition = ExportCondition.parse(poses, "optimized")
    result = export_scene(
        scene_dir, tmp_path / "out", ExportOptions(format=ExportFormat.COLMAP, condition=condition, roles=ROLES)
    )
    assert result.manifest["points_alignment"] is None
    model = pycolmap.Reconstruction(str(tmp_path / "out" / "sparse" / "0"))
    exported = np.array([model.points3D[i].xyz for i in sorted(model.points3D)])
    original = read_points_ply(scene_dir / POINTS).positions_m
    # the very numbers of the export before points were moved: the normalization of the scene's points
    np.testing.assert_array_equal(exported, result.normalization.points_to_export(original))


def test_measured_cameras_get_the_fit_of_optimized_onto_measured(scene: Scene) -> None:
    """MM and MO: the points move by the similarity of the optimized training centres onto the measured ones
    (the noise of the measured centres stays in the fit's residual)."""
    plan = plan_split(scene, ExportCondition.parse("MM", "optimized"), ROLES)
    alignment = points_alignment(scene.name, plan, ExportCondition.parse("MM", "optimized"))
    mo = points_alignment(
        scene.name,
        plan_split(scene, ExportCondition.parse("MO", "optimized"), ROLES),
        ExportCondition.parse("MO", "optimized"),
    )
    assert alignment is not None and mo is not None
    train = [f for f in plan.frames if f.split.value == "train" and f.frame.registered]
    optimized = np.array([f.frame.poses[PoseSource.OPTIMIZED].position_m for f in train])
    measured = np.array([f.frame.poses[PoseSource.MEASURED].position_m for f in train])
    moved = alignment.condition_from_optimized.apply_points(optimized)
    rmse = float(np.sqrt(np.mean(np.sum((moved - measured) ** 2, axis=1))))
    assert alignment.rmse_m == pytest.approx(rmse, rel=1e-12) and alignment.frames == len(train)
    assert rmse < float(np.sqrt(np.mean(np.sum((optimized - measured) ** 2, axis=1))))
    np.testing.assert_allclose(mo.condition_from_optimized.matrix, alignment.condition_from_optimized.matrix)


def test_the_fit_ignores_the_evaluation_frames(scene: Scene) -> None:
    scene = _truth_off_the_optimized(scene)
    condition = ExportCondition.parse("TT", "true")
    before = points_alignment(scene.name, plan_split(scene, condition, ROLES), condition)
    held = {f.frame.id for f in plan_split(scene, condition, ROLES).frames if f.split.is_eval}
    moved = scene.model_copy(deep=True)
    for frame in moved.frames():
        if frame.id in held:  # an evaluation frame's true pose far off: it must not move the fit
            pose = frame.poses[PoseSource.TRUE].matrix.copy()
            pose[:3, 3] += 50.0
            frame.poses[PoseSource.TRUE] = Pose.from_matrix(pose)
    after = points_alignment(moved.name, plan_split(moved, condition, ROLES), condition)
    assert before is not None and after is not None
    np.testing.assert_allclose(after.condition_from_optimized.matrix, before.condition_from_optimized.matrix)


def test_too_few_optimized_training_frames_is_an_error_naming_the_scene(scene: Scene) -> None:
    condition = ExportCondition.parse("TT", "true")
    plan = plan_split(scene, condition, ROLES)
    registered = [f.frame.id for f in plan.frames if f.split.value == "train" and f.frame.registered]
    stripped = scene.model_copy(deep=True)
    for frame in stripped.frames():
        if frame.id in registered[2:]:
            del frame.poses[PoseSource.OPTIMIZED]
            frame.registered, frame.sfm_model = False, None
    stripped = Scene.model_validate(stripped.model_dump())
    with pytest.raises(ValueError, match=rf"scene '{scene.name}'.*TT training poses needs 3 .* got 2"):
        points_alignment(stripped.name, plan_split(stripped, condition, ROLES), condition)
