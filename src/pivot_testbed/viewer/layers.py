"""The data the viewer draws, as plain arrays: poses per trajectory, colours, budgets, segments, frame details.

World frame: the scene's East-North-Up world in metres; poses are `world_from_cam` with OpenCV camera
axes (x right, y down, z forward), which is also how viser draws frustums. Nothing here imports viser:
`viewer.app` hands these arrays over as they are.

Choices (documented because every consumer of unregistered frames must state one):
- a frame without an optimized pose (COLMAP did not register it) gets a measured frustum only, no
  optimized frustum, no measured -> optimized segment, and the "unregistered" colour in error modes;
- per-frame errors are measured against optimized (`compared` = measured, `reference` = optimized): the
  stored `Frame.errors` when it is of that pair, otherwise computed from the two poses;
- budgets are deterministic: the same scene and budget always show the same frames and points.
"""

from __future__ import annotations

import colorsys
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import matplotlib
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from pivot_testbed.geometry.dji import dji_angles_from_rotation
from pivot_testbed.geometry.errors import POSE_ERROR_FIELDS, pose_errors
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.model import Frame, PoseErrors, Trajectory

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
ColorArray = NDArray[np.uint8]
Rgb = tuple[int, int, int]

UNREGISTERED_RGB: Rgb = (150, 150, 150)
"""Colour of frames that have no error to show (unregistered, or no measured pose) in the error modes."""
TRUE_POSE_RGB: Rgb = (25, 25, 25)
"""Colour of the true-pose (synthetic ground truth) frustums, in every mode."""
DEFAULT_VERTICAL_FOV_DEG = 60.0
"""Vertical field of view drawn for a trajectory without any intrinsics (degrees)."""
ERROR_COLORMAP = "viridis"
ERROR_SCALE_PERCENTILE = 95.0
"""The error colour scale ends at this percentile of the scene's errors; larger errors are clipped."""

_TAB10: tuple[Rgb, ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)


class ColorMode(StrEnum):
    """What the frustum and segment colours mean."""

    TRAJECTORY = "trajectory"
    TRANSLATION_ERROR = "translation error"
    ROTATION_ERROR = "rotation error"


LAYER_INTRINSICS: dict[PoseSource, tuple[IntrinsicsSource, ...]] = {
    PoseSource.OPTIMIZED: (IntrinsicsSource.OPTIMIZED, IntrinsicsSource.CALIBRATED, IntrinsicsSource.TRUE),
    PoseSource.MEASURED: (IntrinsicsSource.CALIBRATED, IntrinsicsSource.OPTIMIZED, IntrinsicsSource.TRUE),
    PoseSource.TRUE: (IntrinsicsSource.TRUE, IntrinsicsSource.CALIBRATED, IntrinsicsSource.OPTIMIZED),
}
"""Which intrinsics shape each pose layer's frustums, first available wins."""


@dataclass(frozen=True, eq=False)
class TrajectoryPoses:
    """One trajectory's poses by source as (N, 4, 4) arrays (NaN where a frame lacks that source), with errors."""

    name: str
    frame_ids: tuple[str, ...]
    world_from_cam: dict[PoseSource, FloatArray]
    translation_error_m: FloatArray
    """(N,) measured-vs-optimized camera-centre distance, metres; NaN where a frame lacks either pose."""
    rotation_error_deg: FloatArray
    """(N,) measured-vs-optimized geodesic angle, degrees; NaN where a frame lacks either pose."""

    def __len__(self) -> int:
        return len(self.frame_ids)

    def has(self, source: PoseSource) -> BoolArray:
        """(N,) whether each frame has a pose of `source`."""
        return ~np.isnan(self.world_from_cam[source][:, 3, 3])

    @property
    def registered(self) -> BoolArray:
        return self.has(PoseSource.OPTIMIZED)

    def errors(self, mode: ColorMode) -> FloatArray:
        """The (N,) error that colours frames in an error `mode`."""
        if mode is ColorMode.TRANSLATION_ERROR:
            return self.translation_error_m
        if mode is ColorMode.ROTATION_ERROR:
            return self.rotation_error_deg
        raise ValueError(f"colour mode {mode.value!r} is not an error mode")


