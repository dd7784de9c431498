"""Geo-registration: the similarity that places an SfM model in the scene's ENU world.

COLMAP's pose-prior mapper already pulls the model towards the measured positions, treating each
position as an independent measurement. A drone's GNSS error is not independent from frame to frame: it
drifts slowly (tens of seconds), so the frames of one flight share most of their error and many frames
average out far less than their number suggests. And the positions are only half of what the device
measures: the gimbal attitude of every frame constrains the model's orientation too, and over a scene of
tens of metres it constrains it better than positions metres off do.

`georegister` estimates `world_from_model` (rotation, translation, scale) by generalized least squares
on both, with an explicit error model of the measurements:

- Position of frame i: ``y_i = s R x_i + t + e_i``, with ``e_i = L_i z_i`` (``L_i L_i^T`` = the stated
  covariance of the fix) and ``z`` a unit first-order Gauss-Markov (Ornstein-Uhlenbeck) process along
  each trajectory's capture times: ``corr(z_i, z_j) = exp(-|t_i - t_j| / tau)``, independent between
  trajectories. ``tau = 0`` (or unknown times) gives independent fixes: the covariance-weighted Sim3.
  The process is Markov, so its residuals are whitened exactly in O(N): ``w_i = (z_i - phi z_{i-1}) /
  sqrt(1 - phi^2)``, ``phi = exp(-dt / tau)``.
- Attitude of frame i (world_from_cam rotation), when used: ``log(M_i (R Q_i)^T) = b_k + n_i`` (the
  world-frame rotation vector between the measured and the placed model orientation; ENU, so the third
  component is the yaw error), with a constant bias ``b_k`` per trajectory (a compass / gimbal offset of
  one flight; prior ``N(0, diag(tilt_b^2, tilt_b^2, yaw_b^2))``) and white noise ``n_i`` (``diag(tilt_n^2,
  tilt_n^2, yaw_n^2)``; per frame where its source states an accuracy, `attitude_sigmas_deg`). The biases
  are estimated jointly (random effects), so one flight with a large compass error is discounted instead of
  dragging the whole model round. A position-only frame (`attitude_known` False) has no attitude term.

Both terms are linearized about the current estimate (rotation as a left perturbation, scale as its
logarithm) and solved by Gauss-Newton; the residuals are near-linear, so it converges in a few steps.
Outliers: a frame whose position lies more than `outlier_sigmas` (Mahalanobis, against its stated
covariance) from the fit is dropped from the position term; a frame whose attitude deviates from its
trajectory's bias by more than `outlier_sigmas` white-noise sigmas is dropped from the attitude term; a
trajectory whose estimated bias exceeds `outlier_sigmas` bias sigmas (a wrong yaw source, a gimbal
that reports nonsense) loses its attitude term entirely. The fit is then redone until nothing changes.

Frames, units: the model frame is whatever the SfM produced (here: near-ENU already); positions in
metres, angles in degrees at the interface, radians inside; rotations are world_from_cam (OpenCV
camera axes, as everywhere in the package).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from pivot_testbed.geometry.alignment import Similarity, umeyama

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

MAX_CORRELATION = 0.995
"""Cap on the correlation of consecutive fixes (frames at the same instant would make it 1 and the
whitening singular); equivalent to a white part of 1% of the variance."""
_MAX_OUTLIER_ROUNDS = 5


@dataclass(frozen=True)
class GeoRegistrationOptions:
    """The error model of the device's measurements, and how the fit treats them."""

    gps_correlation_time_s: float = 30.0
    """Correlation time of the GNSS position error (first-order Gauss-Markov), seconds. Consumer GNSS
    without RTK drifts over tens of seconds to minutes; 0 treats every fix as independent."""
    use_attitude: bool = True
    """Use the measured attitudes (DJI gimbal angles) to orient the model, jointly with the positions."""
    yaw_bias_sigma_deg: float = 2.0
    """1-sigma constant yaw (compass) error per trajectory, degrees."""
    tilt_bias_sigma_deg: float = 0.5
    """1-sigma constant tilt (gimbal pitch / roll) error per trajectory, degrees."""
    yaw_noise_sigma_deg: float = 0.5
    """1-sigma white yaw error per frame, degrees (includes the SfM's own per-image rotation error)."""
    tilt_noise_sigma_deg: float = 0.5
    """1-sigma white tilt error per frame, degrees."""
    with_scale: bool = True
    """Estimate a scale (Sim3); otherwise a rigid transform."""
    outlier_sigmas: float = 5.0
    """Residual (in sigmas of its error model) beyond which a measurement is dropped."""
    max_iterations: int = 20
    """Gauss-Newton steps per fit."""

    def __post_init__(self) -> None:
        for name in (
            "gps_correlation_time_s",
            "yaw_bias_sigma_deg",
            "tilt_bias_sigma_deg",
            "yaw_noise_sigma_deg",
            "tilt_noise_sigma_deg",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"GeoRegistrationOptions.{name} must be a finite number >= 0, got {value!r}")
        for name in ("yaw_noise_sigma_deg", "tilt_noise_sigma_deg"):
            if self.use_attitude and getattr(self, name) <= 0:
                raise ValueError(f"GeoRegistrationOptions.{name} must be > 0 when attitudes are used")
        if not (np.isfinite(self.outlier_sigmas) and self.outlier_sigmas > 0):
            raise ValueError(f"GeoRegistrationOptions.outlier_sigmas must be > 0, got {self.outlier_sigmas!r}")
        if self.max_iterations < 1:
            raise ValueError(f"GeoRegistrationOptions.max_iterations must be >= 1, got {self.max_iterations!r}")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class GeoRegistration:
    """The estimate and what it rests on."""

    transform: Similarity
    """`world_from_model`: apply it to the model's points and poses."""
    position_inliers: BoolArray
    """(N,) frames whose position entered the fit."""
    attitude_inliers: BoolArray
    """(N,) frames whose attitude entered the fit (all False when attitudes are not used)."""
    attitude_biases_deg: dict[str, FloatArray] = field(default_factory=dict)
    """Estimated attitude bias per trajectory that kept its attitude term (world-frame rotation vector:
    east, north, up components; the last is the yaw error), degrees."""
    rejected_attitude_groups: list[str] = field(default_factory=list)
    """Trajectories whose attitude term was dropped as inconsistent."""
    rotation_sigma_deg: float = float("nan")
    """1-sigma of the estimated rotation (largest axis) under the error model, degrees."""
    translation_sigma_m: float = float("nan")
    """1-sigma of the estimated translation at the frames' centroid (largest axis) under the error model."""

    def summary(self) -> dict[str, Any]:
        """A JSON-ready record for provenance."""
        rotation_deg = float(np.degrees(np.linalg.norm(Rotation.from_matrix(self.transform.rotation).as_rotvec())))
        return {
            "world_from_model": [[float(v) for v in row] for row in self.transform.matrix],
            "rotation_deg": rotation_deg,
            "translation_m": [float(v) for v in self.transform.translation],
            "scale": float(self.transform.scale),
            "position_frames": int(self.position_inliers.sum()),
            "attitude_frames": int(self.attitude_inliers.sum()),
            "rejected_attitude_trajectories": list(self.rejected_attitude_groups),
            "attitude_biases_deg": {k: [float(x) for x in v] for k, v in self.attitude_biases_deg.items()},
            "rotation_sigma_deg": self.rotation_sigma_deg,
            "translation_sigma_m": self.translation_sigma_m,
        }


