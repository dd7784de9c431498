"""`pivot process` end to end on real DJI photos: registration, errors, resuming after a kill."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pivot_testbed.cli.main import app
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.pipeline import STATE_DIR, Stage, process_capture
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.io import load_scene

from .real_capture import TRAJECTORY, brighton_capture

CONFIG = ProcessConfig(max_image_size=640)


def _wait_for_stage(scene_dir: Path, stage: str, process: subprocess.Popen[bytes], timeout_s: float = 120) -> None:
    state = scene_dir / STATE_DIR / "state.json"
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if state.is_file() and stage in json.loads(state.read_text())["completed"]:
            return
        if process.poll() is not None:
            pytest.fail(f"pivot process ended early with status {process.returncode}")
        time.sleep(0.05)
    pytest.fail(f"stage {stage} did not finish in {timeout_s} s")


@pytest.mark.slow
@pytest.mark.usefixtures("colmap")
def test_real_photos_process_resume_after_kill(tmp_path: Path, fixtures_dir: Path) -> None:
    raw = brighton_capture(fixtures_dir, tmp_path / "raw")
    scene_dir = tmp_path / "scene"
    # A real kill: the command line is stopped with SIGKILL once the measured stage is done (SfM running).
    command = [sys.executable, "-c", "from pivot_testbed.cli.main import main; main()", "process", str(raw),
               str(scene_dir), "--max-image-size", "640"]  # fmt: skip
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for_stage(scene_dir, Stage.MEASURED.value, child)
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
    assert not (scene_dir / "scene.json").exists()
    image_times = {p: p.stat().st_mtime_ns for p in (scene_dir / "images").rglob("*.JPG")}
    assert len(image_times) == 18

    report = process_capture(raw, scene_dir, CONFIG)
    assert report.skipped[:2] == [Stage.FRAMES, Stage.MEASURED]  # resumed, frames not redone
    assert {p: p.stat().st_mtime_ns for p in image_times} == image_times

    scene = load_scene(scene_dir)
    trajectory = scene.trajectory(TRAJECTORY)
    assert [f.registered for f in trajectory.frames] == [True] * 18
    assert trajectory.stats is not None and trajectory.stats.registration_rate == 1.0
    errors = trajectory.stats.translation_error_m
    assert errors is not None and errors.median < 3.0  # measured GPS vs optimized centres, metres
    assert IntrinsicsSource.OPTIMIZED in trajectory.intrinsics
    assert scene.stats is not None and scene.stats.sparse_points and scene.stats.sparse_points > 500
    assert scene.stats.aabb_diagonal_m is not None and 60.0 < scene.stats.aabb_diagonal_m < 200.0
    assert {(d.variant, d.pose_source) for d in scene.distances} == {
        (v, s) for v in ("t", "r", "tr") for s in (PoseSource.OPTIMIZED, PoseSource.MEASURED)
    }
    # photos are kept byte for byte, never recompressed
    first = trajectory.frames[0]
    assert (scene_dir / first.image).read_bytes() == (raw / TRAJECTORY / Path(first.image).name).read_bytes()
    assert first.source_file == f"{TRAJECTORY}/DJI_0018.JPG"
    centre = first.poses[PoseSource.MEASURED].position_m
    assert np.allclose(centre, 0.0, atol=1e-6)  # the origin is the first frame of the first trajectory

    again = process_capture(raw, scene_dir, CONFIG)
    assert again.ran == [] and load_scene(scene_dir) == scene
    redo = process_capture(raw, scene_dir, CONFIG, from_stage=Stage.STATS)
    assert redo.ran == [Stage.STATS, Stage.WRITE]

    summary = json.loads(CliRunner().invoke(app, ["info", str(scene_dir), "--json"]).stdout)
    assert summary["registration_rate"] == 1.0 and summary["trajectories"][0]["registration_rate"] == 1.0
    log = (scene_dir / "process.log").read_text()
    assert "stage sfm: done" in log
