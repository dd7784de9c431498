"""Geo-registration on synthetic measurements with a known answer."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pivot_testbed.geometry.alignment import Similarity, umeyama
from pivot_testbed.geometry.rotations import geodesic_angle_deg
from pivot_testbed.sfm.georegister import GeoRegistrationOptions, georegister

TRUTH = Similarity(
    rotation=Rotation.from_euler("zyx", [25.0, 3.0, -2.0], degrees=True).as_matrix(),
    translation=np.array([4.0, -7.0, 1.5]),
    scale=1.3,
)


def _flights(rng: np.random.Generator, flights: int = 4, frames: int = 30) -> dict[str, np.ndarray]:
    """Model-frame camera centres and rotations of a few circular flights, one frame per second."""
    centres, rotations, groups, times = [], [], [], []
    for k in range(flights):
        angle = np.linspace(0, 1.5 * np.pi, frames) + k
        radius, height = 20.0 + 5 * k, 10.0 + 4 * k
        centres.append(np.stack([radius * np.cos(angle), radius * np.sin(angle), np.full(frames, height)], axis=1))
        rotations.append(Rotation.random(frames, random_state=int(rng.integers(1 << 31))).as_matrix())
        groups += [f"flight{k}"] * frames
        times.append(100.0 * k + np.arange(frames, dtype=float))
    return {
        "x": np.concatenate(centres),
        "q": np.concatenate(rotations),
        "groups": np.array(groups),
        "times": np.concatenate(times),
    }


def _measure(data: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Exact measured centres and rotations: the truth applied to the model."""
    return TRUTH.apply_points(data["x"]), TRUTH.rotation @ data["q"]


def _ou(rng: np.random.Generator, times: np.ndarray, sigma: np.ndarray, tau: float) -> np.ndarray:
    """A stationary Ornstein-Uhlenbeck sample per axis at increasing `times`."""
    out = np.zeros((len(times), 3))
    out[0] = sigma * rng.standard_normal(3)
    for i in range(1, len(times)):
        phi = np.exp(-(times[i] - times[i - 1]) / tau)
        out[i] = phi * out[i - 1] + sigma * np.sqrt(1 - phi**2) * rng.standard_normal(3)
    return out


def _fit(data: dict[str, np.ndarray], y: np.ndarray, m: np.ndarray | None, sigma_m: float = 1.5, **options: float):
    covariances = np.broadcast_to(np.eye(3) * sigma_m**2, (len(y), 3, 3))
    return georegister(
        data["x"],
        y,
        covariances,
        list(data["groups"]),
        data["times"],
        model_rotations=data["q"],
        measured_rotations=m,
        options=GeoRegistrationOptions(**options),  # type: ignore[arg-type]
    )


@pytest.mark.parametrize("use_attitude", [True, False])
@pytest.mark.parametrize("tau", [0.0, 30.0])
def test_exact_measurements_give_the_exact_transform(use_attitude: bool, tau: float) -> None:
    data = _flights(np.random.default_rng(0))
    y, m = _measure(data)
    result = _fit(data, y, m, use_attitude=use_attitude, gps_correlation_time_s=tau)
    assert np.allclose(result.transform.rotation, TRUTH.rotation, atol=1e-9)
    assert np.allclose(result.transform.translation, TRUTH.translation, atol=1e-7)
    assert result.transform.scale == pytest.approx(TRUTH.scale, rel=1e-10)
    assert result.position_inliers.all()
    assert result.attitude_inliers.all() == use_attitude


def test_rigid_fit_keeps_the_scale() -> None:
    data = _flights(np.random.default_rng(1))
    rigid = Similarity(TRUTH.rotation, TRUTH.translation, 1.0)
    y, m = rigid.apply_points(data["x"]), rigid.rotation @ data["q"]
    result = _fit(data, y, m, with_scale=False)
    assert result.transform.scale == 1.0
    assert np.allclose(result.transform.matrix, rigid.matrix, atol=1e-7)


def test_attitude_biases_per_flight_are_separated_from_the_rotation() -> None:
    """Compass biases of +3 and -3 degrees on two pairs of flights: the rotation stays exact, the
    biases come out per flight, when positions are too vague to orient the model by themselves."""
    data = _flights(np.random.default_rng(2))
    y, m = _measure(data)
    yaw = {"flight0": 3.0, "flight1": -3.0, "flight2": 3.0, "flight3": -3.0}
    bias = np.array([Rotation.from_euler("z", yaw[g], degrees=True).as_matrix() for g in data["groups"]])
    result = _fit(data, y, bias @ m, sigma_m=30.0, yaw_bias_sigma_deg=5.0)
    assert geodesic_angle_deg(result.transform.rotation, TRUTH.rotation) < 1e-6
    for name, value in yaw.items():  # shrunk towards 0 by the bias prior, by 1 part in 3000 here
        assert result.attitude_biases_deg[name] == pytest.approx([0.0, 0.0, value], abs=2e-3)