def _skew(v: FloatArray) -> FloatArray:
    """(N, 3) vectors -> (N, 3, 3) cross-product matrices."""
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _check_inputs(
    model_centres: FloatArray,
    measured_centres: FloatArray,
    covariances: FloatArray,
    groups: Sequence[str],
    times_s: FloatArray,
    model_rotations: FloatArray | None,
    measured_rotations: FloatArray | None,
) -> None:
    n = len(model_centres)
    if model_centres.shape != (n, 3) or measured_centres.shape != (n, 3):
        raise ValueError(f"centres must be (N, 3), got {model_centres.shape} and {measured_centres.shape}")
    if covariances.shape != (n, 3, 3):
        raise ValueError(f"covariances must be (N, 3, 3), got {covariances.shape}")
    if len(groups) != n or times_s.shape != (n,):
        raise ValueError("groups and times_s need one entry per frame")
    for rotations in (model_rotations, measured_rotations):
        if rotations is not None and rotations.shape != (n, 3, 3):
            raise ValueError(f"rotations must be (N, 3, 3), got {rotations.shape}")
    if not (np.all(np.isfinite(model_centres)) and np.all(np.isfinite(measured_centres))):
        raise ValueError("centres contain a non-finite value")
    if not np.all(np.linalg.eigvalsh(covariances) > 0):
        raise ValueError("every position covariance must be positive definite")


