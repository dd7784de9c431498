"""Calibrations beyond v1's two types: PINHOLE / SIMPLE_* files, rescaling, the k3 camera held, refine flags, and
intrinsics from the photos' own tags (real JPEGs written with EXIF and DJI XMP, and the real Phantom 3 photos)."""

from __future__ import annotations

import json
import math
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from pivot_testbed.capture.dji.adapter import camera_tags
from pivot_testbed.capture.dji.photo import read_photo_metadata
from pivot_testbed.capture.image_intrinsics import (
    ImageCameraTags,
    ImageIntrinsicsError,
    intrinsics_from_image,
    rescale_intrinsics,
)
from pivot_testbed.compat.v1_calibration import V1CalibrationError, read_v1_calibration, write_v1_calibration
from pivot_testbed.scene.enums import CalibrationSource, CameraModel, IntrinsicsSource
from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.sfm.mapping import MappingOptions, RefineIntrinsics, constant_cameras
from pivot_testbed.synth.formats import write_dji_jpeg

from ..capture.builders import patch_xmp, photo_tags


def _read(tmp_path: Path, doc: dict[str, object]) -> Intrinsics:
    path = tmp_path / "c_calibration.json"
    path.write_text(json.dumps(doc))
    return read_v1_calibration(path)


def test_pinhole_and_simple_models_read_without_rms(tmp_path: Path) -> None:
    pinhole = _read(tmp_path, {"camera_type": "PINHOLE", "w": 640, "h": 480, "fx": 500.0, "fy": 502.0,
                               "cx": 319.5, "cy": 239.5})  # fmt: skip
    assert pinhole.model is CameraModel.PINHOLE and pinhole.params == [500.0, 502.0, 320.0, 240.0]
    assert pinhole.rms_px is None and pinhole.source is IntrinsicsSource.CALIBRATED
    radial = _read(tmp_path, {"camera_type": "SIMPLE_RADIAL", "w": 640, "h": 480, "f": 500.0, "cx": 319.5,
                              "cy": 239.5, "k1": -0.05, "RMS": 0.4})  # fmt: skip
    assert radial.model is CameraModel.SIMPLE_RADIAL and radial.params == [500.0, 320.0, 240.0, -0.05]
    assert radial.rms_px == 0.4
    simple = _read(tmp_path, {"camera_type": "SIMPLE_PINHOLE", "w": 64, "h": 48, "f": 50.0, "cx": 31.5, "cy": 23.5})
    assert simple.model is CameraModel.SIMPLE_PINHOLE and simple.params == [50.0, 32.0, 24.0]


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ({"camera_type": "SIMPLE_RADIAL", "w": 64, "h": 48, "fx": 50.0, "cx": 31.5, "cy": 23.5, "k1": 0.0},
         "missing key 'f'"),
        ({"camera_type": "SIMPLE_RADIAL", "w": 64, "h": 48, "f": 50.0, "cx": 31.5, "cy": 23.5}, "missing key 'k1'"),
        ({"camera_type": "PINHOLE", "w": 64, "h": 48, "fx": 50.0, "fy": 50.0, "cx": 31.5, "cy": 23.5, "RMS": "x"},
         "key 'RMS' must be a number"),
        ({"camera_type": "OPENCV", "w": 64, "h": 48, "fx": 50.0, "fy": 50.0, "cx": 31.5, "cy": 23.5, "k1": 0,
          "k2": 0, "p1": 0, "p2": 0, "k3": 0}, "missing key 'RMS'"),
    ],
)  # fmt: skip
def test_bad_new_type_files_name_the_key(tmp_path: Path, doc: dict[str, object], message: str) -> None:
    with pytest.raises(V1CalibrationError, match=r"c_calibration\.json") as error:
        _read(tmp_path, doc)
    assert message in str(error.value)


@pytest.mark.parametrize(
    ("model", "params", "rms_px"),
    [
        (CameraModel.PINHOLE, [812.25, 810.5, 480.5, 360.5], None),
        (CameraModel.SIMPLE_PINHOLE, [812.25, 480.5, 360.5], 0.25),
        (CameraModel.SIMPLE_RADIAL, [812.25, 480.5, 360.5, -0.02], None),
    ],
)
def test_new_types_round_trip(tmp_path: Path, model: CameraModel, params: list[float], rms_px: float | None) -> None:
    intrinsics = Intrinsics(
        model=model, width=960, height=720, params=params, source=IntrinsicsSource.CALIBRATED, rms_px=rms_px
    )
    write_v1_calibration(tmp_path / "c.json", intrinsics)
    assert ("RMS" in json.loads((tmp_path / "c.json").read_text())) == (rms_px is not None)
    assert read_v1_calibration(tmp_path / "c.json") == intrinsics


