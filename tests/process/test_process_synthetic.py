"""`pivot process` on the tiny synthetic capture: videos sampled, every frame registered, accuracy vs truth."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pivot_testbed.cli.main import app
from pivot_testbed.process.pipeline import process_capture
from pivot_testbed.scene.enums import CaptureMode, IntrinsicsSource, PoseSource
from pivot_testbed.scene.io import load_scene, save_scene
from pivot_testbed.synth.ground_truth import GroundTruth
from pivot_testbed.synth.truth_in_scene import attach_ground_truth


@pytest.mark.slow
def test_tiny_capture_processes_and_registers(tiny_scene: Path, tiny_dir: Path, tiny_truth: GroundTruth) -> None:
    scene = load_scene(tiny_scene)
    assert [t.name for t in scene.trajectories] == [t.name for t in tiny_truth.trajectories]
    assert sum(len(t.frames) for t in scene.trajectories) == len(tiny_truth.frames)  # every video frame moved enough
    assert scene.stats is not None and scene.stats.registration_rate >= 0.95
    for trajectory in scene.trajectories:
        assert {IntrinsicsSource.CALIBRATED, IntrinsicsSource.OPTIMIZED, IntrinsicsSource.TRUE} <= set(
            trajectory.intrinsics
        )
        frame = trajectory.frames[1]
        assert {PoseSource.MEASURED, PoseSource.TRUE} <= set(frame.poses)
        if trajectory.metadata.capture_mode is CaptureMode.VIDEO_FRAMES:
            assert frame.image.endswith(".png") and frame.source_time_s is not None
            assert frame.source_file is not None and frame.source_file.endswith(".MP4")

    result = CliRunner().invoke(app, ["info", str(tiny_scene), "--json", "--ground-truth", str(tiny_dir)])
    assert result.exit_code == 0, result.output
    accuracy = json.loads(result.stdout)["accuracy"]
    calibrations = {(t["calibration_source"], t["calibration_file"]) for t in json.loads(result.stdout)["trajectories"]}
    assert calibrations == {
        ("file", "video_camera_16_9_calibration.json"),
        ("file", "video_camera_16_9_WFOV_calibration.json"),
        ("file", "images_camera_16_9_calibration.json"),
    }
    measured, optimized = accuracy["measured"], accuracy["optimized"]
    # GPS noise of the model (1.5 m horizontal, 2.5 m vertical) shows in the measured poses...
    assert 1.0 < measured["translation_median_m"] < 6.0
    # ...and the reconstruction's shape is far better than the GPS; its placement follows the priors
    assert optimized["after_sim3"]["translation_median_m"] < 0.2
    assert optimized["after_sim3"]["rotation_median_deg"] < 0.5
    assert optimized["translation_median_m"] < measured["translation_median_m"]


@pytest.mark.slow
def test_tiny_capture_is_geo_registered_and_timed(tiny_scene: Path) -> None:
    """The model was placed by the drift-aware, attitude-aware similarity, and the log says where time went."""
    scene = load_scene(tiny_scene)
    record = scene.provenance["sfm"]["georegistration"]
    registered = sum(f.registered for f in scene.frames())
    assert record["position_frames"] == registered and record["attitude_frames"] >= 0.9 * registered
    assert record["rotation_sigma_deg"] < 1.0 and 0.9 < record["scale"] < 1.1
    assert scene.provenance["process"]["georegistration"]["gps_correlation_time_s"] == 30.0
    log = (tiny_scene / "process.log").read_text()
    assert "timings: frames" in log and "sfm.georegistration" in log and "outside COLMAP" in log


@pytest.mark.slow
def test_processing_the_same_capture_again_gives_the_same_scene(
    tiny_scene: Path, tiny_dir: Path, tiny_truth: GroundTruth, tmp_path: Path
) -> None:
    """One thread each for COLMAP's extractor, matcher and mapper, seeded RANSAC and mapping: a second run
    of `pivot process` writes the same scene.json, byte for byte."""
    again = tmp_path / "again"
    report = process_capture(tiny_dir, again)
    assert report.scene is not None
    save_scene(attach_ground_truth(report.scene, tiny_truth), again)
    assert (again / "scene.json").read_bytes() == (tiny_scene / "scene.json").read_bytes()
