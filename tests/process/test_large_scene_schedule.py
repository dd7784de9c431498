"""The large-scene global bundle adjustment schedule (`MappingOptions.large_scene_images`, issue 22): applied by
the process stage from the database's image count, and recorded in the scene's provenance."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.pipeline import Stage, process_capture
from pivot_testbed.scene.io import load_scene
from pivot_testbed.sfm.mapping import LARGE_SCENE_SCHEDULE, Mapper, MappingOptions


def test_a_scene_at_most_the_threshold_maps_as_before(tiny_scene: Path) -> None:
    scene = load_scene(tiny_scene)
    assert "large_scene_schedule" not in scene.provenance["sfm"]  # 60 frames
    assert "large_scene_images" not in scene.provenance["process"]["mapping"]  # the default: old scenes resume


def test_a_scene_above_the_threshold_maps_with_the_schedule_and_says_so(
    colmap: Any, tiny_dir: Path, tiny_scene: Path, tmp_path: Path
) -> None:
    scene_dir = Path(shutil.copytree(tiny_scene, tmp_path / "tiny"))
    config = ProcessConfig(mapping=MappingOptions(large_scene_images=20))  # the tiny capture's 60 frames are "large"
    report = process_capture(tiny_dir, scene_dir, config)
    assert Stage.SFM in report.ran  # a threshold that is not the default is in the fingerprint
    scene = report.scene
    assert scene is not None and scene.stats is not None
    assert scene.provenance["process"]["mapping"]["large_scene_images"] == 20
    assert scene.provenance["sfm"]["large_scene_schedule"] == {
        "global_ba_ratio": max(config.mapping.global_ba_ratio, LARGE_SCENE_SCHEDULE["global_ba_ratio"]),
        "global_ba_function_tolerance": LARGE_SCENE_SCHEDULE["global_ba_function_tolerance"],
    }
    assert scene.stats.registered >= 0.95 * scene.stats.frames


def test_the_global_mapper_takes_no_schedule(colmap: Any, tiny_dir: Path, tiny_scene: Path, tmp_path: Path) -> None:
    scene_dir = Path(shutil.copytree(tiny_scene, tmp_path / "tiny"))
    config = ProcessConfig(mapper=Mapper.GLOBAL, mapping=MappingOptions(large_scene_images=20))
    scene = process_capture(tiny_dir, scene_dir, config).scene
    assert scene is not None
    assert "large_scene_schedule" not in scene.provenance["sfm"]  # it has no incremental schedule to lighten
