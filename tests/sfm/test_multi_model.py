"""Every COLMAP model of at least `MIN_MODEL_FRAMES` images is kept and placed in the world by its own priors."""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.sfm_stage import place_models
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.io import load_scene
from pivot_testbed.sfm.mapping import MIN_MODEL_FRAMES, map_incremental

MAX_PAIR_ID = 2147483647
"""COLMAP's pair id: image_id1 * MAX_PAIR_ID + image_id2 (image_id1 < image_id2)."""


def _cut_between(database: Path, groups: list[set[str]]) -> int:
    """Delete every match and verified geometry between images of different trajectory groups; returns how many."""
    group_of = {trajectory: i for i, group in enumerate(groups) for trajectory in group}
    with sqlite3.connect(database) as connection:
        images = {
            image_id: group_of[name.split("/", 1)[0]]
            for image_id, name in connection.execute("SELECT image_id, name FROM images")
        }
        cut = [
            pair_id
            for (pair_id,) in connection.execute("SELECT pair_id FROM two_view_geometries")
            if images[pair_id // MAX_PAIR_ID] != images[pair_id % MAX_PAIR_ID]
        ]
        for table in ("matches", "two_view_geometries"):
            connection.executemany(f"DELETE FROM {table} WHERE pair_id = ?", [(p,) for p in cut])
    return len(cut)


@pytest.mark.slow
def test_disconnected_trajectories_each_get_a_placed_model(tiny_scene: Path, tmp_path: Path, colmap: Any) -> None:
    """COLMAP cannot connect the orbits to the traversal and the photos (their matches are cut): the models of
    both parts are kept, each placed by its own GPS priors and attitudes, all in the one ENU world."""
    scene = load_scene(tiny_scene)
    shutil.copytree(tiny_scene / "images", tmp_path / "images")
    (tmp_path / "sfm").mkdir()
    shutil.copy(tiny_scene / "sfm" / "database.db", tmp_path / "sfm" / "database.db")
    orbits = {"orbit_inward_mid", "orbit_inward_high"}
    assert orbits < set(scene.trajectory_names)
    cut = _cut_between(tmp_path / "sfm" / "database.db", [orbits, set(scene.trajectory_names) - orbits])
    assert cut > 20

    mapping = map_incremental(tmp_path / "sfm" / "database.db", tmp_path / "images", tmp_path / "sfm" / "models")
    models, dropped = place_models(scene, mapping, ProcessConfig())

    assert len(models) >= 2
    assert all(mapping.registered_per_model[m.index] >= MIN_MODEL_FRAMES for m in models)
    assert all(
        mapping.registered_per_model[i] < MIN_MODEL_FRAMES or "not in the scene frame" in why
        for i, why in dropped.items()
    )
    trajectories_of = [{name.split("/", 1)[0] for name in m.result.world_from_cam} for m in models]
    assert not any(t & orbits and t - orbits for t in trajectories_of)  # no model spans the cut
    assert any(t <= orbits for t in trajectories_of) and any(not t & orbits for t in trajectories_of)
    truth = {f.image.removeprefix("images/"): f.poses[PoseSource.TRUE].matrix for f in scene.frames()}
    for model in models:
        assert model.georegistration is not None and "skipped" not in model.georegistration
        names = sorted(model.result.world_from_cam)
        placed = np.array([model.result.world_from_cam[n] for n in names])
        true = np.array([truth[n] for n in names])
        offsets = np.linalg.norm(placed[:, :3, 3] - true[:, :3, 3], axis=1)
        # placed by about a dozen GPS fixes of 1.5 m / 2.5 m sigma: within a few metres of the truth, not the
        # tens of metres an unplaced COLMAP frame would be
        assert float(np.median(offsets)) < 3.0, (model.index, offsets)
