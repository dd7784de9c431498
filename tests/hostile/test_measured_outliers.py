"""Gross outliers in measured readings (issue 21): found, named, warned about, and dropped on request.

The faults are put into real readings: the Brighton Beach photos (a Phantom 3 survey, 7 s apart) read by
the DJI adapter, and written into copies of those JPEGs for the stage and command tests. Clean readings
(the real photos under every device's limits, every real SRT, the real flight log, the tiny synthetic
capture) must not warn.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import piexif
import pytest
from typer.testing import CliRunner

from pivot_testbed.capture.adapter import AdapterOptions, CapturedFrame, adapter_for
from pivot_testbed.capture.dji.flightlog import read_flight_log
from pivot_testbed.capture.dji.srt import read_srt
from pivot_testbed.cli.main import app
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.frames_stage import run_frames_stage
from pivot_testbed.process.outliers import DEVICE_LIMITS, trajectory_outliers
from pivot_testbed.process.pipeline import run_measured_stage
from pivot_testbed.process.raw_capture import read_raw_capture
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.io import load_scene
from pivot_testbed.scene.model import RawReadings

from ..process.real_capture import TRAJECTORY, brighton_capture

if TYPE_CHECKING:
    from pivot_testbed.synth.capture import CaptureResult

DEVICE = "dji_phantom_3"
NORTH_1000_KM_DEG = 1_000_000 / 111_200
"""About 1,000 km of latitude, in degrees."""
METRE_NORTH_DEG = 1 / 111_200

Readings = list[RawReadings]
Times = list[datetime | None]


@pytest.fixture(scope="module")
def brighton_dir(fixtures_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return brighton_capture(fixtures_dir, tmp_path_factory.mktemp("brighton") / "raw")


@pytest.fixture(scope="module")
def brighton(brighton_dir: Path) -> list[CapturedFrame]:
    """The 18 real photos as the DJI adapter reads them, in capture order."""
    raw = read_raw_capture(brighton_dir, {})
    trajectory = raw.trajectories[0]
    files = adapter_for(DEVICE).read_trajectory(
        trajectory.folder, trajectory.name, trajectory.metadata, AdapterOptions()
    )
    assert len(files.frames) == 18
    return files.frames


def _names(count: int) -> list[str]:
    return [f"{TRAJECTORY}/{i:04d}" for i in range(count)]


def _moved(raw: RawReadings, north_deg: float = 0.0, east_deg: float = 0.0) -> RawReadings:
    assert raw.latitude_deg is not None and raw.longitude_deg is not None
    return raw.model_copy(
        update={"latitude_deg": raw.latitude_deg + north_deg, "longitude_deg": raw.longitude_deg + east_deg}
    )


def _set(raw: RawReadings, **values: float) -> RawReadings:
    return raw.model_copy(update=values)


def _lifted(raw: RawReadings, metres: float) -> RawReadings:
    assert raw.absolute_altitude_m is not None and raw.relative_altitude_m is not None
    return _set(
        raw, absolute_altitude_m=raw.absolute_altitude_m + metres, relative_altitude_m=raw.relative_altitude_m + metres
    )


Fault = Callable[[Readings, Times], None]


def _at(index: int, change: Callable[[RawReadings], RawReadings]) -> Fault:
    def fault(readings: Readings, times: Times) -> None:
        readings[index] = change(readings[index])

    return fault


def _untimed(*faults: Fault) -> Fault:
    def fault(readings: Readings, times: Times) -> None:
        times[:] = [None] * len(times)
        for other in faults:
            other(readings, times)

    return fault


def _both(*faults: Fault) -> Fault:
    def fault(readings: Readings, times: Times) -> None:
        for other in faults:
            other(readings, times)

    return fault


# (fault, frames expected, a piece of the reason, device)
FAULTS: dict[str, tuple[Fault, set[int], str, str]] = {
    "gps-1000km-north": (
        _at(5, lambda r: _moved(r, NORTH_1000_KM_DEG)),
        {5},
        "horizontally from the trajectory's median",
        DEVICE,
    ),
    "gps-1000km-north-first-photo": (_at(0, lambda r: _moved(r, NORTH_1000_KM_DEG)), {0}, "horizontally from", DEVICE),
    "gps-1000km-north-last-photo": (_at(17, lambda r: _moved(r, NORTH_1000_KM_DEG)), {17}, "horizontally from", DEVICE),
    "gps-1000km-south": (_at(9, lambda r: _moved(r, -NORTH_1000_KM_DEG)), {9}, "horizontally from", DEVICE),
    "gps-1000km-east": (_at(9, lambda r: _moved(r, east_deg=13.2)), {9}, "horizontally from", DEVICE),
    "gps-other-hemisphere": (
        _at(3, lambda r: _set(r, latitude_deg=-46.8, longitude_deg=88.0)),
        {3},
        "horizontally",
        DEVICE,
    ),
    "gps-10km-off": (_at(7, lambda r: _moved(r, 10_000 * METRE_NORTH_DEG)), {7}, "horizontally from", DEVICE),
    "absolute-altitude-minus-4385m": (
        _at(9, lambda r: _set(r, absolute_altitude_m=-4385.0)),
        {9},
        "absolute altitude -4,385.0 m",
        DEVICE,
    ),
    "absolute-altitude-9000m": (
        _at(4, lambda r: _set(r, absolute_altitude_m=9000.0)),
        {4},
        "absolute altitude 9,000.0 m",
        DEVICE,
    ),
    "absolute-altitude-off-120m": (
        _at(4, lambda r: _set(r, absolute_altitude_m=318.5)),
        {4},
        "off take-off plus relative",
        DEVICE,
    ),
    "relative-altitude-off-400m": (
        _at(11, lambda r: _set(r, relative_altitude_m=440.0)),
        {11},
        "off take-off plus relative",
        DEVICE,
    ),
    "speed-jump-500m-north": (
        _at(8, lambda r: _moved(r, 500 * METRE_NORTH_DEG)),
        {8},
        "m/s; the device flies at most 16 / 5 m/s",
        DEVICE,
    ),
    "speed-jump-400m-east": (
        _at(12, lambda r: _moved(r, east_deg=400 / 76_000)),
        {12},
        "m horizontally and 0 m vertically",
        DEVICE,
    ),
    "speed-jump-first-photo": (
        _at(0, lambda r: _moved(r, 600 * METRE_NORTH_DEG)),
        {0},
        "m horizontally and 0 m vertically in 7.0 s",
        DEVICE,
    ),
    "speed-jump-last-photo": (
        _at(17, lambda r: _moved(r, -600 * METRE_NORTH_DEG)),
        {17},
        "m horizontally and 0 m vertically in 7.0 s",
        DEVICE,
    ),
    "vertical-jump-300m": (_at(6, lambda r: _lifted(r, 300.0)), {6}, "300 m vertically", DEVICE),
    "vertical-drop-250m": (_at(13, lambda r: _lifted(r, -250.0)), {13}, "m vertically in 7.0 s", DEVICE),
    "two-neighbours-jump-together": (
        _both(_at(5, lambda r: _moved(r, 1200 * METRE_NORTH_DEG)), _at(6, lambda r: _moved(r, 1200 * METRE_NORTH_DEG))),
        {5, 6},
        "m horizontally and 0 m vertically",
        DEVICE,
    ),
    "two-apart": (
        _both(_at(2, lambda r: _moved(r, NORTH_1000_KM_DEG)), _at(14, lambda r: _set(r, absolute_altitude_m=-4385.0))),
        {2, 14},
        "",
        DEVICE,
    ),
    "untimed-gps-1000km-north": (_untimed(_at(5, lambda r: _moved(r, NORTH_1000_KM_DEG))), {5}, "bound 5,", DEVICE),
    "untimed-absolute-altitude-minus-4385m": (
        _untimed(_at(9, lambda r: _set(r, absolute_altitude_m=-4385.0))),
        {9},
        "absolute altitude",
        DEVICE,
    ),
    "unknown-device-gps-1000km-north": (_at(5, lambda r: _moved(r, NORTH_1000_KM_DEG)), {5}, "horizontally", "generic"),
    "unknown-device-speed-jump-900m": (
        _at(8, lambda r: _moved(r, 900 * METRE_NORTH_DEG)),
        {8},
        "at most 30 / 15 m/s",
        "generic",
    ),
}


@pytest.mark.parametrize("name", sorted(FAULTS))
def test_fault_is_found_and_named(name: str, brighton: list[CapturedFrame]) -> None:
    fault, expected, reason, device = FAULTS[name]
    readings = [f.raw for f in brighton]
    times: Times = [f.timestamp for f in brighton]
    fault(readings, times)
    names = _names(len(readings))
    found = trajectory_outliers(names, readings, times, device, 1.5, 3.0)
    assert {o.frame for o in found} == {names[i] for i in expected}, [o.describe() for o in found]
    assert all(reason in " ".join(o.reasons) for o in found), [o.describe() for o in found]


CLEAN_DEVICES = [*sorted(DEVICE_LIMITS), "generic"]


@pytest.mark.parametrize("device", CLEAN_DEVICES)
def test_real_photos_are_clean_under_every_device(device: str, brighton: list[CapturedFrame]) -> None:
    readings = [f.raw for f in brighton]
    assert trajectory_outliers(_names(18), readings, [f.timestamp for f in brighton], device, 1.5, 3.0) == []


def test_real_photos_untimed_are_clean(brighton: list[CapturedFrame]) -> None:
    assert trajectory_outliers(_names(18), [f.raw for f in brighton], [None] * 18, DEVICE, 1.5, 3.0) == []


def test_broken_absolute_altitude_is_not_used_with_a_takeoff_height(brighton: list[CapturedFrame]) -> None:
    """With `--takeoff-height-m` the absolute altitude is not read, so a broken one is no outlier."""
    readings = [f.raw for f in brighton]
    readings[9] = _set(readings[9], absolute_altitude_m=-4385.0)
    times = [f.timestamp for f in brighton]
    assert trajectory_outliers(_names(18), readings, times, DEVICE, 1.5, 3.0, takeoff_height_m=150.0) == []


SPLICED_SRT = "mix_p4rtk_mavic2pro.srt"
"""Two aircraft's recordings in one file (a parser test): the 109 m, 103 m jump where they meet is found."""
SRT_FILES = sorted(
    p.name
    for p in (Path(__file__).resolve().parents[1] / "data" / "real" / "dji_srt").iterdir()
    if p.suffix.lower() == ".srt" and p.name != SPLICED_SRT
)


