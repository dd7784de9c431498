"""Scene names: `--name`, else the capture's metadata (a synthetic capture's preset and seed), else the folder
the scene is written to, never the raw folder's name (most are called `raw` or `capture`)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pivot_testbed.cli.main import app
from pivot_testbed.process.pipeline import STATE_DIR, check_scene_name, default_scene_name, process_capture
from pivot_testbed.scene.io import load_scene


def test_a_synthetic_capture_is_named_by_its_preset_and_seed(tiny_dir: Path, tmp_path: Path) -> None:
    assert default_scene_name(tiny_dir, tmp_path / "scene") == "synth-tiny-seed0"


def test_a_capture_without_metadata_is_named_after_the_scene_folder(tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    raw.mkdir()
    assert default_scene_name(raw, tmp_path / "scenes" / "harbour") == "harbour"
    assert default_scene_name(raw, Path(".")) == Path.cwd().name  # the folder, not "."
    (raw / "ground_truth.json").write_text(json.dumps({"kind": "something else"}))
    assert default_scene_name(raw, tmp_path / "harbour") == "harbour"  # no generator: no name from it


@pytest.mark.parametrize("name", ["", "  ", ".", "..", "a/b", "a\\b"])
def test_a_name_that_is_not_one_folder_name_is_refused(name: str) -> None:
    with pytest.raises(ValueError, match=r"scene name .*: expected a non-empty name without / or \\"):
        check_scene_name(name)


def test_processing_without_a_name_uses_the_capture_s(tiny_scene: Path) -> None:
    assert load_scene(tiny_scene).name == "synth-tiny-seed0"


def test_a_new_name_on_a_processed_scene_renames_it_without_redoing_a_stage(
    tiny_dir: Path, tiny_scene: Path, tmp_path: Path
) -> None:
    scene_dir = tmp_path / "copy"
    shutil.copytree(tiny_scene, scene_dir)
    report = process_capture(tiny_dir, scene_dir, scene_name="harbour")
    assert report.ran == [] and report.scene is not None and report.scene.name == "harbour"
    assert load_scene(scene_dir).name == "harbour"
    assert json.loads((scene_dir / STATE_DIR / "write.json").read_text())["name"] == "harbour"  # a resume keeps it
    result = CliRunner().invoke(app, ["process", str(tiny_dir), str(scene_dir), "--name", "harbour-2"])
    assert result.exit_code == 0, result.output
    assert "resumed: stages already done: frames, measured, sfm, stats, write" in result.output
    assert load_scene(scene_dir).name == "harbour-2"
    refused = CliRunner().invoke(app, ["process", str(tiny_dir), str(scene_dir), "--name", "a/b"])
    assert refused.exit_code == 2 and "scene name 'a/b'" in refused.output
