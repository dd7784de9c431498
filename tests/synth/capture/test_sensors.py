"""Sensors: true and calibrated intrinsics, and the statistics of the measurement noise."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from pivot_testbed.geometry import enu_from_geodetic
from pivot_testbed.geometry.camera import unproject
from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource, LensType
from pivot_testbed.scene.model import GeodeticOrigin
from pivot_testbed.synth.sensors import (
    CalibrationErrorModel,
    FlightBiases,
    NoiseModel,
    calibrated_intrinsics,
    draw_flight_biases,
    focal_length_35mm_mm,
    noiseless,
    ornstein_uhlenbeck,
    simulate_device,
    true_intrinsics,
)
from pivot_testbed.synth.trajectories import CameraStates

ORIGIN = GeodeticOrigin(latitude_deg=46.5, longitude_deg=6.6, height_m=400.0)


@pytest.mark.parametrize(
    ("lens", "model", "fov_deg"),
    [(LensType.STANDARD_FOV, CameraModel.OPENCV, 82.0), (LensType.WIDE_FOV, CameraModel.OPENCV_FISHEYE, 115.0)],
)
@pytest.mark.parametrize("size", [(320, 180), (640, 480)])
def test_true_intrinsics_have_the_lens_field_of_view(
    lens: LensType, model: CameraModel, fov_deg: float, size: tuple[int, int]
) -> None:
    truth = true_intrinsics(lens, *size)
    assert truth.model is model and truth.source is IntrinsicsSource.TRUE
    assert (truth.width, truth.height) == size and truth.fx == truth.fy
    # The rays through opposite image corners span the lens's diagonal field of view (about the
    # principal point, which sits a little off centre: take the corner half-diagonals from it).
    corners = np.array([[0.0, 0.0], [size[0], size[1]], [size[0], 0.0], [0.0, size[1]]])
    rays = unproject(truth, corners)
    half_angles = np.degrees(np.arccos(rays[:, 2]))
    radius = np.hypot(corners[:, 0] - truth.cx, corners[:, 1] - truth.cy)
    centred_radius = math.hypot(*size) / 2.0
    # angle grows with radius; interpolate the angle at the centred half-diagonal
    order = np.argsort(radius)
    assert np.interp(centred_radius, radius[order], half_angles[order]) == pytest.approx(fov_deg / 2.0, abs=0.5)


def test_standard_lens_is_the_mini_4_pro_24mm() -> None:
    assert 24.0 <= focal_length_35mm_mm(true_intrinsics(LensType.STANDARD_FOV, 3840, 2160)) <= 26.0


def test_calibrated_intrinsics_differ_by_the_configured_error() -> None:
    truth = true_intrinsics(LensType.STANDARD_FOV, 640, 360)
    error = CalibrationErrorModel()
    draws = [calibrated_intrinsics(truth, error, np.random.default_rng(seed)) for seed in range(400)]
    assert all(d.source is IntrinsicsSource.CALIBRATED and d.model is truth.model for d in draws)
    focal_rel = np.array([d.fx / truth.fx - 1.0 for d in draws])
    assert np.std(focal_rel) == pytest.approx(error.focal_rel_sigma, rel=0.15)
    pp_px = np.array([d.cx - truth.cx for d in draws])
    assert np.std(pp_px) == pytest.approx(error.principal_point_sigma_px * 640 / 3840, rel=0.15)
    k1 = np.array([d.param("k1") - truth.param("k1") for d in draws])
    assert np.std(k1) == pytest.approx(error.radial_sigma, rel=0.15)
    rms = np.array([d.rms_px for d in draws])
    assert np.mean(rms) == pytest.approx(error.rms_px * 640 / 3840, rel=0.05)  # v1's 4-6 px at 4K, scaled
    exact = calibrated_intrinsics(truth, CalibrationErrorModel(0.0, 0.0, 0.0, 0.0, 5.0), np.random.default_rng(0))
    assert exact.params == truth.params


def test_ornstein_uhlenbeck_has_its_variance_and_time_constant() -> None:
    times = np.arange(0.0, 20_000.0, 1.0)
    values = ornstein_uhlenbeck(times, sigma=2.0, time_constant_s=30.0, rng=np.random.default_rng(3))
    assert np.std(values) == pytest.approx(2.0, rel=0.1)
    lag = 30
    correlation = np.corrcoef(values[:-lag], values[lag:])[0, 1]
    assert correlation == pytest.approx(math.exp(-1.0), abs=0.08)


def _long_flight(duration_s: float, rate_hz: float) -> CameraStates:
    """A drone flying a 100 m square circuit at 5 m/s for `duration_s`, sampled at `rate_hz`."""
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    s = (5.0 * t) % 400.0
    x = np.clip(s, 0, 100) - np.clip(s - 200, 0, 100)
    y = np.clip(s - 100, 0, 100) - np.clip(s - 300, 0, 100)
    position = np.column_stack([x, y, np.full(len(t), 30.0)])
    velocity = np.gradient(position, t, axis=0)
    yaw = np.degrees(np.arctan2(velocity[:, 0], velocity[:, 1]))
    return CameraStates(t, position, velocity, yaw, np.full(len(t), -30.0))


def test_measured_errors_have_the_statistics_of_the_noise_model() -> None:
    noise = NoiseModel()
    states = _long_flight(duration_s=6000.0, rate_hz=2.0)  # 200 GPS time constants
    biases = FlightBiases(0.0, 0.0, 0.0, 0.0, 0.0)
    readings = simulate_device(states, np.zeros(3), ORIGIN, noise, biases, np.random.default_rng(5))
    measured = enu_from_geodetic(readings.latitude_deg, readings.longitude_deg, readings.absolute_altitude_m, ORIGIN)
    error = measured - states.position_enu_m
    np.testing.assert_allclose(error, readings.position_error_enu_m, atol=1e-6)
    for axis in (0, 1):
        assert np.std(error[:, axis]) == pytest.approx(noise.gps_horizontal_total_sigma_m, rel=0.3)
    assert np.std(error[:, 2]) == pytest.approx(noise.gps_vertical_total_sigma_m, rel=0.3)
    yaw_error = (readings.gimbal_yaw_deg - states.yaw_deg + 180.0) % 360.0 - 180.0
    assert np.std(yaw_error) == pytest.approx(noise.gimbal_yaw_noise_deg, rel=0.1)
    assert np.std(readings.gimbal_pitch_deg - states.pitch_deg) == pytest.approx(noise.gimbal_tilt_noise_deg, rel=0.1)
    baro_error = readings.relative_altitude_m - states.position_enu_m[:, 2]
    assert np.std(baro_error) == pytest.approx(noise.baro_jitter_m, rel=0.1)
    # flying forwards at 5 m/s: nose down by tilt_per_speed_deg per m/s
    assert np.median(readings.flight_pitch_deg) == pytest.approx(-5.0 * noise.tilt_per_speed_deg, abs=0.2)


def test_flight_biases_follow_their_sigmas() -> None:
    noise = replace(NoiseModel(), yaw_bias_sigma_deg=3.0, baro_offset_sigma_m=1.5)
    biases = [draw_flight_biases(noise, np.random.default_rng(seed)) for seed in range(2000)]
    assert np.std([b.yaw_bias_deg for b in biases]) == pytest.approx(3.0, rel=0.1)
    assert np.std([b.baro_offset_m for b in biases]) == pytest.approx(1.5, rel=0.1)
    assert np.std([b.body_yaw_offset_deg for b in biases]) == pytest.approx(noise.body_yaw_offset_sigma_deg, rel=0.1)


def test_noiseless_readings_are_the_truth() -> None:
    states = _long_flight(duration_s=60.0, rate_hz=1.0)
    readings = simulate_device(
        states, np.zeros(3), ORIGIN, noiseless(), draw_flight_biases(noiseless(), np.random.default_rng(0)),
        np.random.default_rng(1),
    )  # fmt: skip
    measured = enu_from_geodetic(readings.latitude_deg, readings.longitude_deg, readings.absolute_altitude_m, ORIGIN)
    np.testing.assert_allclose(measured, states.position_enu_m, atol=1e-6)
    np.testing.assert_allclose(readings.relative_altitude_m, 30.0)
    np.testing.assert_allclose(readings.gimbal_yaw_deg, (states.yaw_deg + 180.0) % 360.0 - 180.0, atol=1e-9)
    np.testing.assert_allclose(readings.gimbal_roll_deg, 0.0)


@pytest.mark.parametrize("field", ["gps_horizontal_sigma_m", "yaw_bias_sigma_deg", "baro_jitter_m"])
def test_negative_or_nonsense_noise_is_refused(field: str) -> None:
    with pytest.raises(ValueError, match=field):
        replace(NoiseModel(), **{field: -1.0})
    with pytest.raises(ValueError, match=field):
        replace(NoiseModel(), **{field: float("nan")})
    with pytest.raises(ValueError, match="focal_rel_sigma"):
        CalibrationErrorModel(focal_rel_sigma=-0.1)