def _stored_errors(frame: Frame) -> PoseErrors | None:
    errors = frame.errors
    if errors is not None and errors.reference is PoseSource.OPTIMIZED and errors.compared is PoseSource.MEASURED:
        return errors
    return None


def trajectory_poses(trajectory: Trajectory) -> TrajectoryPoses:
    """Stack a trajectory's poses by source and its measured-vs-optimized errors, in capture order."""
    n = len(trajectory.frames)
    stacks = {source: np.full((n, 4, 4), np.nan) for source in PoseSource}
    for i, frame in enumerate(trajectory.frames):
        for source, pose in frame.poses.items():
            stacks[source][i] = pose.matrix
    translation = np.full(n, np.nan)
    rotation = np.full(n, np.nan)
    both = ~np.isnan(stacks[PoseSource.MEASURED][:, 3, 3]) & ~np.isnan(stacks[PoseSource.OPTIMIZED][:, 3, 3])
    if both.any():
        computed = pose_errors(stacks[PoseSource.MEASURED][both], stacks[PoseSource.OPTIMIZED][both])
        translation[both] = computed.translation_m
        rotation[both] = computed.rotation_deg
    for i, frame in enumerate(trajectory.frames):
        stored = _stored_errors(frame)
        if stored is not None:
            translation[i], rotation[i] = stored.translation_m, stored.rotation_deg
        elif any(pose.rotation_unknown for pose in frame.poses.values()):
            rotation[i] = np.nan  # a position-only pose: its rotation is a placeholder
    return TrajectoryPoses(
        name=trajectory.name,
        frame_ids=tuple(f.id for f in trajectory.frames),
        world_from_cam=stacks,
        translation_error_m=translation,
        rotation_error_deg=rotation,
    )


# Colours.


def default_trajectory_colors(names: Sequence[str]) -> dict[str, Rgb]:
    """A distinct colour per trajectory, by position: matplotlib's tab10, then golden-ratio hues."""
    colors: dict[str, Rgb] = {}
    for i, name in enumerate(names):
        if i < len(_TAB10):
            colors[name] = _TAB10[i]
        else:
            hue = (i * 0.618033988749895) % 1.0
            r, g, b = colorsys.hsv_to_rgb(hue, 0.75, 0.85)
            colors[name] = (round(r * 255), round(g * 255), round(b * 255))
    return colors


@dataclass(frozen=True)
class ErrorScale:
    """How an error maps to a colour: 0 to `vmax` (in `unit`) through `colormap`, clipped above."""

    mode: ColorMode
    vmax: float
    unit: str
    colormap: str = ERROR_COLORMAP

    def colors(self, values: FloatArray) -> ColorArray:
        """(N, 3) uint8 colours of (N,) errors; NaN (no error) gets `UNREGISTERED_RGB`."""
        values = np.asarray(values, dtype=np.float64)
        out = np.empty((len(values), 3), dtype=np.uint8)
        finite = np.isfinite(values)
        out[~finite] = UNREGISTERED_RGB
        if finite.any():
            fraction = np.clip(values[finite] / self.vmax, 0.0, 1.0)
            rgba = matplotlib.colormaps[self.colormap](fraction)
            out[finite] = np.round(rgba[:, :3] * 255.0).astype(np.uint8)
        return out


def error_scale(trajectories: Sequence[TrajectoryPoses], mode: ColorMode) -> ErrorScale | None:
    """The scene-wide scale of an error mode (ends at `ERROR_SCALE_PERCENTILE`); None if no frame has an error."""
    values = np.concatenate([t.errors(mode) for t in trajectories]) if trajectories else np.zeros(0)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return None
    top = float(np.percentile(values, ERROR_SCALE_PERCENTILE))
    vmax = top if top > 0 else max(float(values.max()), 1e-9)
    return ErrorScale(mode=mode, vmax=vmax, unit="m" if mode is ColorMode.TRANSLATION_ERROR else "deg")


