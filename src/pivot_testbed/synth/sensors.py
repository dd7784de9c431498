"""The simulated DJI Mini 4 Pro's sensors: true and calibrated intrinsics, and what the device measures.

Intrinsics (COLMAP models and pixel convention, see `scene.model.Intrinsics`):

- `standard_fov`: `OPENCV` with mild barrel distortion and an 82 degree diagonal field of view (the
  Mini 4 Pro's 24 mm-equivalent lens); `wide_fov`: `OPENCV_FISHEYE`, 115 degrees diagonal. The field of
  view is that of the true rays through the image corners, so the focal length follows from the image
  diagonal and the distortion. Square pixels; the principal point is a little off the image centre.
- The *calibrated* record differs from the truth by one draw of a `CalibrationErrorModel` per
  calibration file (capture mode, aspect ratio, lens), like a physical calibration: a relative focal
  error, a principal point shift and perturbed distortion coefficients, and an RMS of a few pixels at
  4K scaled to the image width.

Measurements (`simulate_device`) are what the device WRITES, never poses: truth plus noise of a frozen
`NoiseModel`. Per flight (one trajectory) it draws constant biases (`FlightBiases`); along the flight it
samples, at whatever instants the files record:

- GPS: an Ornstein-Uhlenbeck error per ENU axis (stationary standard deviation `gps_horizontal_sigma_m`
  on east and north, `gps_vertical_sigma_m` on up, time constant `gps_time_constant_s`) plus white
  jitter per fix, added to the true camera centre before the conversion to latitude, longitude and
  ellipsoidal height. The antenna-to-camera lever arm is taken as zero.
- Barometer: relative altitude = true height above the take-off point + a constant offset per flight +
  white jitter.
- Gimbal: yaw = true yaw + compass bias per flight + white noise; pitch and roll = true + bias per
  flight + white noise.
- Aircraft body: yaw = true gimbal yaw + a body-to-camera offset per flight + the same compass bias +
  noise; pitch and roll follow the velocity in the body frame (nose down when flying forwards, right side
  down when flying right, `tilt_per_speed_deg` per m/s) + noise.

Units: metres, seconds, degrees (DJI angles: yaw clockwise from north, pitch -90 = nadir).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.geometry.geodesy import geodetic_from_enu
from pivot_testbed.geometry.rotations import wrap_deg
from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource, LensType
from pivot_testbed.scene.model import GeodeticOrigin, Intrinsics
from pivot_testbed.synth.trajectories import CameraStates

FloatArray = NDArray[np.float64]

V1_REFERENCE_WIDTH_PX = 3840
"""Image width (pixels) at which the v1 calibrations were made; pixel errors are stated at this width."""
_FULL_FRAME_DIAGONAL_MM = 43.27
_PHYSICAL_MM_PER_EQUIVALENT_MM = 6.72 / 24.0
"""Mini 4 Pro camera (FC8482): 6.72 mm physical focal length for 24 mm equivalent."""


@dataclass(frozen=True)
class LensProfile:
    """A lens of the simulated camera: model, diagonal field of view and distortion (normalized units)."""

    model: CameraModel
    diagonal_fov_deg: float
    distortion: tuple[float, ...]
    """The model's coefficients after cx, cy, in COLMAP order (OPENCV: k1 k2 p1 p2; fisheye: k1 k2 k3 k4)."""
    principal_offset: tuple[float, float]
    """(cx - width / 2) / width and (cy - height / 2) / height of the true principal point."""


LENS_PROFILES: dict[LensType, LensProfile] = {
    LensType.STANDARD_FOV: LensProfile(CameraModel.OPENCV, 82.0, (-0.045, 0.012, 0.0004, -0.0003), (0.003, -0.004)),
    LensType.WIDE_FOV: LensProfile(CameraModel.OPENCV_FISHEYE, 115.0, (0.03, -0.012, 0.002, -0.0003), (-0.002, 0.003)),
}


def _corner_radius(profile: LensProfile) -> float:
    """Distorted normalized radius (fisheye: distorted angle) of a ray at half the diagonal field of view."""
    half = math.radians(profile.diagonal_fov_deg) / 2.0
    if profile.model is CameraModel.OPENCV_FISHEYE:
        k1, k2, k3, k4 = profile.distortion
        t2 = half * half
        return half * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))
    k1, k2 = profile.distortion[:2]
    r = math.tan(half)
    r2 = r * r
    return r * (1.0 + r2 * (k1 + r2 * k2))


def true_intrinsics(lens_type: LensType, width: int, height: int) -> Intrinsics:
    """The true camera (source `true`) of a lens at an image size (pixels)."""
    profile = LENS_PROFILES[LensType(lens_type)]
    focal = math.hypot(width, height) / 2.0 / _corner_radius(profile)
    cx = width * (0.5 + profile.principal_offset[0])
    cy = height * (0.5 + profile.principal_offset[1])
    return Intrinsics(
        model=profile.model,
        width=width,
        height=height,
        params=[focal, focal, cx, cy, *profile.distortion],
        source=IntrinsicsSource.TRUE,
    )