def test_attitudes_orient_the_model_better_than_drifting_positions() -> None:
    """Monte Carlo over drifting GPS and biased compasses: the joint estimate's rotation error is well
    below the positions-only one, and the drift-aware weighting beats independent weighting."""
    rng = np.random.default_rng(3)
    data = _flights(rng, flights=6, frames=30)
    errors: dict[str, list[float]] = {"white": [], "drift": [], "joint": []}
    for _ in range(40):
        y, m = _measure(data)
        drift = np.concatenate(
            [
                _ou(rng, data["times"][data["groups"] == g], np.array([1.5, 1.5, 2.5]), 30.0)
                for g in np.unique(data["groups"])
            ]
        )
        y = y + drift
        yaw = {g: 2.0 * rng.standard_normal() for g in np.unique(data["groups"])}
        bias = np.array(
            [
                Rotation.from_euler("z", yaw[g] + 0.3 * rng.standard_normal(), degrees=True).as_matrix()
                for g in data["groups"]
            ]
        )
        m = bias @ m
        for name, options in (
            ("white", {"gps_correlation_time_s": 0.0, "use_attitude": False}),
            ("drift", {"gps_correlation_time_s": 30.0, "use_attitude": False}),
            ("joint", {"gps_correlation_time_s": 30.0, "use_attitude": True}),
        ):
            result = _fit(data, y, m, sigma_m=2.0, **options)
            errors[name].append(float(geodesic_angle_deg(result.transform.rotation, TRUTH.rotation)))
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in errors.items()}
    assert rms["drift"] < rms["white"]
    assert rms["joint"] < 0.6 * rms["drift"]


def test_outliers_are_dropped() -> None:
    data = _flights(np.random.default_rng(4))
    y, m = _measure(data)
    rng = np.random.default_rng(5)
    y = y + 0.3 * rng.standard_normal(y.shape)
    y[7] += [60.0, 0.0, 0.0]  # a wrongly registered frame (or a GPS jump)
    wrong_yaw = Rotation.from_euler("z", 40.0, degrees=True).as_matrix()
    m = m.copy()
    m[data["groups"] == "flight2"] = wrong_yaw @ m[data["groups"] == "flight2"]  # e.g. the wrong yaw source
    result = _fit(data, y, m, sigma_m=1.0)
    assert not result.position_inliers[7] and result.position_inliers.sum() == len(y) - 1
    assert result.rejected_attitude_groups == ["flight2"]
    assert not result.attitude_inliers[data["groups"] == "flight2"].any()
    assert geodesic_angle_deg(result.transform.rotation, TRUTH.rotation) < 0.2
    plain = umeyama(data["x"], y, with_scale=True)
    assert np.linalg.norm(result.transform.translation - TRUTH.translation) < np.linalg.norm(
        plain.translation - TRUTH.translation
    )


def test_unknown_times_and_no_attitudes_reduce_to_weighted_sim3() -> None:
    data = _flights(np.random.default_rng(6))
    y, _ = _measure(data)
    y = y + np.random.default_rng(7).normal(0.0, 0.5, y.shape)
    data = {**data, "times": np.full(len(y), np.nan)}
    result = _fit(data, y, None)
    plain = umeyama(data["x"], y, with_scale=True)  # isotropic equal weights: the same estimator
    assert np.allclose(result.transform.matrix, plain.matrix, atol=1e-8)
    assert not result.attitude_inliers.any()
    summary = result.summary()
    assert summary["attitude_frames"] == 0 and summary["position_frames"] == len(y)


@pytest.mark.parametrize(
    "options",
    [
        {"gps_correlation_time_s": -1.0},
        {"yaw_bias_sigma_deg": float("nan")},
        {"yaw_noise_sigma_deg": 0.0},
        {"outlier_sigmas": 0.0},
        {"max_iterations": 0},
    ],
)
def test_options_are_validated(options: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        GeoRegistrationOptions(**options)  # type: ignore[arg-type]


def test_inputs_are_validated() -> None:
    data = _flights(np.random.default_rng(8), flights=1, frames=5)
    y, m = _measure(data)
    with pytest.raises(ValueError, match="at least 3"):
        _fit({k: v[:2] for k, v in data.items()}, y[:2], m[:2])
    with pytest.raises(ValueError, match="positive definite"):
        georegister(data["x"], y, np.zeros((5, 3, 3)), list(data["groups"]), data["times"])
    with pytest.raises(ValueError, match="one entry per frame"):
        georegister(data["x"], y, np.broadcast_to(np.eye(3), (5, 3, 3)), ["a"], data["times"])


def test_a_straight_flight_is_oriented_by_its_attitudes() -> None:
    """Collinear centres leave the roll about the line to the attitudes; without them it is an error."""
    rng = np.random.default_rng(9)
    x = np.stack([np.linspace(-30, 30, 25), np.zeros(25), np.full(25, 12.0)], axis=1)
    q = Rotation.random(25, random_state=10).as_matrix()
    data = {"x": x, "q": q, "groups": np.array(["line"] * 25), "times": np.arange(25.0)}
    y, m = _measure(data)
    y = y + 0.2 * rng.standard_normal(y.shape)
    result = _fit(data, y, m, sigma_m=0.2)
    # one flight: its bias and the rotation are told apart only by the bias prior (0.5 deg tilt, 2 deg yaw)
    error = geodesic_angle_deg(result.transform.rotation, TRUTH.rotation)
    assert error < 3 * result.rotation_sigma_deg and result.rotation_sigma_deg < 1.0
    with pytest.raises(ValueError, match="collinear"):
        _fit(data, y, None, sigma_m=0.2)


def test_frames_with_a_gimbal_yaw_half_a_turn_off_are_dropped() -> None:
    """Like the real Phantom 3 photos whose gimbal yaw is 178 degrees off what the images show."""
    data = _flights(np.random.default_rng(11), flights=1, frames=24)
    y, m = _measure(data)
    y = y + 0.5 * np.random.default_rng(12).standard_normal(y.shape)
    off = np.zeros(len(y), dtype=bool)
    off[8:14] = True
    m = m.copy()
    m[off] = Rotation.from_euler("z", 178.0, degrees=True).as_matrix() @ m[off]
    result = _fit(data, y, m, sigma_m=0.5)
    assert np.array_equal(result.attitude_inliers, ~off)
    assert result.rejected_attitude_groups == []
    assert geodesic_angle_deg(result.transform.rotation, TRUTH.rotation) < 3 * result.rotation_sigma_deg
