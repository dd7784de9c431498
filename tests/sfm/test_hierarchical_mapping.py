"""`--mapper hierarchical`: COLMAP's clusters, each mapped with the position priors, merged, then placed by the
same geo-registration (issue 22)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.pipeline import Stage, process_capture
from pivot_testbed.sfm.mapping import Mapper, MappingOptions, register_left_out
from pivot_testbed.synth.ground_truth import GroundTruth

from .placement import assert_placed_better_than_measured


def test_the_cluster_size_is_in_the_fingerprint_only_when_not_the_default() -> None:
    assert "cluster_images" not in MappingOptions().as_dict()
    assert MappingOptions(cluster_images=200).as_dict()["cluster_images"] == 200


def test_hierarchical_mapping_merges_clusters_of_the_tiny_capture(
    colmap: Any, tiny_dir: Path, tiny_scene: Path, tiny_truth: GroundTruth, tmp_path: Path
) -> None:
    scene_dir = Path(shutil.copytree(tiny_scene, tmp_path / "tiny"))
    config = ProcessConfig(mapper=Mapper.HIERARCHICAL, mapping=MappingOptions(cluster_images=25))  # 60 frames
    report = process_capture(tiny_dir, scene_dir, config)
    assert Stage.SFM in report.ran
    scene = report.scene
    assert scene is not None and scene.stats is not None
    assert scene.provenance["process"]["mapper"] == "hierarchical"
    assert scene.provenance["sfm"]["mapper"] == "hierarchical"
    assert scene.stats.registered >= 0.9 * scene.stats.frames
    assert_placed_better_than_measured(scene, tiny_truth)


def test_images_left_out_of_a_model_register_into_it_again(colmap: Any, tiny_scene: Path, tmp_path: Path) -> None:
    """`register_left_out` on the tiny scene's model with the last 6 frames of one trajectory taken out: they
    come back, each within 5% of the model's extent of where the full mapping put it."""
    models = tiny_scene / "sfm" / "models"
    model = colmap.Reconstruction(
        str(max(models.iterdir(), key=lambda d: colmap.Reconstruction(str(d)).num_reg_images()))
    )
    centres = {image.name: image.projection_center() for image in model.images.values() if image.has_pose}
    trajectory = sorted(centres)[0].split("/")[0]
    taken = sorted(name for name in centres if name.startswith(trajectory + "/"))[-6:]
    for image in list(model.images.values()):
        if image.name in taken:
            model.deregister_frame(image.frame_id)
    assert model.num_reg_images() == len(centres) - 6

    added = register_left_out(model, tiny_scene / "sfm" / "database.db", MappingOptions())

    assert added >= 6
    back = {image.name: image.projection_center() for image in model.images.values() if image.has_pose}
    extent = float(np.ptp(np.array(list(centres.values())), axis=0).max())
    for name in taken:
        assert name in back, f"{name} was not registered again"
        assert np.linalg.norm(back[name] - centres[name]) < 0.05 * extent, name