def frame_colors(
    poses: TrajectoryPoses, frame_indices: IntArray, mode: ColorMode, trajectory_rgb: Rgb, scale: ErrorScale | None
) -> ColorArray:
    """(M, 3) uint8 colours of the frames `frame_indices` of one trajectory under `mode`."""
    if mode is ColorMode.TRAJECTORY:
        return np.tile(np.asarray(trajectory_rgb, dtype=np.uint8), (len(frame_indices), 1))
    values = poses.errors(mode)[frame_indices]
    if scale is None:
        return np.tile(np.asarray(UNREGISTERED_RGB, dtype=np.uint8), (len(frame_indices), 1))
    return scale.colors(values)


# Budgets.


def allocate_budget(counts: Sequence[int], budget: int) -> list[int]:
    """Split `budget` items over groups of `counts` items: proportionally (largest remainder), never above a count.

    Every non-empty group gets at least one item while the budget allows; ties go to the earlier group,
    so the result is deterministic.
    """
    if budget < 0:
        raise ValueError(f"budget must be >= 0, got {budget}")
    counts_array = np.asarray(counts, dtype=np.int64)
    total = int(counts_array.sum())
    if budget >= total:
        return [int(c) for c in counts_array]
    exact = counts_array * (budget / total)
    nonempty = counts_array > 0
    least = nonempty.astype(np.int64) if budget >= int(nonempty.sum()) else np.zeros_like(counts_array)
    shares = np.maximum(np.floor(exact).astype(np.int64), least)
    remainders = exact - shares
    while int(shares.sum()) > budget:  # the minimum of one overshot: take back where it is least deserved
        index = int(np.argmin(np.where(shares > least, remainders, np.inf)))
        shares[index] -= 1
        remainders[index] += 1.0
    left = budget - int(shares.sum())
    for index in np.argsort(-remainders, kind="stable")[:left]:
        shares[index] += 1
    return [int(s) for s in shares]


def evenly_spaced(count: int, keep: int) -> IntArray:
    """`keep` indices of range(count) spread evenly in capture order (floor(i * count / keep)), starting at 0."""
    if keep >= count:
        return np.arange(count, dtype=np.int64)
    return (np.arange(keep, dtype=np.int64) * count) // max(keep, 1)


def frustum_selection(counts: Sequence[int], budget: int) -> list[IntArray]:
    """For each trajectory, the frame indices that get frustums under a scene-wide frame budget."""
    return [evenly_spaced(count, share) for count, share in zip(counts, allocate_budget(counts, budget), strict=True)]


def point_subset(count: int, budget: int, seed: int = 0) -> IntArray:
    """Sorted indices of at most `budget` of `count` points: a seeded uniform sample, nested across budgets.

    The sample for a budget is the prefix of one fixed permutation, so raising the budget only adds points.
    """
    if budget < 0:
        raise ValueError(f"point budget must be >= 0, got {budget}")
    if budget >= count:
        return np.arange(count, dtype=np.int64)
    permutation = np.random.default_rng(seed).permutation(count)
    return np.sort(permutation[:budget]).astype(np.int64)


# Geometry of the layers.


FRUSTUM_SIDES = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]], dtype=np.int64)
"""The four side triangles of a frustum, indices into its `frustum_vertices` (apex 0, then the corners)."""
FRUSTUM_EDGES = np.array([[0, 1], [0, 2], [0, 3], [0, 4], [1, 2], [2, 3], [3, 4], [4, 1]], dtype=np.int64)
"""The eight edges of a frustum's wireframe, indices into its `frustum_vertices`."""


