"""PIVOT v1 calibration files: the fixtures read as they are, writing inverts reading, bad files fail clearly."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pivot_testbed.compat.v1_calibration import (
    V1CalibrationError,
    find_v1_calibration,
    read_v1_calibration,
    v1_calibration_name,
    write_v1_calibration,
)
from pivot_testbed.scene.enums import CameraModel, CaptureMode, IntrinsicsSource, LensType
from pivot_testbed.scene.model import Intrinsics

V1_FILES = (
    "images_camera_16_9_WFOV_calibration.json",
    "images_camera_16_9_calibration.json",
    "images_camera_4_3_WFOV_calibration.json",
    "images_camera_4_3_calibration.json",
    "video_camera_16_9_WFOV_calibration.json",
    "video_camera_16_9_calibration.json",
)


@pytest.fixture(scope="module")
def v1_dir(fixtures_dir: Path) -> Path:
    return fixtures_dir / "pivot_v1"


@pytest.mark.parametrize("name", V1_FILES)
def test_every_fixture_reads(v1_dir: Path, name: str) -> None:
    raw = json.loads((v1_dir / name).read_text())
    intrinsics = read_v1_calibration(v1_dir / name)
    assert intrinsics.source is IntrinsicsSource.CALIBRATED
    assert (intrinsics.width, intrinsics.height) == (raw["w"], raw["h"])
    assert intrinsics.rms_px == raw["RMS"]
    assert intrinsics.fx == raw["fx"] and intrinsics.fy == raw["fy"]
    assert intrinsics.cx == raw["cx"] + 0.5 and intrinsics.cy == raw["cy"] + 0.5
    if "WFOV" in name:
        assert intrinsics.model is CameraModel.OPENCV_FISHEYE
        assert intrinsics.distortion == {k: raw[k] for k in ("k1", "k2", "k3", "k4")}
    else:
        assert raw["k3"] == 0.0
        assert intrinsics.model is CameraModel.OPENCV
        assert intrinsics.distortion == {k: raw[k] for k in ("k1", "k2", "p1", "p2")}


def test_known_values(v1_dir: Path) -> None:
    photo = read_v1_calibration(v1_dir / "images_camera_4_3_calibration.json")
    assert photo.fx == 2969.2557228036667
    assert photo.fy == 2965.5479675847705
    assert photo.cx == 2006.3300834697973 + 0.5
    assert photo.cy == 1493.7455233724963 + 0.5
    assert photo.param("p2") == -0.0015396479524059327
    assert photo.rms_px == 4.099640725886105
    wide = read_v1_calibration(v1_dir / "images_camera_16_9_WFOV_calibration.json")
    assert (wide.width, wide.height) == (4032, 2268)
    assert wide.param("k4") == -1.690177382751957


@pytest.mark.parametrize("name", V1_FILES)
def test_file_round_trip(v1_dir: Path, tmp_path: Path, name: str) -> None:
    intrinsics = read_v1_calibration(v1_dir / name)
    out = tmp_path / name
    write_v1_calibration(out, intrinsics)
    assert json.loads(out.read_text()) == json.loads((v1_dir / name).read_text())
    assert read_v1_calibration(out) == intrinsics
    assert list(tmp_path.iterdir()) == [out], "the atomic write left a temporary file behind"


def test_writer_layout_matches_v1(v1_dir: Path, tmp_path: Path) -> None:
    name = "video_camera_16_9_calibration.json"
    out = tmp_path / name
    write_v1_calibration(out, read_v1_calibration(v1_dir / name))
    assert out.read_text() == (v1_dir / name).read_text()


@pytest.mark.parametrize(
    ("model", "params"),
    [
        (CameraModel.OPENCV, [812.25, 810.5, 480.5, 360.5, -0.1, 0.02, 1e-3, -2e-3]),
        (CameraModel.FULL_OPENCV, [812.25, 810.5, 479.123, 361.987, -0.1, 0.02, 1e-3, -2e-3, 0.004, 0, 0, 0]),
        (CameraModel.OPENCV_FISHEYE, [420.0, 419.0, 1.0, 1.25, 0.1, -0.05, 0.02, -0.01]),
    ],
)
def test_intrinsics_round_trip(tmp_path: Path, model: CameraModel, params: list[float]) -> None:
    intrinsics = Intrinsics(
        model=model, width=960, height=720, params=params, source=IntrinsicsSource.CALIBRATED, rms_px=0.123
    )
    write_v1_calibration(tmp_path / "c.json", intrinsics)
    assert read_v1_calibration(tmp_path / "c.json") == intrinsics


def test_nonzero_k3_reads_as_full_opencv(tmp_path: Path) -> None:
    doc = {"camera_type": "OPENCV", "w": 960, "h": 720, "fx": 800.0, "fy": 800.0, "cx": 479.5, "cy": 359.5,
           "k1": -0.1, "k2": 0.01, "p1": 0.0, "p2": 0.0, "k3": 0.002, "RMS": 0.3}  # fmt: skip
    (tmp_path / "c.json").write_text(json.dumps(doc))
    intrinsics = read_v1_calibration(tmp_path / "c.json")
    assert intrinsics.model is CameraModel.FULL_OPENCV
    assert intrinsics.params == [800.0, 800.0, 480.0, 360.0, -0.1, 0.01, 0.0, 0.0, 0.002, 0.0, 0.0, 0.0]


def _write(tmp_path: Path, doc: dict[str, object]) -> Path:
    path = tmp_path / "bad_calibration.json"
    path.write_text(json.dumps(doc))
    return path


_GOOD = {"camera_type": "OPENCV_FISHEYE", "w": 960, "h": 720, "fx": 400.0, "fy": 400.0, "cx": 480.0, "cy": 360.0,
         "k1": 0.0, "k2": 0.0, "k3": 0.0, "k4": 0.0, "RMS": 0.5}  # fmt: skip


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"fx": None}, "missing key 'fx'"),
        ({"k4": None}, "missing key 'k4'"),
        ({"RMS": None}, "missing key 'RMS'"),
        ({"camera_type": None}, "missing key 'camera_type'"),
        ({"cy": "360.0"}, "key 'cy' must be a number"),
        ({"k2": True}, "key 'k2' must be a number"),
        (
            {"camera_type": "THIN_PRISM_FISHEYE"},
            "key 'camera_type' is 'THIN_PRISM_FISHEYE'; expected one of OPENCV, OPENCV_FISHEYE, PINHOLE, "
            "SIMPLE_PINHOLE, SIMPLE_RADIAL",
        ),
        ({"w": 0}, "key 'w' must be a positive image size"),
        ({"h": -720}, "key 'h' must be a positive image size"),
        ({"w": 960.5}, "key 'w' must be a whole number"),
    ],
)
def test_bad_files(tmp_path: Path, change: dict[str, object], message: str) -> None:
    doc = {k: v for k, v in {**_GOOD, **change}.items() if v is not None}
    path = _write(tmp_path, doc)
    with pytest.raises(V1CalibrationError, match=r"bad_calibration\.json") as error:
        read_v1_calibration(path)
    assert message in str(error.value)


def test_non_finite_and_non_object(tmp_path: Path) -> None:
    path = tmp_path / "nan_calibration.json"
    path.write_text(json.dumps({**_GOOD, "fx": float("nan")}))
    with pytest.raises(V1CalibrationError, match="key 'fx' must be finite"):
        read_v1_calibration(path)
    path.write_text("[1, 2]")
    with pytest.raises(V1CalibrationError, match="expected a JSON object"):
        read_v1_calibration(path)
    path.write_text("{")
    with pytest.raises(V1CalibrationError, match="not valid JSON"):
        read_v1_calibration(path)


def test_writer_refuses_what_v1_cannot_store(tmp_path: Path) -> None:
    rational = Intrinsics(model=CameraModel.FULL_OPENCV, width=10, height=10, source=IntrinsicsSource.CALIBRATED,
                          params=[5, 5, 5, 5, 0, 0, 0, 0, 0, 0.1, 0, 0], rms_px=1.0)  # fmt: skip
    with pytest.raises(V1CalibrationError, match="rational terms"):
        write_v1_calibration(tmp_path / "c.json", rational)
    radial = Intrinsics(model=CameraModel.RADIAL, width=10, height=10, params=[5, 5, 5, 0.1, 0.01],
                        source=IntrinsicsSource.CALIBRATED, rms_px=1.0)  # fmt: skip
    with pytest.raises(V1CalibrationError, match="RADIAL has no calibration file form"):
        write_v1_calibration(tmp_path / "c.json", radial)
    no_rms = radial.model_copy(update={"model": CameraModel.OPENCV, "params": [5, 5, 5, 5, 0, 0, 0, 0], "rms_px": None})
    with pytest.raises(V1CalibrationError, match="require an RMS"):
        write_v1_calibration(tmp_path / "c.json", no_rms)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("name", V1_FILES)
def test_names_match_the_fixtures(v1_dir: Path, name: str) -> None:
    mode = CaptureMode.VIDEO_FRAMES if name.startswith("video_") else CaptureMode.PHOTOS
    aspect = "16:9" if "16_9" in name else "4:3"
    lens = LensType.WIDE_FOV if "WFOV" in name else LensType.STANDARD_FOV
    assert v1_calibration_name(mode, aspect, lens) == name
    assert find_v1_calibration(v1_dir, mode.value, aspect, lens.value) == v1_dir / name


def test_name_errors_and_missing_file(v1_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="aspect ratio '16x9'"):
        v1_calibration_name("photos", "16x9", "wide_fov")
    with pytest.raises(ValueError, match="'panorama'"):
        v1_calibration_name("panorama", "16:9", "wide_fov")
    with pytest.raises(FileNotFoundError) as error:
        find_v1_calibration(v1_dir, "video_frames", "4:3", "wide_fov")
    message = str(error.value)
    assert "video_camera_4_3_WFOV_calibration.json" in message
    assert all(name in message for name in V1_FILES)
    with pytest.raises(FileNotFoundError, match=r"no \*_calibration\.json files"):
        find_v1_calibration(tmp_path, "photos", "4:3", "standard_fov")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        find_v1_calibration(tmp_path / "nowhere", "photos", "4:3", "standard_fov")
