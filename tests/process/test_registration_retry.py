"""The retry policy: a trajectory under its registration share makes SfM run once more, denser."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path, PurePosixPath

from pivot_testbed.process.config import DEFAULT_MAX_NUM_FEATURES, ProcessConfig
from pivot_testbed.process.frames_stage import IMAGES_DIR
from pivot_testbed.process.pipeline import process_capture
from pivot_testbed.process.sfm_stage import RETRY_DIR, SFM_DIR, weak_trajectories
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.io import load_scene
from pivot_testbed.sfm.matching import MatchingOptions


def test_the_retry_matches_denser_with_at_least_the_default_features() -> None:
    config = ProcessConfig(max_num_features=256, matching_options=MatchingOptions(8, 0, 30.0))
    denser = config.retry_config()
    assert denser.max_num_features == DEFAULT_MAX_NUM_FEATURES  # twice 256 is less than the default
    assert denser.matching_options == MatchingOptions(16, MatchingOptions().spatial_neighbors, 60.0)
    assert replace(denser, max_num_features=256, matching_options=config.matching_options) == config
    assert ProcessConfig(max_num_features=10_000).retry_config().max_num_features == 20_000
    assert ProcessConfig(matching_options=MatchingOptions(spatial_neighbors=20)).retry_config().matching_options == (
        MatchingOptions(16, 60, 120.0)
    )


def test_the_retry_leaves_the_fingerprint_of_earlier_scenes() -> None:
    assert "retry_registration" not in ProcessConfig().as_dict()
    assert ProcessConfig(retry_registration=False).as_dict()["retry_registration"] is False


def test_weak_trajectories_are_those_under_the_share(tiny_scene: Path) -> None:
    scene = load_scene(tiny_scene)
    names = {
        PurePosixPath(f.image).relative_to(IMAGES_DIR).as_posix(): t.name for t in scene.trajectories for f in t.frames
    }
    mid = sorted(n for n, t in names.items() if t == "orbit_inward_mid")
    everything = set(names)
    assert weak_trajectories(scene, everything, 0.8) == []
    registered = everything - set(mid[:3])  # 15 of 18: 83%
    assert weak_trajectories(scene, registered, 0.8) == []
    assert weak_trajectories(scene, registered, 0.9) == ["orbit_inward_mid"]
    assert weak_trajectories(scene, set(), 0.8) == [t.name for t in scene.trajectories]


def test_a_starved_feature_budget_is_retried_and_every_frame_registers(tiny_dir: Path, tmp_path: Path) -> None:
    """256 SIFT features per 320x180 image register 34 of the tiny capture's 60 frames (three of its four
    trajectories under 80%); the retry, at the default budget and denser matching, registers all 60."""
    scene_dir = tmp_path / "scene"
    report = process_capture(tiny_dir, scene_dir, ProcessConfig(max_num_features=256))
    scene = load_scene(scene_dir)
    retry = scene.provenance["sfm"]["retry"]
    assert retry["trajectories"] == ["orbit_inward_mid", "orbit_inward_high", "scattered_mid"]
    assert retry["registered_before"] < 45 and retry["registered_after"] == 60 and retry["kept"]
    assert retry["max_num_features"] == DEFAULT_MAX_NUM_FEATURES
    assert all(f.registered and PoseSource.OPTIMIZED in f.poses for f in scene.frames())
    assert scene.sfm_model is not None and scene.sfm_model.startswith(f"{SFM_DIR}/{RETRY_DIR}/models/")
    assert not any("registered, under" in w for w in report.warnings)
    assert {"sfm.retry.features", "sfm.retry.matching", "sfm.retry.mapping"} <= set(report.seconds)