@dataclass(frozen=True, eq=False)
class FrustumInstances:
    """The frustums of one pose layer: which frames, and their world-from-camera rotation and centre."""

    frame_indices: IntArray
    """(M,) indices into the trajectory's frames."""
    wxyz: FloatArray
    """(M, 4) world-from-camera rotations as unit quaternions, scalar first."""
    positions_m: FloatArray
    """(M, 3) camera centres in the world (ENU, metres)."""
    rotations: FloatArray
    """(M, 3, 3) world-from-camera rotations."""

    def __len__(self) -> int:
        return len(self.frame_indices)


def frustum_instances(poses: TrajectoryPoses, source: PoseSource, selection: IntArray) -> FrustumInstances:
    """The frames of `selection` that have a `source` pose, with their rotations and centres."""
    chosen = selection[poses.has(source)[selection]]
    matrices = poses.world_from_cam[source][chosen]
    rotations = matrices[:, :3, :3]
    wxyz = Rotation.from_matrix(rotations).as_quat(scalar_first=True) if len(chosen) else np.zeros((0, 4))
    return FrustumInstances(chosen, wxyz, matrices[:, :3, 3].copy(), rotations.copy())


def correction_segments(poses: TrajectoryPoses, selection: IntArray) -> tuple[IntArray, FloatArray]:
    """Segments from each selected frame's measured centre to its optimized centre (metres).

    Only frames with both poses (registered frames with a measured pose) get one. Returns the frame
    indices (M,) and the segments (M, 2, 3), start = measured.
    """
    both = poses.has(PoseSource.MEASURED) & poses.has(PoseSource.OPTIMIZED)
    chosen = selection[both[selection]]
    measured = poses.world_from_cam[PoseSource.MEASURED][chosen, :3, 3]
    optimized = poses.world_from_cam[PoseSource.OPTIMIZED][chosen, :3, 3]
    return chosen, np.stack([measured, optimized], axis=1).reshape(-1, 2, 3)


@dataclass(frozen=True)
class FrustumShape:
    """A frustum at unit depth in the OpenCV camera frame, from a trajectory's intrinsics."""

    corners_cam: FloatArray
    """(4, 3) image corners at depth 1: top-left, top-right, bottom-right, bottom-left (pixel corners)."""
    vertical_fov_rad: float
    aspect: float
    """Width over height."""
    intrinsics_source: IntrinsicsSource | None
    """Whose intrinsics shaped it; None when the trajectory has none (`DEFAULT_VERTICAL_FOV_DEG` is used)."""

    def mesh(self) -> tuple[FloatArray, NDArray[np.uint32]]:
        """Vertices (5, 3) (apex, then the corners) and the four side faces (4, 3); the image plane is open."""
        vertices = np.vstack([np.zeros((1, 3)), self.corners_cam])
        return vertices, FRUSTUM_SIDES.astype(np.uint32)


def frustum_shape(trajectory: Trajectory, source: PoseSource) -> FrustumShape:
    """The frustum of `source` poses of a trajectory, from the first intrinsics of `LAYER_INTRINSICS`."""
    for intrinsics_source in LAYER_INTRINSICS[source]:
        intrinsics = trajectory.intrinsics.get(intrinsics_source)
        if intrinsics is None:
            continue
        w, h = float(intrinsics.width), float(intrinsics.height)
        u = (np.array([0.0, w, w, 0.0]) - intrinsics.cx) / intrinsics.fx
        v = (np.array([0.0, 0.0, h, h]) - intrinsics.cy) / intrinsics.fy
        return FrustumShape(
            corners_cam=np.stack([u, v, np.ones(4)], axis=1),
            vertical_fov_rad=float(np.radians(intrinsics.field_of_view_deg()[1])),
            aspect=w / h,
            intrinsics_source=intrinsics_source,
        )
    width, height = trajectory.metadata.resolution
    aspect = width / height
    half_v = np.tan(np.radians(DEFAULT_VERTICAL_FOV_DEG) / 2.0)
    u = np.array([-1.0, 1.0, 1.0, -1.0]) * half_v * aspect
    v = np.array([-1.0, -1.0, 1.0, 1.0]) * half_v
    return FrustumShape(np.stack([u, v, np.ones(4)], axis=1), float(np.radians(DEFAULT_VERTICAL_FOV_DEG)), aspect, None)