def _opencv(width: int = 4000, height: int = 3000) -> Intrinsics:
    return Intrinsics(model=CameraModel.FULL_OPENCV, width=width, height=height, source=IntrinsicsSource.CALIBRATED,
                      params=[3000.0, 2990.0, 2010.0, 1490.0, -0.1, 0.02, 1e-3, -2e-3, 0.004, 0.0, 0.0, 0.0],
                      rms_px=0.8)  # fmt: skip


def test_rescaling_keeps_the_camera() -> None:
    full = _opencv()
    small = rescale_intrinsics(full, (640, 480), "here")
    assert small.params[:4] == pytest.approx([480.0, 478.4, 321.6, 238.4], rel=1e-12)
    assert small.params[4:] == full.params[4:]
    assert small.rms_px == pytest.approx(0.128)
    assert small.field_of_view_deg() == pytest.approx(full.field_of_view_deg(), rel=1e-12)
    assert rescale_intrinsics(full, (4000, 3000), "here") is full
    # a height within a pixel of the exact scale (an odd size rounded) is the same aspect ratio
    assert rescale_intrinsics(full, (1001, 751), "here").height == 751


def test_rescaling_to_another_aspect_ratio_is_refused() -> None:
    with pytest.raises(ValueError, match=r"^cal\.json: calibration is 4000x3000 but the images are 640x360, another"):
        rescale_intrinsics(_opencv(), (640, 360), "cal.json")


def test_a_k3_calibration_is_held_whole_by_default() -> None:
    with_k3 = _opencv()
    plain = Intrinsics(model=CameraModel.OPENCV, width=64, height=48, params=[50, 50, 32, 24, 0, 0, 0, 0],
                       source=IntrinsicsSource.CALIBRATED)  # fmt: skip
    rational = with_k3.model_copy(update={"params": [*with_k3.params[:9], 0.01, 0.0, 0.0]})
    cameras = {1: with_k3, 2: plain, 3: rational}
    assert constant_cameras(RefineIntrinsics.AUTO, cameras) == {1}
    assert constant_cameras(RefineIntrinsics.NONE, cameras) == {1, 2, 3}
    assert constant_cameras(RefineIntrinsics.FOCAL, cameras) == set()
    assert constant_cameras(RefineIntrinsics.ALL, cameras) == set()


@pytest.mark.parametrize(
    ("refine", "focal", "principal_point", "extra"),
    [
        (RefineIntrinsics.AUTO, True, False, True),  # COLMAP's default, as before the setting
        (RefineIntrinsics.ALL, True, True, True),
        (RefineIntrinsics.FOCAL, True, False, False),
        (RefineIntrinsics.NONE, False, False, False),
    ],
)
def test_refine_flags_reach_colmap(refine: RefineIntrinsics, focal: bool, principal_point: bool, extra: bool) -> None:
    options = MappingOptions(refine_intrinsics=refine).pipeline_options(True, 0, constant_camera_ids={4})
    assert options.ba_refine_focal_length is focal and options.mapper.abs_pose_refine_focal_length is focal
    assert options.ba_refine_principal_point is principal_point
    assert options.ba_refine_extra_params is extra and options.mapper.abs_pose_refine_extra_params is extra
    assert options.constant_cameras == {4} and options.get_mapper().constant_cameras == {4}
    assert ("refine_intrinsics" in MappingOptions(refine_intrinsics=refine).as_dict()) is (
        refine is not RefineIntrinsics.AUTO
    )


# --- intrinsics from the photo itself ----------------------------------------------------------------------

_PHOTO_SIZE = (400, 300)


def _photo(tmp_path: Path, xmp: bytes = b"", model: str = "FC6310R", focal_35mm: int = 24) -> ImageCameraTags:
    """A real DJI-style JPEG (EXIF + XMP) with `xmp` added to its drone-dji tags, read back as camera tags."""
    path = tmp_path / "DJI_0001.JPG"
    rgb = np.random.default_rng(3).integers(0, 256, size=(_PHOTO_SIZE[1], _PHOTO_SIZE[0], 3), dtype=np.uint8)
    tags = photo_tags(0, datetime(2026, 12, 13, 10, 0, 0))
    tags = type(tags)(**{**tags.__dict__, "model": model, "focal_length_mm": 8.8, "focal_length_35mm_mm": focal_35mm})
    write_dji_jpeg(path, rgb, tags)
    if xmp:
        patch_xmp(path, b'dc:format="image/jpeg"', b'dc:format="image/jpeg"\n   ' + xmp)
    return camera_tags(read_photo_metadata(path))


