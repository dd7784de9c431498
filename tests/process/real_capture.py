"""A raw capture folder built from the real Brighton Beach photos (640x360 copies, metadata kept)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from PIL import Image

TRAJECTORY = "nadir_grid"
WIDTH, HEIGHT = 640, 360


def brighton_capture(fixtures_dir: Path, root: Path, count: int = 18) -> Path:
    """The first `count` photos (shipped at 640x360 with their EXIF and DJI XMP), a v1 catalogue and a calibration."""
    folder = root / TRAJECTORY
    folder.mkdir(parents=True)
    photos = sorted((fixtures_dir / "real" / "dji_photos_brighton_beach").glob("*.JPG"))[:count]
    for photo in photos:
        with Image.open(photo) as image:
            assert image.size == (WIDTH, HEIGHT), photo
        shutil.copy(photo, folder / photo.name)
    entry = {
        "mandatory_level": "core",
        "motion_type": "bev_traverse",
        "altitude_band": "mid",
        "path_closed": False,
        "camera_direction": "nadir",
        "lens_type": "standard_fov",
        "res": [WIDTH, HEIGHT],
        "aspect_ratio": "16:9",
        "capture_mode": "photos",
        "capture_device": "dji_phantom_3",
    }
    (root / "trajectories_metadata.json").write_text(json.dumps({TRAJECTORY: entry}))
    # FC300S: 94 deg diagonal field of view on 4:3 (20 mm equivalent); the 16:9 frame is a crop of it.
    calibration = {"camera_type": "OPENCV", "w": WIDTH, "h": HEIGHT, "fx": 470.0, "fy": 470.0, "cx": 319.5,
                   "cy": 179.5, "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, "k3": 0.0, "RMS": 1.0}  # fmt: skip
    (root / "images_camera_16_9_calibration.json").write_text(json.dumps(calibration))
    return root
