"""The frames stage checks every image's size against its trajectory's others and its calibration (issue 21).

A photo at another size than its trajectory's calibration used to pass the frames stage and fail inside
COLMAP ("COLMAP could not read 1 image(s)"); now `pivot process` stops at once, exit 2, naming the file and
both sizes, before any image is written. The real Brighton Beach photos are resized with their EXIF and
XMP kept, so the adapter reads them as before.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from PIL import Image
from typer.testing import CliRunner

from pivot_testbed.cli.main import app
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.frames_stage import run_frames_stage
from pivot_testbed.process.raw_capture import read_raw_capture

from ..process.real_capture import TRAJECTORY, brighton_capture

runner = CliRunner()


def _resize(photo: Path, size: tuple[int, int]) -> None:
    """Re-save the photo at `size`, its EXIF and XMP (position, attitude) kept byte for byte."""
    with Image.open(photo) as image:
        exif, xmp = image.info["exif"], image.info["xmp"]
        resized = image.resize(size)
    resized.save(photo, format="JPEG", exif=exif, xmp=xmp, quality=90)


def _rotate(photo: Path) -> None:
    with Image.open(photo) as image:
        exif, xmp = image.info["exif"], image.info["xmp"]
        turned = image.transpose(Image.Transpose.ROTATE_90)
    turned.save(photo, format="JPEG", exif=exif, xmp=xmp, quality=90)


CASES: dict[str, tuple[dict[str, tuple[int, int] | str], list[str]]] = {
    "one-photo-half-size": ({"DJI_0023.JPG": (320, 180)}, ["1 of its 18 image files", "DJI_0023.JPG is 320x180"]),
    "first-photo-half-size": ({"DJI_0018.JPG": (320, 180)}, ["1 of its 18", "DJI_0018.JPG is 320x180"]),
    "last-photo-double-size": ({"DJI_0035.JPG": (1280, 720)}, ["DJI_0035.JPG is 1280x720"]),
    "one-pixel-narrower": ({"DJI_0027.JPG": (639, 360)}, ["DJI_0027.JPG is 639x360"]),
    "one-pixel-shorter": ({"DJI_0027.JPG": (640, 359)}, ["DJI_0027.JPG is 640x359"]),
    "rotated-to-portrait": ({"DJI_0030.JPG": "rotate"}, ["DJI_0030.JPG is 360x640"]),
    "two-photos-two-sizes": (
        {"DJI_0020.JPG": (320, 180), "DJI_0031.JPG": (480, 270)},
        ["2 of its 18", "DJI_0020.JPG is 320x180", "DJI_0031.JPG is 480x270"],
    ),
    "all-photos-another-aspect-ratio": (  # all at half size would be rescaled (same aspect ratio): not an error
        {f"DJI_00{n}.JPG": (640, 480) for n in range(18, 36)},
        ["calibration is 640x360 but the images are 640x480, another aspect ratio"],
    ),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_image_of_another_size_is_named(name: str, fixtures_dir: Path, tmp_path: Path) -> None:
    changes, expected = CASES[name]
    raw_dir = brighton_capture(fixtures_dir, tmp_path / "raw")
    for photo, change in changes.items():
        if change == "rotate":
            _rotate(raw_dir / TRAJECTORY / photo)
        else:
            assert isinstance(change, tuple)
            _resize(raw_dir / TRAJECTORY / photo, change)
    scene_dir = tmp_path / "scene"
    result = runner.invoke(app, ["process", str(raw_dir), str(scene_dir)])
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.split())
    for piece in expected:
        assert piece in text, text
    assert "images_camera_16_9_calibration.json" in text and "COLMAP" not in text and "Traceback" not in text
    assert not (scene_dir / "images").exists() and not (scene_dir / "scene.json").exists()


def test_unreadable_photo_is_named(fixtures_dir: Path, tmp_path: Path) -> None:
    raw_dir = brighton_capture(fixtures_dir, tmp_path / "raw")
    photo = raw_dir / TRAJECTORY / "DJI_0023.JPG"
    photo.write_bytes(photo.read_bytes()[:2000])  # the metadata survives, the picture does not
    result = runner.invoke(app, ["process", str(raw_dir), str(tmp_path / "scene")])
    assert result.exit_code == 2, result.output
    assert "DJI_0023.JPG" in result.output and "Traceback" not in result.output


def test_right_sizes_pass(fixtures_dir: Path, tmp_path: Path) -> None:
    raw_dir = brighton_capture(fixtures_dir, tmp_path / "raw")
    scene, _ = run_frames_stage(read_raw_capture(raw_dir, {}), tmp_path / "scene", "s", ProcessConfig())
    assert len(scene.trajectories[0].frames) == 18