@pytest.mark.parametrize("srt", SRT_FILES)
def test_real_srt_tracks_are_clean(srt: str, fixtures_dir: Path) -> None:
    """Real telemetry of 15 aircraft at the strictest limits (16 / 5 m/s) raises no outlier."""
    readings, times, names = _srt_readings(fixtures_dir / "real" / "dji_srt" / srt)
    assert trajectory_outliers(names, readings, times, "dji_drone_mini_4_pro", 1.5, 3.0) == []


def test_spliced_srt_is_found(fixtures_dir: Path) -> None:
    readings, times, names = _srt_readings(fixtures_dir / "real" / "dji_srt" / SPLICED_SRT)
    found = trajectory_outliers(names, readings, times, "dji_drone_mini_4_pro", 1.5, 3.0)
    assert found and "from mix_p4rtk_mavic2pro.srt#7" in found[0].reasons[0]


def _srt_readings(path: Path) -> tuple[Readings, Times, list[str]]:
    cues = [c for c in read_srt(path) if c.latitude_deg and c.longitude_deg]
    start = datetime(2020, 1, 1, tzinfo=UTC)
    readings = [
        RawReadings(
            latitude_deg=c.latitude_deg,
            longitude_deg=c.longitude_deg,
            absolute_altitude_m=c.absolute_altitude_m,
            relative_altitude_m=c.relative_altitude_m if c.relative_altitude_m is not None else 0.0,
        )
        for c in cues
    ]
    times: Times = [start + timedelta(seconds=c.start_s) for c in cues]
    return readings, times, [f"{path.name}#{c.index}" for c in cues]