class _Problem:
    """The stacked, whitened linear system of one Gauss-Newton step."""

    def __init__(
        self,
        model_centres: FloatArray,
        measured_centres: FloatArray,
        covariances: FloatArray,
        groups: Sequence[str],
        times_s: FloatArray,
        model_rotations: FloatArray | None,
        measured_rotations: FloatArray | None,
        options: GeoRegistrationOptions,
        attitude_sigmas_deg: FloatArray | None = None,
    ) -> None:
        self.x = model_centres
        self.y = measured_centres
        self.inverse_factors = np.linalg.inv(np.linalg.cholesky(covariances))  # L_i^{-1}
        self.groups = list(groups)
        self.times = times_s
        self.q = model_rotations
        self.m = measured_rotations
        self.options = options
        self.names = sorted(set(self.groups))
        bias = np.radians([options.tilt_bias_sigma_deg, options.tilt_bias_sigma_deg, options.yaw_bias_sigma_deg])
        noise = np.radians([options.tilt_noise_sigma_deg, options.tilt_noise_sigma_deg, options.yaw_noise_sigma_deg])
        self.bias_sigma = bias
        # (N, 3) white attitude noise per frame (tilt, tilt, yaw; radians): the options', or the one stated
        self.noise_sigma = np.tile(noise, (len(model_centres), 1))
        if attitude_sigmas_deg is not None:
            stated = np.radians(attitude_sigmas_deg[:, [0, 0, 1]])
            self.noise_sigma = np.where(np.isfinite(stated), stated, self.noise_sigma)

    def attitude_residuals(self, rotation: FloatArray) -> FloatArray:
        """(N, 3) world-frame rotation vectors log(M_i (R Q_i)^T), radians."""
        assert self.q is not None and self.m is not None
        placed = rotation @ self.q
        return Rotation.from_matrix(self.m @ np.transpose(placed, (0, 2, 1))).as_rotvec()

    def _order(self, mask: BoolArray) -> list[tuple[str, NDArray[np.int64]]]:
        """Per trajectory, the masked frame indices in time order (capture order where times are unknown)."""
        out = []
        for name in self.names:
            idx = np.array([i for i, g in enumerate(self.groups) if g == name and mask[i]], dtype=np.int64)
            if len(idx):
                times = self.times[idx]
                if np.all(np.isfinite(times)):
                    idx = idx[np.argsort(times, kind="stable")]
                out.append((name, idx))
        return out

    def step(
        self,
        similarity: Similarity,
        biases: dict[str, FloatArray],
        position_mask: BoolArray,
        attitude_mask: BoolArray,
        attitude_groups: list[str],
    ) -> tuple[FloatArray, FloatArray, list[str]]:
        """Whitened residual vector and Jacobian (columns: rotation 3, translation 3, log-scale 1 if
        estimated, then 3 per attitude group)."""
        n_pose = 7 if self.options.with_scale else 6
        columns = n_pose + 3 * len(attitude_groups)
        rows_r: list[FloatArray] = []
        rows_j: list[FloatArray] = []
        placed = similarity.apply_points(self.x)  # s R x + t
        lever = placed - similarity.translation  # s R x
        residual = self.y - placed
        jacobian = np.zeros((len(self.x), 3, columns))
        jacobian[:, :, 0:3] = _skew(lever)  # d r / d theta  (r = y - exp(theta) s R x - t)
        jacobian[:, :, 3:6] = -np.eye(3)
        if self.options.with_scale:
            jacobian[:, :, 6] = -lever
        # whiten: z_i = L_i^{-1} r_i, then the Gauss-Markov innovations along each trajectory
        z = np.einsum("nij,nj->ni", self.inverse_factors, residual)
        jz = np.einsum("nij,njk->nik", self.inverse_factors, jacobian)
        tau = self.options.gps_correlation_time_s
        for _, idx in self._order(position_mask):
            dt = np.abs(np.diff(self.times[idx]))
            phi = np.exp(-dt / tau) if tau > 0 else np.zeros_like(dt)
            phi = np.minimum(np.where(np.isfinite(phi), phi, 0.0), MAX_CORRELATION)
            norm = np.sqrt(1.0 - phi * phi)
            rows_r += [z[idx[:1]], (z[idx[1:]] - phi[:, None] * z[idx[:-1]]) / norm[:, None]]
            rows_j += [jz[idx[:1]], (jz[idx[1:]] - phi[:, None, None] * jz[idx[:-1]]) / norm[:, None, None]]
        if attitude_groups:
            a = self.attitude_residuals(similarity.rotation)
            prior_weight = np.diag(1.0 / np.maximum(self.bias_sigma, 1e-12))
            groups = np.array(self.groups)
            for k, name in enumerate(attitude_groups):
                column = n_pose + 3 * k
                idx = np.flatnonzero((groups == name) & attitude_mask)
                rows_r.append((a[idx] - biases[name]) / self.noise_sigma[idx])
                weight = np.eye(3)[None] / self.noise_sigma[idx][:, :, None]  # row-wise 1 / sigma
                block = np.zeros((len(idx), 3, columns))
                block[:, :, 0:3] = -weight  # a(theta) ~ a - theta
                block[:, :, column : column + 3] = -weight
                rows_j.append(block)
                prior = np.zeros((1, 3, columns))
                prior[0, :, column : column + 3] = prior_weight
                rows_r.append((biases[name] * np.diag(prior_weight))[None])
                rows_j.append(prior)
        return np.concatenate(rows_r).reshape(-1), np.concatenate(rows_j).reshape(-1, columns), attitude_groups


