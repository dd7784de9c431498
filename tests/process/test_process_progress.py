"""`pivot process` into a log (not a terminal): a plain line per stage and per step inside COLMAP."""

from __future__ import annotations

import shutil
from pathlib import Path

from typer.testing import CliRunner

from pivot_testbed.cli.main import app


def test_a_log_shows_each_stage_and_sfm_step_as_it_starts(tiny_dir: Path, tiny_scene: Path, tmp_path: Path) -> None:
    scene_dir = tmp_path / "copy"
    shutil.copytree(tiny_scene, scene_dir)
    result = CliRunner().invoke(app, ["process", str(tiny_dir), str(scene_dir), "--from", "sfm"])
    assert result.exit_code == 0, result.output
    started = [line.split(":")[0] for line in result.output.splitlines() if line.startswith("stage ")]
    assert started == [
        "stage sfm",
        "stage sfm (features)",
        "stage sfm (matching)",
        "stage sfm (mapping)",
        "stage sfm (georegistration)",
        "stage stats",
        "stage write",
        "stage write",  # 5/5: done
    ]
    assert "stage write: 5/5, " in result.output and "\x1b[" not in result.output  # lines, no live bars