def test_real_flight_log_is_clean(fixtures_dir: Path) -> None:
    log = read_flight_log(fixtures_dir / "real" / "dji_flightlog" / "phantom4pro_flight_log.csv")
    samples = log.samples
    fixed = np.flatnonzero(np.isfinite(samples.latitude_deg))
    readings = [
        RawReadings(
            latitude_deg=float(samples.latitude_deg[i]),
            longitude_deg=float(samples.longitude_deg[i]),
            relative_altitude_m=float(samples.height_m[i]),
        )
        for i in fixed
    ]
    times = [datetime.fromtimestamp(float(samples.time_s[i]), UTC) for i in fixed]
    assert len(readings) > 1000
    assert trajectory_outliers([f"row {i}" for i in fixed], readings, times, "dji_phantom_4_pro", 1.5, 3.0) == []


def test_synthetic_capture_is_clean(tiny_capture: CaptureResult) -> None:
    """Every trajectory of the tiny synthetic capture (videos with SRT, photos), read by the DJI adapter."""
    raw = read_raw_capture(tiny_capture.out_dir, {})
    options = AdapterOptions(flight_logs=raw.flight_logs)
    for trajectory in raw.trajectories:
        device = trajectory.metadata.capture_device
        frames = (
            adapter_for(device).read_trajectory(trajectory.folder, trajectory.name, trajectory.metadata, options).frames
        )
        names = [f"{f.source.name}:{f.video_frame_index}" for f in frames]
        found = trajectory_outliers(names, [f.raw for f in frames], [f.timestamp for f in frames], device, 1.5, 3.0)
        assert found == [], (trajectory.name, [o.describe() for o in found])


