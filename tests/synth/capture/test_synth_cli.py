"""`pivot synth`: a capture from the command line, overrides, and what bad input does (exit 2, nothing written)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pivot_testbed.cli.main import app
from pivot_testbed.synth.capture import write_capture
from pivot_testbed.synth.ground_truth import read_ground_truth
from pivot_testbed.synth.presets import SynthConfig, get_preset

runner = CliRunner()
SMALL = ["--preset", "tiny", "--width", "64", "--workers", "1"]


def _entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_synth_writes_a_capture_with_overrides(tmp_path: Path) -> None:
    out = tmp_path / "capture"
    args = ["synth", str(out), *SMALL, "--seed", "3", "--gps-sigma-m", "0.5", "--yaw-sigma-deg", "1"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "60 frames" in result.output
    truth = read_ground_truth(out)
    assert truth.seed == 3 and truth.preset == "tiny"
    assert truth.noise.gps_horizontal_sigma_m == 0.5 and truth.noise.yaw_bias_sigma_deg == 1.0
    metadata = json.loads((out / "trajectories_metadata.json").read_text())
    assert {tuple(entry["res"]) for entry in metadata.values()} == {(64, 36)}
    assert _entries(tmp_path) == ["capture"]


def test_no_noise_writes_the_truth(tmp_path: Path) -> None:
    result = runner.invoke(app, ["synth", str(tmp_path / "c"), *SMALL, "--no-noise"])
    assert result.exit_code == 0, result.output
    frame = read_ground_truth(tmp_path / "c").frames[0]
    assert frame.measured["position_error_enu_m"] == [0.0, 0.0, 0.0]
    assert frame.measured["gimbal_yaw_deg"] == pytest.approx(frame.gimbal_yaw_deg)


def test_existing_output_needs_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "capture"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    result = runner.invoke(app, ["synth", str(out), *SMALL])
    assert result.exit_code == 2
    assert "exists and is not empty" in result.output and "--overwrite" in result.output
    assert _entries(out) == ["keep.txt"] and _entries(tmp_path) == ["capture"]
    # --overwrite replaces an earlier capture only, never a folder of other files (issue 21).
    result = runner.invoke(app, ["synth", str(out), *SMALL, "--overwrite"])
    assert result.exit_code == 2 and "not an earlier `pivot synth` output" in result.output
    assert _entries(out) == ["keep.txt"] and _entries(tmp_path) == ["capture"]
    (out / "ground_truth.json").write_text("{}")  # the marker of an earlier capture, beside a stray file
    result = runner.invoke(app, ["synth", str(out), *SMALL, "--overwrite"])
    assert result.exit_code == 0, result.output
    assert "keep.txt" not in _entries(out) and "ground_truth.json" in _entries(out)
    assert _entries(tmp_path) == ["capture"]


def test_an_empty_output_folder_is_used(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    result = runner.invoke(app, ["synth", str(tmp_path / "empty"), *SMALL])
    assert result.exit_code == 0, result.output
    assert "ground_truth.json" in _entries(tmp_path / "empty")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--preset", "huge"], "huge"),
        (["--gps-sigma-m", "-1"], "gps_horizontal_sigma_m must be a finite number >= 0"),
        (["--yaw-sigma-deg", "-0.5"], "yaw_bias_sigma_deg"),
        (["--width", "65"], "width must be an even number"),
        (["--size-m", "5"], "size_m must be between"),
        (["--fps", "0"], "video_fps must be a positive number"),
        (["--fps", "5"], "too fast"),
        (["--jpeg-quality", "0"], "jpeg_quality"),
    ],
)
def test_nonsense_is_refused_and_nothing_is_written(tmp_path: Path, args: list[str], message: str) -> None:
    result = runner.invoke(app, ["synth", str(tmp_path / "capture"), "--preset", "tiny", *args])
    assert result.exit_code == 2, result.output
    assert message in " ".join(result.output.split())
    assert _entries(tmp_path) == []


@pytest.mark.parametrize("workers", [1, 2])
def test_a_capture_cut_off_leaves_nothing(tmp_path: Path, workers: int) -> None:
    def interrupt(trajectory: str, done: int, total: int) -> None:
        if done == 20:
            raise KeyboardInterrupt

    config = SynthConfig(replace(get_preset("tiny"), width=64), workers=workers)
    with pytest.raises(KeyboardInterrupt):
        write_capture(config, tmp_path / "capture", progress=interrupt)
    assert _entries(tmp_path) == []