def focal_length_35mm_mm(intrinsics: Intrinsics) -> float:
    """35 mm-equivalent focal length (mm) of a camera: 43.27 mm x focal / image diagonal (pixels)."""
    return _FULL_FRAME_DIAGONAL_MM * intrinsics.fx / math.hypot(intrinsics.width, intrinsics.height)


def physical_focal_length_mm(intrinsics: Intrinsics) -> float:
    """The physical focal length (mm) the Mini 4 Pro's EXIF states for this 35 mm equivalent."""
    return focal_length_35mm_mm(intrinsics) * _PHYSICAL_MM_PER_EQUIVALENT_MM


def _check_non_negative(record: Any) -> None:
    for field in fields(record):
        value = getattr(record, field.name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            raise ValueError(f"{type(record).__name__}.{field.name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class CalibrationErrorModel:
    """How far a physical calibration lies from the true camera (one draw per calibration file).

    The defaults are sized from v1's own files (`tests/data/pivot_v1`), which calibrate the same lens
    twice per lens type: the 16:9 photo mode is a crop of the 4:3 sensor, so after cropping and scaling
    the two calibrations should agree, and their differences are those of two independent draws (sigma
    times the square root of 2). Standard lens, 16:9 against 4:3: focal -1.09 %, principal point (-82, +8)
    px at 3840 wide, k1 -0.018, p1 +0.0015, p2 -0.0068; wide lens: focal +0.62 %, principal point
    (+1, +10) px. Hence focal 0.6 %, k1 0.013, p1/p2 0.0035. The principal point keeps 12 px: three of
    its four differences are 1-10 px, and COLMAP does not refine it, so the optimized poses absorb its
    error as a rotation of (error / focal) radians. The fisheye coefficients trade off against each
    other (k1 differs by 0.06 with k2..k4 compensating), so they are not used for the radial sigma, which
    both models share.
    """

    focal_rel_sigma: float = 0.006
    """Standard deviation of the relative focal length error (fx and fy share it, plus a tenth of it each)."""
    principal_point_sigma_px: float = 12.0
    """Standard deviation of the principal point error per axis, pixels at a 3840-pixel-wide image."""
    radial_sigma: float = 0.013
    """Standard deviation of the error of the first radial coefficient (OPENCV k1, fisheye k1); the next
    coefficients get half, a quarter ... of it."""
    tangential_sigma: float = 0.0035
    """Standard deviation of the error of p1 and p2 (OPENCV)."""
    rms_px: float = 5.0
    """Reprojection RMS the calibration reports, pixels at a 3840-pixel-wide image (v1: 4-6 px)."""

    def __post_init__(self) -> None:
        _check_non_negative(self)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def calibrated_intrinsics(truth: Intrinsics, error: CalibrationErrorModel, rng: np.random.Generator) -> Intrinsics:
    """A calibrated record (source `calibrated`, with `rms_px`) drawn about the true intrinsics."""
    scale = truth.width / V1_REFERENCE_WIDTH_PX
    focal_error = error.focal_rel_sigma * rng.standard_normal()
    fx = truth.fx * (1.0 + focal_error + 0.1 * error.focal_rel_sigma * rng.standard_normal())
    fy = truth.fy * (1.0 + focal_error + 0.1 * error.focal_rel_sigma * rng.standard_normal())
    cx, cy = np.array([truth.cx, truth.cy]) + error.principal_point_sigma_px * scale * rng.standard_normal(2)
    coefficients = list(truth.distortion.values())
    if truth.model is CameraModel.OPENCV:
        sigmas = [error.radial_sigma, error.radial_sigma / 2.0, error.tangential_sigma, error.tangential_sigma]
    else:
        sigmas = [error.radial_sigma / 2.0**k for k in range(len(coefficients))]
    distortion = [c + s * rng.standard_normal() for c, s in zip(coefficients, sigmas, strict=True)]
    return Intrinsics(
        model=truth.model,
        width=truth.width,
        height=truth.height,
        params=[float(fx), float(fy), float(cx), float(cy), *(float(d) for d in distortion)],
        source=IntrinsicsSource.CALIBRATED,
        rms_px=float(error.rms_px * scale * (1.0 + 0.1 * rng.standard_normal())),
    )


@dataclass(frozen=True)
class NoiseModel:
    """Measurement noise of the simulated aircraft (defaults: a consumer drone with plain GNSS).

    All standard deviations are of one axis / one angle; every field must be >= 0 (0 turns a term off).
    """

    gps_horizontal_sigma_m: float = 1.5
    """Stationary standard deviation of the slowly drifting GPS error, east and north each (metres)."""
    gps_vertical_sigma_m: float = 2.5
    """Stationary standard deviation of the slowly drifting GPS error, up (metres)."""
    gps_time_constant_s: float = 30.0
    """Correlation time of the drifting GPS error (Ornstein-Uhlenbeck), seconds."""
    gps_jitter_horizontal_m: float = 0.1
    """White noise per GPS fix, east and north each (metres)."""
    gps_jitter_vertical_m: float = 0.2
    """White noise per GPS fix, up (metres)."""
    baro_offset_sigma_m: float = 1.0
    """Standard deviation of the constant offset of the barometric relative altitude, per flight (metres)."""
    baro_jitter_m: float = 0.05
    """White noise of the barometric relative altitude (metres)."""
    yaw_bias_sigma_deg: float = 2.0
    """Standard deviation of the compass (yaw) bias per flight, shared by gimbal and aircraft yaw (degrees)."""
    gimbal_yaw_noise_deg: float = 0.3
    """White noise of the gimbal yaw (degrees)."""
    gimbal_tilt_bias_sigma_deg: float = 0.3
    """Standard deviation of the gimbal pitch and roll biases per flight (degrees)."""
    gimbal_tilt_noise_deg: float = 0.2
    """White noise of the gimbal pitch and roll (degrees)."""
    body_yaw_offset_sigma_deg: float = 3.0
    """Standard deviation of the aircraft body's yaw minus the camera's yaw, per flight (degrees)."""
    flight_attitude_noise_deg: float = 0.5
    """White noise of the aircraft yaw, pitch and roll (degrees)."""
    tilt_per_speed_deg: float = 1.5
    """Aircraft pitch/roll per m/s of forward/sideways speed (degrees per m/s); not a noise."""

    def __post_init__(self) -> None:
        _check_non_negative(self)
        if self.gps_time_constant_s == 0:
            raise ValueError("NoiseModel.gps_time_constant_s must be > 0")

    @property
    def gps_horizontal_total_sigma_m(self) -> float:
        """Standard deviation of the whole horizontal GPS error per axis (drift and jitter), metres."""
        return math.hypot(self.gps_horizontal_sigma_m, self.gps_jitter_horizontal_m)

    @property
    def gps_vertical_total_sigma_m(self) -> float:
        return math.hypot(self.gps_vertical_sigma_m, self.gps_jitter_vertical_m)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def noiseless() -> NoiseModel:
    """A `NoiseModel` with every noise term zero: the files carry the true values (to their precision)."""
    keep = ("gps_time_constant_s", "tilt_per_speed_deg")
    return NoiseModel(**{f.name: 0.0 for f in fields(NoiseModel) if f.name not in keep})


@dataclass(frozen=True)
class FlightBiases:
    """The constant errors of one flight (degrees, metres), drawn from a `NoiseModel`."""

    yaw_bias_deg: float
    gimbal_pitch_bias_deg: float
    gimbal_roll_bias_deg: float
    body_yaw_offset_deg: float
    baro_offset_m: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def draw_flight_biases(noise: NoiseModel, rng: np.random.Generator) -> FlightBiases:
    draws = rng.standard_normal(5)
    return FlightBiases(
        yaw_bias_deg=float(noise.yaw_bias_sigma_deg * draws[0]),
        gimbal_pitch_bias_deg=float(noise.gimbal_tilt_bias_sigma_deg * draws[1]),
        gimbal_roll_bias_deg=float(noise.gimbal_tilt_bias_sigma_deg * draws[2]),
        body_yaw_offset_deg=float(noise.body_yaw_offset_sigma_deg * draws[3]),
        baro_offset_m=float(noise.baro_offset_sigma_m * draws[4]),
    )


def ornstein_uhlenbeck(
    times_s: FloatArray, sigma: float, time_constant_s: float, rng: np.random.Generator
) -> FloatArray:
    """A stationary Ornstein-Uhlenbeck process (mean 0, standard deviation `sigma`) at increasing times.

    Exact discretization for any spacing: x_{k+1} = rho x_k + sigma sqrt(1 - rho^2) n_k with
    rho = exp(-dt / time_constant_s); the first value is drawn from the stationary distribution.
    """
    times = np.asarray(times_s, dtype=np.float64)
    if times.ndim != 1 or np.any(np.diff(times) < 0):
        raise ValueError("times_s must be a 1-D array of non-decreasing times")
    draws = rng.standard_normal(len(times))
    values = np.empty(len(times))
    if len(times) == 0:
        return values
    rho = np.exp(-np.diff(times) / time_constant_s)
    values[0] = sigma * draws[0]
    for k, r in enumerate(rho, start=1):
        values[k] = r * values[k - 1] + sigma * math.sqrt(1.0 - r * r) * draws[k]
    return values


def gps_error_enu_m(noise: NoiseModel, times_s: FloatArray, rng: np.random.Generator) -> FloatArray:
    """GPS position error (N, 3), ENU metres, at increasing times: drift (OU) plus white jitter per axis."""
    tau = noise.gps_time_constant_s
    sigmas = (noise.gps_horizontal_sigma_m, noise.gps_horizontal_sigma_m, noise.gps_vertical_sigma_m)
    jitters = np.array([noise.gps_jitter_horizontal_m, noise.gps_jitter_horizontal_m, noise.gps_jitter_vertical_m])
    drift = np.column_stack([ornstein_uhlenbeck(times_s, s, tau, rng) for s in sigmas])
    return drift + jitters * rng.standard_normal((len(times_s), 3))


@dataclass(frozen=True, eq=False)
class DeviceReadings:
    """What the aircraft reports at n instants (every array (n,), `position_error_enu_m` (n, 3)).

    Latitude/longitude WGS84 degrees; `absolute_altitude_m` is the ellipsoidal height the GPS reports
    (this simulated device has no geoid); `relative_altitude_m` the barometric height above take-off.
    `position_error_enu_m` is the GPS error that was added to the true camera centre.
    """

    latitude_deg: FloatArray
    longitude_deg: FloatArray
    absolute_altitude_m: FloatArray
    relative_altitude_m: FloatArray
    gimbal_yaw_deg: FloatArray
    gimbal_pitch_deg: FloatArray
    gimbal_roll_deg: FloatArray
    flight_yaw_deg: FloatArray
    flight_pitch_deg: FloatArray
    flight_roll_deg: FloatArray
    position_error_enu_m: FloatArray

    def row(self, index: int) -> dict[str, Any]:
        """The readings of one instant as plain floats (`position_error_enu_m` as a list)."""
        out: dict[str, Any] = {}
        for field in fields(self):
            value = getattr(self, field.name)[index]
            out[field.name] = [float(v) for v in value] if field.name == "position_error_enu_m" else float(value)
        return out


def simulate_device(
    states: CameraStates,
    take_off_enu_m: FloatArray,
    origin: GeodeticOrigin,
    noise: NoiseModel,
    biases: FlightBiases,
    rng: np.random.Generator,
) -> DeviceReadings:
    """The device's readings of one flight at the states' (non-decreasing) times, from the true camera.

    One GPS / attitude sample is drawn per instant, so every file that records the same instant reports
    the same value. `take_off_enu_m` (3,) is the take-off point (the barometer's zero); `origin` the
    geodetic origin of the ENU world.
    """
    n = len(states.times_s)
    position = states.position_enu_m
    error = gps_error_enu_m(noise, states.times_s, rng)
    latitude, longitude, height = geodetic_from_enu(position + error, origin)
    relative = position[:, 2] - take_off_enu_m[2] + biases.baro_offset_m + noise.baro_jitter_m * rng.standard_normal(n)
    gimbal_noise = rng.standard_normal((n, 3))
    gimbal_yaw = states.yaw_deg + biases.yaw_bias_deg + noise.gimbal_yaw_noise_deg * gimbal_noise[:, 0]
    gimbal_pitch = states.pitch_deg + biases.gimbal_pitch_bias_deg + noise.gimbal_tilt_noise_deg * gimbal_noise[:, 1]
    gimbal_roll = biases.gimbal_roll_bias_deg + noise.gimbal_tilt_noise_deg * gimbal_noise[:, 2]
    body_yaw = states.yaw_deg + biases.body_yaw_offset_deg
    heading = np.radians(body_yaw)
    velocity = states.velocity_enu_mps
    forward_speed = velocity[:, 0] * np.sin(heading) + velocity[:, 1] * np.cos(heading)
    right_speed = velocity[:, 0] * np.cos(heading) - velocity[:, 1] * np.sin(heading)
    flight_noise = noise.flight_attitude_noise_deg * rng.standard_normal((n, 3))
    return DeviceReadings(
        latitude_deg=latitude,
        longitude_deg=longitude,
        absolute_altitude_m=height,
        relative_altitude_m=np.asarray(relative, dtype=np.float64),
        gimbal_yaw_deg=wrap_deg(gimbal_yaw),
        gimbal_pitch_deg=np.asarray(gimbal_pitch, dtype=np.float64),
        gimbal_roll_deg=np.asarray(gimbal_roll, dtype=np.float64),
        flight_yaw_deg=wrap_deg(body_yaw + biases.yaw_bias_deg + flight_noise[:, 0]),
        flight_pitch_deg=-noise.tilt_per_speed_deg * forward_speed + flight_noise[:, 1],
        flight_roll_deg=noise.tilt_per_speed_deg * right_speed + flight_noise[:, 2],
        position_error_enu_m=error,
    )