# --- the frames and measured stages on photos with the fault written into them -------------------------------------


def _gps_north(photo: Path, degrees: float) -> None:
    """Move the photo's EXIF GPS latitude (a northern one) `degrees` north, in place; its XMP is kept."""
    exif = piexif.load(str(photo))
    (d, d_den), (m, m_den), (sec, sec_den) = exif["GPS"][piexif.GPSIFD.GPSLatitude]
    latitude = d / d_den + m / m_den / 60 + sec / sec_den / 3600 + degrees
    whole = int(latitude)
    minutes = int((latitude - whole) * 60)
    seconds = round(((latitude - whole) * 60 - minutes) * 60 * 10_000)
    exif["GPS"][piexif.GPSIFD.GPSLatitude] = ((whole, 1), (minutes, 1), (seconds, 10_000))
    piexif.insert(piexif.dump(exif), str(photo))


def _xmp_absolute_altitude(photo: Path, value: str) -> None:
    data = photo.read_bytes()
    start = data.index(b'drone-dji:AbsoluteAltitude="') + len(b'drone-dji:AbsoluteAltitude="')
    end = data.index(b'"', start)
    photo.write_bytes(data[:start] + value.encode() + data[end:])


PHOTO_FAULTS: dict[str, tuple[str, Callable[[Path], None], str]] = {
    "exif-gps-9deg-north": ("DJI_0023.JPG", lambda p: _gps_north(p, 9.0), "horizontally from the trajectory's median"),
    "xmp-absolute-altitude-minus-4385": ("DJI_0027.JPG", lambda p: _xmp_absolute_altitude(p, "-4385.0"), "-4,385.0 m"),
    "exif-gps-speed-jump": ("DJI_0026.JPG", lambda p: _gps_north(p, 0.008), "m/s; the device flies at most"),
}
FAULT_FRAMES = {"DJI_0023.JPG": 5, "DJI_0027.JPG": 9, "DJI_0026.JPG": 8}


