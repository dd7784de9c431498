"""`--mapper hierarchical`: COLMAP's clusters, each mapped with the position priors, merged, then placed by the
same geo-registration (issue 22)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from pivot_testbed.geometry.errors import pose_errors
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.pipeline import Stage, process_capture
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.sfm.mapping import Mapper, MappingOptions
from pivot_testbed.synth.ground_truth import GroundTruth
from pivot_testbed.synth.truth_in_scene import true_poses_in_scene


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
    truth = true_poses_in_scene(scene, tiny_truth)
    frames = [f for f in scene.frames() if f.registered]
    true = np.array([truth[f.id] for f in frames])
    optimized = pose_errors(np.array([f.poses[PoseSource.OPTIMIZED].matrix for f in frames]), true)
    measured = pose_errors(np.array([f.poses[PoseSource.MEASURED].matrix for f in frames]), true)
    # the merged clusters are placed in the world, and better than the measurements they were placed by
    assert np.median(optimized.translation_m) < np.median(measured.translation_m)
    assert np.median(optimized.rotation_deg) < 0.5 * np.median(measured.rotation_deg)
