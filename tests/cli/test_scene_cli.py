"""`pivot schema`, `info`, `distance`, `--version`, and how user errors are reported."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pivot_testbed import __version__
from pivot_testbed.cli.main import app
from pivot_testbed.distance import scene_distances
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene, scene_json_schema

runner = CliRunner()


@pytest.fixture()
def scene_dir(tmp_path: Path) -> Path:
    save_scene(example_scene(frames_per_trajectory=6), tmp_path / "scene")
    return tmp_path / "scene"


def test_version() -> None:
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.stdout.strip() == f"pivot-testbed {__version__}"


def test_every_command_has_help() -> None:
    for command in ("schema", "info", "distance", "demo"):
        result = runner.invoke(app, [command, "--help"])
        assert result.exit_code == 0, command
        assert "Usage" in result.stdout


def test_schema_prints_the_json_schema() -> None:
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    assert json.loads(result.stdout) == scene_json_schema()


def test_info_json(scene_dir: Path) -> None:
    result = runner.invoke(app, ["info", str(scene_dir), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["frames"] == 24 and summary["registered"] == 21
    by_name = {t["name"]: t for t in summary["trajectories"]}
    assert by_name["orbit_outward_low"]["registration_rate"] == pytest.approx(4 / 6)
    assert summary["pose_sources"] == ["measured", "optimized", "true"]


def test_info_table(scene_dir: Path) -> None:
    result = runner.invoke(app, ["info", str(scene_dir)], env={"COLUMNS": "200"})
    assert result.exit_code == 0
    assert "orbit_inward_mid" in result.stdout and "registered 21/24" in result.stdout


def test_distance_json_equals_the_library(scene_dir: Path) -> None:
    result = runner.invoke(app, ["distance", str(scene_dir), "--source", "measured", "--k", "2", "--json"])
    assert result.exit_code == 0, result.output
    document = json.loads(result.stdout)
    expected = scene_distances(example_scene(frames_per_trajectory=6), source="measured", k=2)  # type: ignore[arg-type]
    assert document["params"] == expected.params.as_dict()
    assert document["matrices"]["tr"] == expected.matrices["tr"].tolist()  # type: ignore[index]


def test_distance_table_prints_its_parameters(scene_dir: Path) -> None:
    result = runner.invoke(app, ["distance", str(scene_dir), "--variant", "t"], env={"COLUMNS": "250"})
    assert result.exit_code == 0
    assert "d_t, optimized poses, k=1, s_t=" in result.stdout and "s_r=180 deg" in result.stdout


def test_user_errors_are_one_line_and_exit_2(tmp_path: Path, scene_dir: Path) -> None:
    missing = runner.invoke(app, ["info", str(tmp_path / "nowhere")])
    assert missing.exit_code == 2
    assert "error:" in missing.output and "file not found" in missing.output
    assert "Traceback" not in missing.output
    too_many = runner.invoke(app, ["distance", str(scene_dir), "--k", "99"])
    assert too_many.exit_code == 2 and "no trajectory has at least k = 99" in too_many.output


def test_console_script_runs() -> None:
    done = subprocess.run(
        [sys.executable, "-c", "from pivot_testbed.cli.main import main; main()", "--version"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0 and done.stdout.strip() == f"pivot-testbed {__version__}"
