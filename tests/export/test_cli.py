"""`pivot export`: what it writes and prints, and one-line errors for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from typer.testing import CliRunner

from pivot_testbed.cli.errors import user_errors
from pivot_testbed.cli.export_command import export
from pivot_testbed.export import NERFSTUDIO_FLAGS

runner = CliRunner()
app = typer.Typer(pretty_exceptions_enable=False)
app.callback()(lambda: None)
app.command("export")(user_errors(export))


def _run(*args: str) -> tuple[int, str]:
    result = runner.invoke(app, ["export", *args], env={"COLUMNS": "200"})
    return result.exit_code, result.output


def test_export_prints_roles_counts_normalization_and_flags(tmp_path: Path, scene_dir: Path) -> None:
    code, output = _run(str(scene_dir), str(tmp_path / "out"), "--poses", "OM", "--intrinsics", "calibrated")
    assert code == 0, output
    assert "train: orbit_inward_low, orbit_inward_mid, traversal_forward_low (default: inward orbits" in output
    assert "eval: orbit_outward_low (default: every other trajectory)" in output
    assert "orbit_outward_low" in output and "total" in output and "normalization (computed; reference OO" in output
    assert all(flag in output for flag in NERFSTUDIO_FLAGS)
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["condition"]["code"] == "OM/calibrated" and manifest["split"]["holdout"]["fraction"] == 0.1


def test_export_colmap_with_every_roles_and_reused_normalization(tmp_path: Path, scene_dir: Path) -> None:
    _run(str(scene_dir), str(tmp_path / "first"), "--poses", "MM", "--intrinsics", "optimized")
    code, output = _run(
        str(scene_dir),
        str(tmp_path / "out"),
        "--format",
        "colmap",
        "--poses",
        "OO",
        "--eval-poses",
        "MM",
        "--intrinsics",
        "true",
        "--train",
        "orbit_inward_low, orbit_inward_mid",
        "--eval",
        "orbit_outward_low",
        "--every",
        "4",
        "--max-frames",
        "6",
        "--unregistered",
        "fallback-measured",
        "--downscale",
        "2",
        "--normalization",
        str(tmp_path / "first"),
    )
    assert code == 0, output
    assert "unused: traversal_forward_low" in output and "normalization (given" in output
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["roles"]["train"] == ["orbit_inward_low", "orbit_inward_mid"]
    assert manifest["split"]["holdout"] == {"mode": "every", "every": 4} and manifest["split"]["max_frames"] == 6
    assert manifest["counts"]["orbit_inward_low"]["train"] == 4 and manifest["counts"]["orbit_inward_low"]["seen"] == 2
    assert manifest["counts"]["orbit_outward_low"]["fallback"] == 0  # eval poses MM need no fallback
    assert (tmp_path / "out" / "sparse" / "0" / "images.bin").is_file() and (tmp_path / "out" / "images_2").is_dir()
    first = json.loads((tmp_path / "first" / "manifest.json").read_text())
    assert manifest["normalization"]["export_from_world"] == first["normalization"]["export_from_world"]


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, scene_dir: Path) -> None:
    base = [str(scene_dir), str(tmp_path / "out"), "--intrinsics", "optimized"]
    cases = {
        "unknown trajectory 'nope'": [*base, "--poses", "OO", "--train", "nope"],
        "listed both to train and to evaluate": [
            *base,
            "--poses",
            "OO",
            "--train",
            "orbit_inward_low",
            "--eval",
            "orbit_inward_low",
        ],
        "--holdout and --every are alternatives": [*base, "--poses", "OO", "--holdout", "0.2", "--every", "4"],
        "translation then rotation": [*base, "--poses", "OX"],
        "no training frame": [
            *base,
            "--poses",
            "OO",
            "--train",
            "orbit_inward_mid",
            "--max-frames",
            "1",
            "--holdout",
            "0.9",
        ],
    }
    for expected, args in cases.items():
        code, output = _run(*args)
        assert code == 2, (expected, output)
        assert output.startswith("error:") and expected in output and output.count("\n") <= 2, output
    (tmp_path / "out").mkdir()
    code, output = _run(*base, "--poses", "OO")
    assert code == 2 and "output folder exists (pass --overwrite" in output


def test_pivot_registers_export() -> None:
    from pivot_testbed.cli.main import app as pivot

    result = runner.invoke(pivot, ["export", "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0 and "--mixed-models" in result.output and "--poses" in result.output
