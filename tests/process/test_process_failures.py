"""When SfM cannot work, `pivot process` says so and keeps every stage already done."""

from __future__ import annotations

import json
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pivot_testbed.cli.main import app
from pivot_testbed.process.pipeline import STATE_DIR, Stage, process_capture
from pivot_testbed.synth.formats.dji_jpeg import PhotoTags, dji_photo_name, write_dji_jpeg

ENTRY = {"mandatory_level": "core", "motion_type": "scattered", "altitude_band": "low", "path_closed": False,
         "camera_direction": "multi_angle", "lens_type": "standard_fov", "res": [160, 120], "aspect_ratio": "4:3",
         "capture_mode": "photos"}  # fmt: skip
CALIBRATION = {"camera_type": "OPENCV", "w": 160, "h": 120, "fx": 120.0, "fy": 120.0, "cx": 79.5, "cy": 59.5,
               "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, "k3": 0.0, "RMS": 0.5}  # fmt: skip


def featureless_capture(root: Path) -> Path:
    """Six real DJI-format photos of a flat grey sky: valid metadata, nothing for SIFT to find."""
    folder = root / "scattered_low"
    folder.mkdir(parents=True)
    start = datetime(2026, 6, 1, 12, 0, 0)
    for index in range(6):
        tags = PhotoTags(
            latitude_deg=46.5 + index * 1e-5, longitude_deg=6.5, absolute_altitude_m=430.0,
            relative_altitude_m=30.0, gimbal_yaw_deg=10.0 * index, gimbal_pitch_deg=-30.0, gimbal_roll_deg=0.0,
            flight_yaw_deg=10.0 * index, flight_pitch_deg=0.0, flight_roll_deg=0.0,
            timestamp=start + timedelta(seconds=3 * index), focal_length_mm=6.7, focal_length_35mm_mm=24,
        )  # fmt: skip
        rgb = np.full((120, 160, 3), 128, dtype=np.uint8)
        write_dji_jpeg(folder / dji_photo_name(tags.timestamp, index + 1), rgb, tags)
    (root / "trajectories_metadata.json").write_text(json.dumps({"scattered_low": ENTRY}))
    (root / "images_camera_4_3_calibration.json").write_text(json.dumps(CALIBRATION))
    return root


@pytest.mark.usefixtures("colmap")
def test_colmap_registering_nothing_is_a_clear_error_and_keeps_earlier_stages(tmp_path: Path) -> None:
    raw = featureless_capture(tmp_path / "raw")
    scene_dir = tmp_path / "scene"
    with pytest.raises(ValueError, match="COLMAP registered no images"):
        process_capture(raw, scene_dir)
    state = json.loads((scene_dir / STATE_DIR / "state.json").read_text())
    assert state["completed"] == [Stage.FRAMES.value, Stage.MEASURED.value]
    assert (scene_dir / STATE_DIR / "measured.json").is_file()
    assert len(list((scene_dir / "images" / "scattered_low").iterdir())) == 6
    assert not (scene_dir / "scene.json").exists()
    result = CliRunner().invoke(app, ["process", str(raw), str(scene_dir)])
    assert result.exit_code == 2
    assert "error:" in result.output and "COLMAP registered no images" in result.output
    assert "Traceback" not in result.output


def test_unknown_device_names_the_known_ones(tmp_path: Path) -> None:
    raw = featureless_capture(tmp_path / "raw")
    (raw / "trajectories_metadata.json").write_text(
        json.dumps({"scattered_low": {**ENTRY, "capture_device": "gopro_hero_12"}})
    )
    with pytest.raises(
        ValueError,
        match=r"trajectory 'scattered_low': unknown capture_device 'gopro_hero_12'.*dji \(or dji_<aircraft>.*generic",
    ):
        process_capture(raw, tmp_path / "scene")