def test_dewarp_data_with_k3_is_full_opencv_about_the_centre(tmp_path: Path) -> None:
    # Phantom 4 RTK's published DewarpData, stated for its 4864x3648 photos; this JPEG is 400x300 (1/12.16).
    dewarp = (
        b'drone-dji:DewarpData="2018-03-13;3659.780000000000,3653.170000000000,-7.710000000000,45.900000000000,'
        b'-0.269478000000,0.115681000000,-0.000087561900,-0.000306177000,-0.035762800000"'
    )
    tags = _photo(tmp_path, dewarp)
    tags = ImageCameraTags(**{**tags.__dict__, "capture_width": 4864, "capture_height": 3648})
    found = intrinsics_from_image(tags)
    assert found is not None and found.source is CalibrationSource.DJI_DEWARP_DATA
    intrinsics = found.intrinsics
    assert intrinsics.model is CameraModel.FULL_OPENCV and (intrinsics.width, intrinsics.height) == _PHOTO_SIZE
    scale = 400 / 4864
    expected = [3659.78 * scale, 3653.17 * scale, (2432 - 7.71) * scale, (1824 + 45.9) * scale]
    assert intrinsics.params[:4] == pytest.approx(expected, rel=1e-12)
    assert intrinsics.params[4:] == [-0.269478, 0.115681, -0.0000875619, -0.000306177, -0.0357628, 0.0, 0.0, 0.0]


def test_dewarp_data_without_k3_or_already_dewarped(tmp_path: Path) -> None:
    dewarp = b'drone-dji:DewarpData="2020-01-01;300.0,301.0,2.0,-3.0,-0.1,0.01,0.001,0.002,0.0"'
    found = intrinsics_from_image(_photo(tmp_path, dewarp))
    assert found is not None and found.intrinsics.model is CameraModel.OPENCV
    assert found.intrinsics.params == [300.0, 301.0, 202.0, 147.0, -0.1, 0.01, 0.001, 0.002]
    found = intrinsics_from_image(_photo(tmp_path, dewarp + b' drone-dji:DewarpFlag="1"'))
    assert found is not None and found.intrinsics.model is CameraModel.PINHOLE
    assert found.intrinsics.params == [300.0, 301.0, 202.0, 147.0]


def test_malformed_dewarp_data_names_the_photo_and_tag(tmp_path: Path) -> None:
    with pytest.raises(ImageIntrinsicsError, match=r"DJI_0001\.JPG: XMP drone-dji:DewarpData: expected 9 finite"):
        intrinsics_from_image(_photo(tmp_path, b'drone-dji:DewarpData="2020-01-01;300.0,301.0,2.0"'))


def test_calibrated_focal_length_and_optical_centre(tmp_path: Path) -> None:
    tags = _photo(tmp_path, b'drone-dji:CalibratedFocalLength="366.666504" drone-dji:CalibratedOpticalCenterX='
                            b'"200.000000" drone-dji:CalibratedOpticalCenterY="150.000000"')  # fmt: skip
    found = intrinsics_from_image(tags)
    assert found is not None and found.source is CalibrationSource.DJI_CALIBRATED_FOCAL_LENGTH
    assert found.intrinsics.model is CameraModel.SIMPLE_RADIAL
    assert found.intrinsics.params == pytest.approx([366.666504, 200.0, 150.0, 0.0])


def test_exif_focal_length_with_a_known_sensor_then_35mm(tmp_path: Path) -> None:
    found = intrinsics_from_image(_photo(tmp_path, model="FC6310R"))  # Phantom 4 RTK: 13.2 mm wide sensor
    assert found is not None and found.source is CalibrationSource.EXIF_FOCAL_LENGTH_SENSOR
    assert found.intrinsics.params == pytest.approx([8.8 / 13.2 * 400, 200.0, 150.0, 0.0])
    found = intrinsics_from_image(_photo(tmp_path, model="UNKNOWN-CAM", focal_35mm=24))
    assert found is not None and found.source is CalibrationSource.EXIF_FOCAL_LENGTH_35MM
    assert found.intrinsics.fx == pytest.approx(24 / math.hypot(36, 24) * 500.0)


def test_the_real_phantom_3_photo_gives_its_sensor_focal_length(fixtures_dir: Path) -> None:
    photo = fixtures_dir / "real" / "dji_photos_brighton_beach" / "DJI_0018.JPG"
    tags = camera_tags(read_photo_metadata(photo))
    assert (tags.make, tags.model, tags.capture_width, tags.capture_height) == ("DJI", "FC300S", 4000, 2250)
    found = intrinsics_from_image(tags)
    assert found is not None and found.source is CalibrationSource.EXIF_FOCAL_LENGTH_SENSOR
    # FocalLength 3.61 mm on the 6.17 mm wide 1/2.3" sensor, over the 640 px of this downscaled copy
    assert found.intrinsics.params == pytest.approx([3.61 / 6.17 * 640, 320.0, 180.0, 0.0])
