"""The registration check: too few registered frames in a trajectory or scene warn; under --strict, an error."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pivot_testbed.cli.main import app
from pivot_testbed.process.pipeline import RegistrationError, Stage, process_capture
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.io import SCENE_FILE, load_scene

runner = CliRunner()


def _with_trajectory_dropped(tiny_scene: Path, tmp_path: Path, trajectory: str) -> Path:
    """A copy of the processed tiny scene whose sfm stage left `trajectory` unregistered (as COLMAP did to the
    seed-7 demo's bird's-eye orbit), and no scene.json yet."""
    scene_dir = tmp_path / "scene"
    shutil.copytree(tiny_scene, scene_dir, ignore=shutil.ignore_patterns("images", "database.db"))
    (scene_dir / SCENE_FILE).unlink()
    snapshot = scene_dir / ".pivot" / "sfm.json"
    document = json.loads(snapshot.read_text())
    for entry in document["trajectories"]:
        if entry["name"] == trajectory:
            for frame in entry["frames"]:
                frame["registered"] = False
                frame["poses"].pop(PoseSource.OPTIMIZED.value, None)
                frame.pop("sfm_model", None)
            entry["intrinsics"].pop("optimized", None)
    snapshot.write_text(json.dumps(document))
    return scene_dir


def test_strict_stops_before_the_scene_is_written_and_a_plain_run_warns(
    tiny_scene: Path, tiny_dir: Path, tmp_path: Path
) -> None:
    scene_dir = _with_trajectory_dropped(tiny_scene, tmp_path, "orbit_inward_high")
    with pytest.raises(RegistrationError) as caught:
        process_capture(tiny_dir, scene_dir, from_stage=Stage.STATS, strict=True)
    assert "trajectory orbit_inward_high: 0.0% of its frames registered, under 80%" in str(caught.value)
    assert not (scene_dir / SCENE_FILE).exists()

    report = process_capture(tiny_dir, scene_dir, strict=False)  # resumes: only the write stage is left
    assert report.ran == [Stage.WRITE]
    assert report.warnings == [
        "trajectory orbit_inward_high: 0.0% of its frames registered, under 80%",
        "scene: 76.7% of its frames registered, under 90%",  # 46 of the 60 frames
    ]
    scene = load_scene(scene_dir)
    assert scene.stats is not None and scene.stats.registration_health is not None
    health = scene.stats.registration_health
    assert health.trajectories_below == {"orbit_inward_high": 0.0} and not health.ok
    assert (health.min_trajectory_rate, health.min_scene_rate) == (0.8, 0.9)

    result = runner.invoke(app, ["process", str(tiny_dir), str(scene_dir), "--strict"])
    assert result.exit_code == 2
    assert "registration check failed" in result.output and "orbit_inward_high" in result.output
    info = runner.invoke(app, ["info", str(scene_dir)])
    assert info.exit_code == 0 and "registration check" in info.output and "orbit_inward_high 0%" in info.output


def test_a_fully_registered_scene_passes_the_check_and_records_its_models(tiny_scene: Path) -> None:
    scene = load_scene(tiny_scene)
    assert scene.stats is not None and scene.stats.registration_health is not None
    assert scene.stats.registration_health.ok and scene.stats.registration_health.problems() == []
    assert scene.sfm_model is not None and scene.sfm_models
    assert all(f.sfm_model in scene.sfm_models for f in scene.frames() if f.registered)
    assert all(f.errors is None or f.errors.tilt_deg is not None for f in scene.frames())