@pytest.mark.parametrize("drop", [False, True], ids=["kept", "dropped"])
@pytest.mark.parametrize("name", sorted(PHOTO_FAULTS))
def test_measured_stage_warns_records_and_drops(name: str, drop: bool, fixtures_dir: Path, tmp_path: Path) -> None:
    photo, fault, reason = PHOTO_FAULTS[name]
    raw_dir = brighton_capture(fixtures_dir, tmp_path / "raw")
    fault(raw_dir / TRAJECTORY / photo)
    config = ProcessConfig(drop_outliers=drop)
    scene, _ = run_frames_stage(read_raw_capture(raw_dir, {}), tmp_path / "scene", "s", config)
    measured, warnings = run_measured_stage(scene, config)
    frame_id = f"{TRAJECTORY}/{FAULT_FRAMES[photo]:04d}"
    assert len(warnings) == 1 and "1 measured position outlier(s)" in warnings[0] and frame_id in warnings[0]
    assert reason in warnings[0]
    assert ("--drop-outliers)" in warnings[0]) is drop
    record = measured.provenance["measured_outliers"]
    assert record["dropped"] is drop and list(record["frames"]) == [frame_id]
    without = [f.id for f in measured.frames() if PoseSource.MEASURED not in f.poses]
    assert without == ([frame_id] if drop else [])
    assert len(measured.trajectories[0].frames) == 18  # the frame stays; only its measured pose goes


def test_origin_is_not_placed_at_an_outlier(fixtures_dir: Path, tmp_path: Path) -> None:
    """The scene origin is the first photo's reading, unless that one is a gross outlier: then the next one."""
    raw_dir = brighton_capture(fixtures_dir, tmp_path / "raw")
    _gps_north(raw_dir / TRAJECTORY / "DJI_0018.JPG", 9.0)
    scene, _ = run_frames_stage(read_raw_capture(raw_dir, {}), tmp_path / "scene", "s", ProcessConfig())
    assert scene.origin.latitude_deg == pytest.approx(46.84269066666667)  # DJI_0019's


def test_clean_photos_give_no_warning_and_no_record(fixtures_dir: Path, tmp_path: Path) -> None:
    raw_dir = brighton_capture(fixtures_dir, tmp_path / "raw")
    config = ProcessConfig(drop_outliers=True)
    scene, _ = run_frames_stage(read_raw_capture(raw_dir, {}), tmp_path / "scene", "s", config)
    measured, warnings = run_measured_stage(scene, config)
    assert warnings == [] and "measured_outliers" not in measured.provenance
    assert all(PoseSource.MEASURED in f.poses for f in measured.frames())
    assert scene.origin.latitude_deg == pytest.approx(46.842607083333334)  # the first photo's, as always


def test_drop_outliers_left_out_of_the_fingerprint_when_unset() -> None:
    """Scenes processed before the option existed still resume: the default adds nothing to the settings."""
    assert "drop_outliers" not in ProcessConfig().as_dict()
    assert ProcessConfig(drop_outliers=True).as_dict()["drop_outliers"] is True


@pytest.mark.slow
@pytest.mark.usefixtures("colmap")
def test_process_drop_outliers_end_to_end(fixtures_dir: Path, tmp_path: Path) -> None:
    """`pivot process --drop-outliers` on real photos, one 1,000 km off: warned on the console, the frame still
    registered but without a measured pose, and the geo-registration placed by the other 17."""
    raw_dir = brighton_capture(fixtures_dir, tmp_path / "raw")
    _gps_north(raw_dir / TRAJECTORY / "DJI_0023.JPG", 9.0)
    scene_dir = tmp_path / "scene"
    result = CliRunner().invoke(
        app, ["process", str(raw_dir), str(scene_dir), "--max-image-size", "640", "--drop-outliers"]
    )
    assert result.exit_code == 0, result.output
    assert "1 measured position outlier(s)" in result.output and f"{TRAJECTORY}/0005" in result.output
    scene = load_scene(scene_dir)
    frame = next(f for f in scene.frames() if f.id == f"{TRAJECTORY}/0005")
    assert PoseSource.MEASURED not in frame.poses and frame.raw is not None
    registration = scene.provenance["sfm"]["georegistration"]
    assert "skipped" not in registration
    registered = sum(f.registered for f in scene.frames() if PoseSource.MEASURED in f.poses)
    assert registration["position_frames"] == registered
    errors = [f.errors.translation_m for f in scene.frames() if f.errors is not None]
    assert len(errors) == registered and float(np.median(errors)) < 10.0
    assert json.loads((scene_dir / "scene.json").read_text())["provenance"]["measured_outliers"]["dropped"] is True