def _apply_step(similarity: Similarity, delta: FloatArray, with_scale: bool) -> Similarity:
    """Left-multiplicative update R <- exp(dtheta) R, t <- t + dt, s <- s exp(ds): a placed point
    s R x + t moves to exp(ds) exp(dtheta) (s R x) + t + dt, as the Jacobian of `_Problem.step` assumes."""
    turn = Rotation.from_rotvec(delta[0:3]).as_matrix()
    growth = float(np.exp(delta[6])) if with_scale else 1.0
    return Similarity(
        rotation=turn @ similarity.rotation,
        translation=similarity.translation + delta[3:6],
        scale=similarity.scale * growth,
    )


def _fit(
    problem: _Problem,
    start: Similarity,
    position_mask: BoolArray,
    attitude_mask: BoolArray,
    attitude_groups: list[str],
) -> tuple[Similarity, dict[str, FloatArray], FloatArray]:
    options = problem.options
    similarity = start
    biases = {name: np.zeros(3) for name in attitude_groups}
    n_pose = 7 if options.with_scale else 6
    normal = np.eye(n_pose)
    for _ in range(options.max_iterations):
        residual, jacobian, names = problem.step(similarity, biases, position_mask, attitude_mask, attitude_groups)
        normal = jacobian.T @ jacobian
        gradient = jacobian.T @ residual
        if np.linalg.cond(normal) > 1e12:
            raise ValueError("geo-registration is degenerate: the frames do not fix the transform (collinear?)")
        delta = np.asarray(np.linalg.solve(normal, -gradient), dtype=np.float64)
        similarity = _apply_step(similarity, delta, options.with_scale)
        for k, name in enumerate(names):
            biases[name] = biases[name] + delta[n_pose + 3 * k : n_pose + 3 * k + 3]
        if np.linalg.norm(delta[0:3]) < 1e-10 and np.linalg.norm(delta[3:6]) < 1e-8:
            break
    covariance = np.asarray(np.linalg.pinv(normal)[:n_pose, :n_pose], dtype=np.float64)
    return similarity, biases, covariance


