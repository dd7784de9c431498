"""Absolute and relative altitudes are not mixed in one scene: an error naming the trajectories, or a stated
take-off height for all, on a real-format capture (the synthetic tiny capture with one video's SRT written as
older firmware does, relative altitude only)."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from pivot_testbed.geometry.geodesy import enu_from_geodetic
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.frames_stage import run_frames_stage
from pivot_testbed.process.measured import check_altitudes, measured_poses
from pivot_testbed.process.pipeline import process_capture
from pivot_testbed.process.raw_capture import read_raw_capture
from pivot_testbed.scene.model import GeodeticOrigin, RawReadings

RELATIVE_ONLY = "orbit_inward_high"
TAKEOFF_HEIGHT_M = 427.5


@pytest.fixture()
def mixed_capture(tiny_dir: Path, tmp_path: Path) -> Path:
    """The tiny capture (videos linked) whose `orbit_inward_high` SRT has no `abs_alt` (only `rel_alt`)."""
    raw = tmp_path / "raw"
    shutil.copytree(tiny_dir, raw, copy_function=os.link)
    [srt] = (raw / RELATIVE_ONLY).glob("*.SRT")
    text = srt.read_text(encoding="utf-8")
    stripped = re.sub(r" abs_alt: [-0-9.]+", "", text)
    assert stripped != text and "abs_alt" not in stripped
    srt.unlink()  # a hard link to the session's capture: replace, never write through it
    srt.write_text(stripped, encoding="utf-8")
    return raw


def test_a_capture_mixing_absolute_and_relative_altitudes_is_an_error_naming_them(
    mixed_capture: Path, tmp_path: Path
) -> None:
    with pytest.raises(ValueError) as caught:
        process_capture(mixed_capture, tmp_path / "scene")
    message = str(caught.value)
    assert message.startswith("altitudes cannot be mixed: orbit_inward_mid, traversal_forward_low, scattered_mid")
    assert f"have absolute altitudes, {RELATIVE_ONLY} only relative ones" in message
    assert "takeoff_height_m" in message
    assert not (tmp_path / "scene" / "images").exists()  # refused before any frame is written


def test_a_stated_takeoff_height_puts_every_trajectory_on_relative_altitude(
    mixed_capture: Path, tmp_path: Path
) -> None:
    config = ProcessConfig(takeoff_height_m=TAKEOFF_HEIGHT_M)
    scene, _ = run_frames_stage(read_raw_capture(mixed_capture), tmp_path / "scene", "mixed", config)
    first = scene.trajectories[0].frames[0].raw
    assert first is not None and first.relative_altitude_m is not None and first.absolute_altitude_m is not None
    assert scene.origin.height_m == pytest.approx(TAKEOFF_HEIGHT_M + first.relative_altitude_m)
    for trajectory in scene.trajectories:
        readings = [f.raw for f in trajectory.frames if f.raw is not None]
        poses = measured_poses(readings, [f.id for f in trajectory.frames], scene.origin, config.yaw_source, 1.5, 3.0,
                               config.takeoff_height_m)  # fmt: skip
        expected = enu_from_geodetic(
            np.array([r.latitude_deg for r in readings]),
            np.array([r.longitude_deg for r in readings]),
            np.array([TAKEOFF_HEIGHT_M + r.relative_altitude_m for r in readings]),
            scene.origin,
        )
        np.testing.assert_allclose([p.position_m for p in poses], expected, atol=1e-6)
    assert "takeoff_height_m" in config.as_dict() and "takeoff_height_m" not in ProcessConfig().as_dict()


def test_one_trajectory_with_both_kinds_and_a_takeoff_height_without_relative_altitude() -> None:
    absolute = RawReadings(latitude_deg=46.5, longitude_deg=6.5, absolute_altitude_m=450.0, relative_altitude_m=20.0)
    relative = RawReadings(latitude_deg=46.5, longitude_deg=6.5, relative_altitude_m=21.0)
    with pytest.raises(ValueError, match="trajectory orbit: 1 of its 3 frames have no absolute altitude"):
        check_altitudes([("orbit", [absolute, relative, absolute])], takeoff_height_m=None)
    check_altitudes([("a", [absolute]), ("b", [absolute])], takeoff_height_m=None)
    check_altitudes([("a", [relative]), ("b", [relative])], takeoff_height_m=None)  # one datum: take-off
    check_altitudes([("a", [absolute]), ("b", [relative])], takeoff_height_m=400.0)
    no_relative = RawReadings(latitude_deg=46.5, longitude_deg=6.5, absolute_altitude_m=450.0)
    with pytest.raises(
        ValueError, match=r"a/0: no relative altitude, which takeoff_height_m \(pivot process --takeoff-height-m\) adds"
    ):
        origin = GeodeticOrigin(latitude_deg=46.5, longitude_deg=6.5, height_m=400.0)
        measured_poses([no_relative], ["a/0"], origin, ProcessConfig().yaw_source, 1.5, 3.0, 400.0)


def test_the_command_refuses_the_mixed_capture_naming_its_option(mixed_capture: Path, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from pivot_testbed.cli.main import app

    result = CliRunner().invoke(app, ["process", str(mixed_capture), str(tmp_path / "scene")])
    assert result.exit_code == 2
    assert "altitudes cannot be mixed" in result.output and "--takeoff-height-m" in result.output