def image_quads(instances: FrustumInstances, shape: FrustumShape, depth_m: float) -> FloatArray:
    """(M, 4, 3) world corners of each frustum's image plane at `depth_m` (where its thumbnail is drawn)."""
    corners = shape.corners_cam * depth_m
    return np.einsum("mij,kj->mki", instances.rotations, corners) + instances.positions_m[:, None, :]


def frustum_vertices(instances: FrustumInstances, shape: FrustumShape, depth_m: float) -> FloatArray:
    """(M, 5, 3) world vertices of each frustum `depth_m` deep: the camera centre, then the image-plane corners."""
    return np.concatenate([instances.positions_m[:, None, :], image_quads(instances, shape, depth_m)], axis=1)


def _ray_hits(origin: FloatArray, direction: FloatArray, v0: FloatArray, v1: FloatArray, v2: FloatArray) -> FloatArray:
    """Ray parameter of the hit on each of M triangles (Moller-Trumbore), inf where the ray misses."""
    e1, e2 = v1 - v0, v2 - v0
    p = np.cross(direction, e2)
    det = np.einsum("mi,mi->m", e1, p)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - v0
    u = np.einsum("mi,mi->m", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ direction) * inv
    t = np.einsum("mi,mi->m", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return np.where(hit, t, np.inf)


def pick_quad(ray_origin: Sequence[float], ray_direction: Sequence[float], quads: FloatArray) -> int | None:
    """Index of the nearest (M, 4, 3) quad a ray hits (two triangles each, Moller-Trumbore), or None."""
    if len(quads) == 0:
        return None
    origin = np.asarray(ray_origin, dtype=np.float64)
    direction = np.asarray(ray_direction, dtype=np.float64)
    best = np.minimum(
        _ray_hits(origin, direction, quads[:, 0], quads[:, 1], quads[:, 2]),
        _ray_hits(origin, direction, quads[:, 0], quads[:, 2], quads[:, 3]),
    )
    index = int(np.argmin(best))
    return index if np.isfinite(best[index]) else None


def _ray_segment_distances(origin: FloatArray, direction: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance between a ray and each of K segments a -> b ((K, 3) each)."""
    d = direction / max(float(np.linalg.norm(direction)), 1e-12)
    u = b - a
    uu = np.maximum(np.einsum("ki,ki->k", u, u), 1e-24)
    ud = u @ d
    w = a - origin
    wd, uw = w @ d, np.einsum("ki,ki->k", u, w)
    denominator = uu - ud**2
    s = np.clip(np.where(denominator > 1e-12, (ud * wd - uw) / np.maximum(denominator, 1e-12), 0.0), 0.0, 1.0)
    t = np.maximum((w + s[:, None] * u) @ d, 0.0)
    s = np.clip(np.einsum("ki,ki->k", origin + t[:, None] * d - a, u) / uu, 0.0, 1.0)
    return np.asarray(np.linalg.norm(a + s[:, None] * u - (origin + t[:, None] * d), axis=1))


def pick_frustum(ray_origin: Sequence[float], ray_direction: Sequence[float], vertices: FloatArray) -> int | None:
    """Index of the (M, 5, 3) frustum a click ray picks, or None when there are none.

    The nearest frustum whose sides or image plane the ray passes through; if it passes through none
    (a click on a wireframe, which the browser hits within a tolerance), the one whose edges it passes
    closest to.
    """
    if len(vertices) == 0:
        return None
    origin = np.asarray(ray_origin, dtype=np.float64)
    direction = np.asarray(ray_direction, dtype=np.float64)
    triangles = [*FRUSTUM_SIDES, (1, 2, 3), (1, 3, 4)]
    best = np.min([_ray_hits(origin, direction, *(vertices[:, k] for k in tri)) for tri in triangles], axis=0)
    index = int(np.argmin(best))
    if np.isfinite(best[index]):
        return index
    edges = vertices[:, FRUSTUM_EDGES]  # (M, 8, 2, 3)
    distances = _ray_segment_distances(origin, direction, edges[:, :, 0].reshape(-1, 3), edges[:, :, 1].reshape(-1, 3))
    return int(np.argmin(distances.reshape(len(vertices), -1).min(axis=1)))


def camera_extent(trajectories: Sequence[TrajectoryPoses]) -> tuple[FloatArray, float]:
    """Centre (3,) and AABB diagonal (m) of every camera centre of every source; the origin and 0 if none."""
    centres = [t.world_from_cam[s][t.has(s), :3, 3] for t in trajectories for s in PoseSource]
    stacked = np.concatenate(centres) if centres else np.zeros((0, 3))
    if len(stacked) == 0:
        return np.zeros(3), 0.0
    low, high = stacked.min(axis=0), stacked.max(axis=0)
    return (low + high) / 2.0, float(np.linalg.norm(high - low))


# What a click shows.


def _pose_details(frame: Frame) -> dict[str, dict[str, Any]]:
    details: dict[str, dict[str, Any]] = {}
    for source in PoseSource:
        pose = frame.pose(source)
        if pose is None:
            continue
        yaw, pitch, roll = dji_angles_from_rotation(pose.rotation)
        details[source.value] = {
            "position_m": [float(x) for x in pose.position_m],
            "yaw_pitch_roll_deg": [float(yaw[0]), float(pitch[0]), float(roll[0])],
            "wxyz": [float(x) for x in Rotation.from_matrix(pose.rotation).as_quat(scalar_first=True)],
        }
    return details


POSITION_ERROR_FIELDS = ("translation_m", "horizontal_m", "vertical_m")
"""The pose errors a position-only pose (`Pose.rotation_unknown`) still has."""


def _error_details(frame: Frame) -> dict[str, Any] | None:
    stored = _stored_errors(frame)
    if stored is not None:
        return stored.model_dump(mode="json")
    measured, optimized = frame.pose(PoseSource.MEASURED), frame.pose(PoseSource.OPTIMIZED)
    if measured is None or optimized is None:
        return None
    errors = pose_errors(measured.matrix, optimized.matrix)
    values = {name: float(getattr(errors, name)[0]) for name in POSE_ERROR_FIELDS}
    if measured.rotation_unknown or optimized.rotation_unknown:  # a position-only pose: its rotation is a placeholder
        values = {name: value if name in POSITION_ERROR_FIELDS else math.nan for name, value in values.items()}
    return {
        "reference": PoseSource.OPTIMIZED.value,
        "compared": PoseSource.MEASURED.value,
        **{name: value if math.isfinite(value) else None for name, value in values.items()},
    }


def frame_details(frame: Frame) -> dict[str, Any]:
    """Everything the frame panel shows, as JSON-ready data: ids, time, raw readings, poses, errors."""
    index = frame.id.rsplit("/", 1)[1]
    return {
        "id": frame.id,
        "trajectory": frame.trajectory_name,
        "index": int(index),
        "image": frame.image,
        "timestamp": None if frame.timestamp is None else frame.timestamp.isoformat(),
        "source_file": frame.source_file,
        "source_index": frame.source_index,
        "source_time_s": frame.source_time_s,
        "registered": frame.registered,
        "raw": {} if frame.raw is None else frame.raw.model_dump(mode="json", exclude_none=True),
        "poses": _pose_details(frame),
        "errors": _error_details(frame),
    }
