"""`--mapper hierarchical`: COLMAP's clusters, each mapped with the position priors, merged, then placed by the
same geo-registration (issue 22)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.pipeline import Stage, process_capture
from pivot_testbed.sfm.mapping import Mapper, MappingOptions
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