def georegister(
    model_centres: NDArray[np.floating[Any]],
    measured_centres: NDArray[np.floating[Any]],
    covariances_m2: NDArray[np.floating[Any]],
    groups: Sequence[str],
    times_s: NDArray[np.floating[Any]],
    model_rotations: NDArray[np.floating[Any]] | None = None,
    measured_rotations: NDArray[np.floating[Any]] | None = None,
    options: GeoRegistrationOptions | None = None,
    attitude_known: NDArray[np.bool_] | None = None,
    attitude_sigmas_deg: NDArray[np.floating[Any]] | None = None,
) -> GeoRegistration:
    """Estimate `world_from_model` from the frames' measured positions (and attitudes).

    Args:
        model_centres: (N, 3) camera centres in the model frame.
        measured_centres: (N, 3) measured camera centres in the world (ENU, metres).
        covariances_m2: (N, 3, 3) covariance of each measured centre (m^2), positive definite.
        groups: the trajectory of each frame (errors are correlated within one, independent across).
        times_s: (N,) capture time of each frame (seconds, any origin; NaN: unknown, then uncorrelated).
        model_rotations: (N, 3, 3) world_from_cam rotations in the model frame (for the attitude term).
        measured_rotations: (N, 3, 3) measured world_from_cam rotations (ENU), or None.
        options: the error model (default `GeoRegistrationOptions()`).
        attitude_known: (N,) False for a position-only frame (its measured rotation is a placeholder): it
            enters the position term only. None: every frame's attitude is a measurement.
        attitude_sigmas_deg: (N, 2) the 1-sigma white attitude noise each frame's source states (tilt, yaw;
            degrees), NaN where it states none (then the options' `tilt/yaw_noise_sigma_deg`). None: the
            options' for all.

    Raises:
        ValueError: fewer than 3 frames, malformed inputs, or a degenerate (collinear) configuration.
    """
    options = options or GeoRegistrationOptions()
    x = np.asarray(model_centres, dtype=np.float64)
    y = np.asarray(measured_centres, dtype=np.float64)
    cov = np.asarray(covariances_m2, dtype=np.float64)
    times = np.asarray(times_s, dtype=np.float64)
    q = None if model_rotations is None else np.asarray(model_rotations, dtype=np.float64)
    m = None if measured_rotations is None else np.asarray(measured_rotations, dtype=np.float64)
    _check_inputs(x, y, cov, groups, times, q, m)
    if len(x) < 3:
        raise ValueError(f"geo-registration needs at least 3 frames, got {len(x)}")
    known = np.ones(len(x), dtype=bool) if attitude_known is None else np.asarray(attitude_known, dtype=bool)
    sigmas = None if attitude_sigmas_deg is None else np.asarray(attitude_sigmas_deg, dtype=np.float64)
    if known.shape != (len(x),) or (sigmas is not None and sigmas.shape != (len(x), 2)):
        raise ValueError("attitude_known must be (N,) and attitude_sigmas_deg (N, 2)")
    if sigmas is not None and np.any(sigmas <= 0):
        raise ValueError("attitude_sigmas_deg must be > 0 (NaN where unknown)")
    use_attitude = options.use_attitude and q is not None and m is not None and bool(known.any())
    problem = _Problem(x, y, cov, groups, times, q, m, options, sigmas)

    start = _start(
        x,
        y,
        None if q is None else q[known],
        None if m is None else m[known],
        use_attitude,
        options.with_scale,
    )
    position_mask = np.ones(len(x), dtype=bool)
    attitude_mask = np.full(len(x), use_attitude) & known
    attitude_groups = sorted({g for g, keep in zip(groups, attitude_mask, strict=True) if keep})
    rejected: list[str] = []
    if attitude_groups:
        attitude_mask, rejected = _screen_attitudes(problem, start, attitude_mask)
        attitude_groups = [g for g in attitude_groups if g not in rejected]
    biases: dict[str, FloatArray] = {}
    similarity, covariance = start, np.full((7, 7), np.nan)
    for _ in range(_MAX_OUTLIER_ROUNDS):
        if position_mask.sum() < 3:
            raise ValueError("geo-registration: fewer than 3 frames left after outlier rejection")
        similarity, biases, covariance = _fit(problem, similarity, position_mask, attitude_mask, attitude_groups)
        # positions: Mahalanobis distance against the stated covariance
        residual = y - similarity.apply_points(x)
        distance = np.linalg.norm(np.einsum("nij,nj->ni", problem.inverse_factors, residual), axis=1)
        new_position = distance <= options.outlier_sigmas
        new_attitude = attitude_mask.copy()
        new_groups = list(attitude_groups)
        if attitude_groups:
            a = problem.attitude_residuals(similarity.rotation)
            for name in attitude_groups:
                if np.linalg.norm(biases[name] / np.maximum(problem.bias_sigma, 1e-12)) > options.outlier_sigmas:
                    new_groups.remove(name)
                    rejected.append(name)
                    new_attitude &= np.array([g != name for g in groups])
                    continue
                members = np.array([g == name for g in groups]) & attitude_mask
                deviation = np.linalg.norm((a - biases[name]) / problem.noise_sigma, axis=1)
                new_attitude[members] = deviation[members] <= options.outlier_sigmas
        unchanged = (
            np.array_equal(new_position, position_mask)
            and np.array_equal(new_attitude, attitude_mask)
            and new_groups == attitude_groups
        )
        position_mask, attitude_mask, attitude_groups = new_position, new_attitude, new_groups
        if unchanged:
            break
    rotation_sigma = float(np.degrees(np.sqrt(np.max(np.linalg.eigvalsh(covariance[0:3, 0:3])))))
    translation_sigma = _centroid_translation_sigma(similarity, covariance, x[position_mask])
    return GeoRegistration(
        transform=similarity,
        position_inliers=position_mask,
        attitude_inliers=attitude_mask,
        attitude_biases_deg={name: np.degrees(biases[name]) for name in attitude_groups if name in biases},
        rejected_attitude_groups=rejected,
        rotation_sigma_deg=rotation_sigma,
        translation_sigma_m=translation_sigma,
    )


