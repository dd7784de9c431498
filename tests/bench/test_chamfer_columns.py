"""The two Chamfer distances a result row stores: D(whole evaluation trajectory -> training), PIVOT v1's, and
D(scored frames -> training), which differ when an evaluation budget scores only part of a trajectory."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pivot_testbed.bench.results import DISTANCE_COLUMNS
from pivot_testbed.bench.runner import distance_columns
from pivot_testbed.distance.chamfer import ChamferParams, PoseSet, Variant, nearest_mean_distances
from pivot_testbed.export import ExportCondition, ExportFormat, ExportOptions, Holdout, Roles, export_scene
from pivot_testbed.export.split import FrameSplit
from pivot_testbed.scene.conditions import PoseCondition, select_pose
from pivot_testbed.scene.enums import UnregisteredPolicy
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene

PARAMS = ChamferParams(scale_t_m=10.0)


def test_whole_trajectory_and_scored_frames_are_stored_apart(tmp_path: Path) -> None:
    scene = example_scene(frames_per_trajectory=12)
    rng = np.random.default_rng(0)
    for frame in scene.frames():
        intrinsics = next(iter(scene.trajectory(frame.trajectory_name).intrinsics.values()))
        (tmp_path / "scene" / frame.image).parent.mkdir(parents=True, exist_ok=True)
        pixels = rng.integers(0, 255, (intrinsics.height, intrinsics.width, 3), dtype=np.uint8)
        Image.fromarray(pixels).save(tmp_path / "scene" / frame.image)
    save_scene(scene, tmp_path / "scene")
    options = ExportOptions(
        format=ExportFormat.COLMAP,
        condition=ExportCondition.parse("OO", "optimized"),
        roles=Roles(
            train=["orbit_inward_low"],
            eval=["orbit_outward_low"],
            holdout=Holdout(fraction=0.25),
            max_unseen_frames=3,
        ),
    )
    export = export_scene(tmp_path / "scene", tmp_path / "export", options)
    rows = distance_columns(export, UnregisteredPolicy.DROP, PARAMS)
    assert {column for values in rows.values() for column in values} == set(DISTANCE_COLUMNS)
    assert {"chamfer_trajectory_tr", "chamfer_scored_tr"} <= set(DISTANCE_COLUMNS)

    train = PoseSet.from_poses(
        np.array([f.pose.world_from_cam for f in export.plan.exported if f.split is FrameSplit.TRAIN and f.pose])
    )
    unseen = [f for f in export.plan.frames if f.split is FrameSplit.UNSEEN]
    assert len(unseen) == 3
    flown = [select_pose(f, PoseCondition.parse("OO")) for f in scene.trajectory("orbit_outward_low").frames]
    usable = np.array([p.world_from_cam for p in flown if p is not None])
    assert len(usable) == 10  # two of its frames are unregistered: no optimized pose
    expected_whole = nearest_mean_distances(PoseSet.from_poses(usable), train, PARAMS)
    scored = PoseSet.from_poses(np.array([f.pose.world_from_cam for f in unseen if f.pose]))
    expected_scored = nearest_mean_distances(scored, train, PARAMS)
    row = rows[unseen[0].frame.id]
    for variant in Variant:
        assert row[f"chamfer_trajectory_{variant.value}"] == pytest.approx(float(expected_whole[variant].mean()))
        assert row[f"chamfer_scored_{variant.value}"] == pytest.approx(float(expected_scored[variant].mean()))
    assert row["chamfer_trajectory_tr"] != pytest.approx(row["chamfer_scored_tr"])

    seen = next(f for f in export.plan.frames if f.split is FrameSplit.SEEN)
    # the whole training trajectory includes the training frames themselves (each at distance 0)
    assert 0.0 < rows[seen.frame.id]["chamfer_trajectory_tr"] < rows[seen.frame.id]["chamfer_scored_tr"]