def _screen_attitudes(problem: _Problem, start: Similarity, mask: BoolArray) -> tuple[BoolArray, list[str]]:
    """Gross attitude errors, before any fit: robust to the start's own rotation error.

    A frame is dropped when its residual lies more than `outlier_sigmas` white-noise sigmas from its
    trajectory's median residual (e.g. a gimbal yaw 180 degrees off); a trajectory when its median lies
    more than `outlier_sigmas` bias sigmas from the median over all trajectories (e.g. the wrong yaw).
    """
    options = problem.options
    a = problem.attitude_residuals(start.rotation)
    groups = np.array(problem.groups)
    out = mask.copy()
    medians = {}
    for name in sorted(set(groups[mask])):
        members = (groups == name) & mask
        medians[name] = np.median(a[members], axis=0)
        deviation = np.linalg.norm((a - medians[name]) / problem.noise_sigma, axis=1)
        out[members] = deviation[members] <= options.outlier_sigmas
    overall = np.median(np.array(list(medians.values())), axis=0)
    rejected = [
        name
        for name, median in medians.items()
        if np.linalg.norm((median - overall) / np.maximum(problem.bias_sigma, 1e-12)) > options.outlier_sigmas
    ]
    for name in rejected:
        out[groups == name] = False
    return out, rejected


def _start(
    x: FloatArray,
    y: FloatArray,
    q: FloatArray | None,
    m: FloatArray | None,
    use_attitude: bool,
    with_scale: bool,
) -> Similarity:
    """Plain Umeyama; for collinear centres (one straight flight) the mean attitude gives the rotation."""
    try:
        return umeyama(x, y, with_scale=with_scale)
    except ValueError:
        if not use_attitude or q is None or m is None:
            raise
    rotation = Rotation.from_matrix(m @ np.transpose(q, (0, 2, 1))).mean().as_matrix()
    spread_x = float(np.sqrt(np.mean(np.sum((x - x.mean(axis=0)) ** 2, axis=1))))
    spread_y = float(np.sqrt(np.mean(np.sum((y - y.mean(axis=0)) ** 2, axis=1))))
    scale = spread_y / spread_x if with_scale and spread_x > 0 else 1.0
    return Similarity(rotation, y.mean(axis=0) - scale * rotation @ x.mean(axis=0), scale)


def _centroid_translation_sigma(similarity: Similarity, covariance: FloatArray, centres: FloatArray) -> float:
    """1-sigma (largest axis) of where the frames' centroid lands, from the parameter covariance."""
    if not np.all(np.isfinite(covariance)) or len(centres) == 0:
        return float("nan")
    lever = similarity.apply_points(centres.mean(axis=0)) - similarity.translation
    jacobian = np.zeros((3, covariance.shape[0]))
    jacobian[:, 0:3] = -_skew(lever[None])[0]
    jacobian[:, 3:6] = np.eye(3)
    if covariance.shape[0] == 7:
        jacobian[:, 6] = lever
    return float(np.sqrt(np.max(np.linalg.eigvalsh(jacobian @ covariance @ jacobian.T))))
