"""CPU ray-casting renderer for synthetic worlds (Embree).

`render(world, world_from_cam, intrinsics)` casts one ray per pixel centre (or `supersampling`² per
pixel) from the camera centre along the camera model's `pixel_rays`, rotated into the world. Rays go
straight to an Embree scene (embreex, the library under trimesh's `RayMeshIntersector`, without that
wrapper's per-call copies and re-normalization); Embree finds the first triangle in float32, and the
distance is then recomputed exactly in float64 from the triangle's plane. Poses are
`world_from_cam` 4x4 matrices with OpenCV camera axes (x right, y down, z forward) in the world's ENU
frame (metres); pixels follow COLMAP's convention (the top-left pixel's centre is (0.5, 0.5)). A hit is
shaded with `synth.textures.albedo` at the hit point, band-limited by the pixel's footprint there, and
lit by the world's sun (Lambert on the face normal, turned towards the camera; cast shadows by default)
plus ambient light; a miss shows the sky gradient. Pixels outside the distortion's monotonic range (no
ray) are black.

The result is deterministic: the same world, pose, intrinsics and options give identical bytes.
Optional realism (all off by default): an exposure gain, motion blur between two poses, and seeded
sensor noise. JPEG compression belongs to the writer, not here.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from pivot_testbed.geometry.camera import pixel_rays, scaled_intrinsics
from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.synth.textures import TextureTable, albedo
from pivot_testbed.synth.world import World

FloatArray = NDArray[np.float64]
Float32Array = NDArray[np.float32]
ImageArray = NDArray[np.uint8]

_SHADOW_OFFSET_M = 0.01
"""Distance off the surface at which shadow rays start (metres, plus 1e-4 of the camera distance)."""
_CHUNK_RAYS = 1 << 15
"""Rays shaded together: small enough for the temporaries to stay in cache (about 20% faster than whole frames)."""
_MIN_GRAZING_COSINE = 0.2
"""Incidence cosines below this count as this when sizing a pixel's footprint (limits the blur at grazing)."""


@dataclass(frozen=True)
class RenderOptions:
    """How to render a frame. Defaults: one ray per pixel, sun shadows, no exposure change, blur or noise."""

    supersampling: int = 1
    """Rays per pixel along each axis (2 = 2x2 = 4 rays, box-filtered); costs that factor squared in time."""
    shadows: bool = True
    """Cast shadows from the sun (one occlusion ray per lit hit, about 20% more time)."""
    exposure_gain: float = 1.0
    """Multiplies the rendered intensity before quantization to 8 bits (1 = the world's nominal exposure)."""
    motion_blur_samples: int = 1
    """Renders averaged at poses evenly spaced from `world_from_cam` to the `world_from_cam_end` given to
    `render` (both included; slerp on rotation); 1 = no motion blur."""
    noise_std_dn: float = 0.0
    """Sensor noise standard deviation at mid-grey (8-bit digital numbers); it scales with the square
    root of the signal (shot noise). 0 turns noise off."""
    noise_seed: int = 0
    """Seed of the sensor noise (vary it per frame for independent noise)."""

    def __post_init__(self) -> None:
        if self.supersampling < 1 or self.motion_blur_samples < 1:
            raise ValueError("supersampling and motion_blur_samples must be >= 1")
        if self.exposure_gain <= 0 or self.noise_std_dn < 0:
            raise ValueError("exposure_gain must be positive and noise_std_dn non-negative")


@dataclass(frozen=True, eq=False)
class _Prepared:
    """What the renderer derives from a world once: the Embree scene and the packed materials."""

    scene: Any
    """embreex `EmbreeScene` of the world mesh, in coordinates relative to `scene_origin` (float32)."""
    scene_origin: FloatArray
    table: TextureTable
    face_normals: FloatArray
    face_origin: FloatArray

    def first_hits(self, origin: FloatArray, directions: FloatArray) -> NDArray[np.int32]:
        """Index of the first triangle each ray (unit `directions`, (N, 3)) hits, -1 for a miss."""
        origins = np.empty((len(directions), 3), dtype=np.float32)
        origins[:] = (origin - self.scene_origin).astype(np.float32)
        return np.asarray(self.scene.run(origins, np.ascontiguousarray(directions, dtype=np.float32)))

    def occluded(self, points: FloatArray, direction: FloatArray) -> NDArray[np.bool_]:
        """Whether rays from `points` (N, 3) along the unit `direction` (3,) hit any triangle."""
        origins = (points - self.scene_origin).astype(np.float32)
        directions = np.empty_like(origins)
        directions[:] = direction.astype(np.float32)
        return np.asarray(self.scene.run(origins, directions, query="OCCLUDED")) >= 0


_prepared_cache: weakref.WeakKeyDictionary[World, _Prepared] = weakref.WeakKeyDictionary()


def _prepare(world: World) -> _Prepared:
    prepared = _prepared_cache.get(world)
    if prepared is None:
        vertices = np.asarray(world.mesh.vertices, dtype=np.float64)
        scene_origin = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
        scene = rtcore_scene.EmbreeScene()
        TriangleMesh(
            scene=scene,
            vertices=(vertices - scene_origin).astype(np.float32),
            indices=np.asarray(world.mesh.faces, dtype=np.int32),
        )
        prepared = _Prepared(
            scene=scene,
            scene_origin=scene_origin,
            table=TextureTable.from_materials(world.materials),
            face_normals=np.asarray(world.mesh.face_normals, dtype=np.float64),
            face_origin=np.asarray(world.mesh.triangles[:, 0], dtype=np.float64),
        )
        _prepared_cache[world] = prepared
    return prepared


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise dot products of (N, 3) arrays (einsum: far faster than matmul for 3-vectors)."""
    return np.asarray(np.einsum("ij,ij->i", a, b), dtype=np.float64)


def _pixel_angle(rays: FloatArray) -> FloatArray:
    """Angular size (radians) of each pixel, (H, W): the angle to the next ray along the row (or column)."""
    step_x = np.linalg.norm(np.diff(rays, axis=1), axis=2)
    step_y = np.linalg.norm(np.diff(rays, axis=0), axis=2)
    angle_x = np.concatenate([step_x, step_x[:, -1:]], axis=1)
    angle_y = np.concatenate([step_y, step_y[-1:, :]], axis=0)
    return np.asarray(np.nan_to_num(np.maximum(angle_x, angle_y), nan=0.0), dtype=np.float64)


def _sky(world: World, directions: FloatArray) -> Float32Array:
    lighting = world.lighting
    elevation = np.clip(directions[:, 2], 0.0, 1.0) ** 0.6
    zenith, horizon = np.asarray(lighting.sky_zenith), np.asarray(lighting.sky_horizon)
    return np.asarray(horizon + (zenith - horizon) * elevation[:, None], dtype=np.float32)


def _shade_rays(
    world: World, origin: FloatArray, directions: FloatArray, pixel_angle: FloatArray, shadows: bool
) -> tuple[Float32Array, FloatArray]:
    """Radiance (N, 3) and ray distance (N,) (inf for misses, NaN for missing rays) of world rays."""
    prepared = _prepare(world)
    n = len(directions)
    colour = np.zeros((n, 3), dtype=np.float32)
    distance = np.full(n, np.nan)
    has_ray = np.flatnonzero(np.isfinite(directions[:, 0]))
    d = directions[has_ray]
    triangle = prepared.first_hits(origin, d)
    hit = triangle >= 0
    miss_rows = has_ray[~hit]
    colour[miss_rows] = _sky(world, directions[miss_rows])
    distance[miss_rows] = np.inf

    rows, tri, d = has_ray[hit], triangle[hit], d[hit]
    normal = np.take(prepared.face_normals, tri, axis=0)
    facing = _dot(normal, d)
    # Exact distance to the hit triangle's plane in float64 (Embree works in float32).
    t = _dot(np.take(prepared.face_origin, tri, axis=0) - origin, normal) / np.where(facing == 0, 1e-12, facing)
    points = origin + t[:, None] * d
    normal = np.where(facing[:, None] > 0, -normal, normal)
    cosine = np.abs(facing)
    footprint = t * pixel_angle[rows] / np.maximum(cosine, _MIN_GRAZING_COSINE)
    axes = np.take(world.face_uv_axes, tri, axis=0)
    uv = np.column_stack([_dot(axes[:, 0], points), _dot(axes[:, 1], points)]) + np.take(
        world.face_uv_offset, tri, axis=0
    )
    surface = albedo(prepared.table, np.take(world.face_material, tri), uv, footprint)
    lighting = world.lighting
    sun_direction = np.asarray(lighting.sun_direction, dtype=np.float64)
    sun = np.maximum(np.einsum("ij,j->i", normal, sun_direction), 0.0)
    if shadows:
        lit = np.flatnonzero(sun > 0.0)
        # Start shadow rays off the surface by more than Embree's float32 resolution at the scene's scale.
        start = points[lit] + (_SHADOW_OFFSET_M + 1e-4 * t[lit])[:, None] * normal[lit]
        sun[lit[prepared.occluded(start, sun_direction)]] = 0.0
    sky_light = lighting.ambient * (0.85 + 0.15 * normal[:, 2])
    colour[rows] = surface * (sky_light + lighting.sun_intensity * sun).astype(np.float32)[:, None]
    distance[rows] = t
    return colour, distance


def _render_pose(
    world: World, world_from_cam: FloatArray, rays_cam: FloatArray, pixel_angle: FloatArray, shadows: bool
) -> tuple[Float32Array, FloatArray]:
    """Radiance (H, W, 3) and z-depth (H, W) for one pose (depth: inf for sky, NaN where no ray)."""
    height, width, _ = rays_cam.shape
    flat = rays_cam.reshape(-1, 3)
    rotation, origin = world_from_cam[:3, :3], world_from_cam[:3, 3]
    directions = np.einsum("ij,kj->ik", flat, rotation)
    angle = pixel_angle.ravel()
    colour = np.empty((len(flat), 3), dtype=np.float32)
    distance = np.empty(len(flat))
    for begin in range(0, len(flat), _CHUNK_RAYS):
        chunk = slice(begin, begin + _CHUNK_RAYS)
        colour[chunk], distance[chunk] = _shade_rays(world, origin, directions[chunk], angle[chunk], shadows)
    depth = distance * flat[:, 2]
    return colour.reshape(height, width, 3), depth.reshape(height, width)


def _sub_poses(start: FloatArray, end: FloatArray, count: int) -> list[FloatArray]:
    """`count` poses evenly spaced from `start` to `end` (slerp on rotation, linear on position)."""
    fractions = np.linspace(0.0, 1.0, count)
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([start[:3, :3], end[:3, :3]])))
    rotations = slerp(fractions).as_matrix()
    poses = []
    for fraction, rotation in zip(fractions, rotations, strict=True):
        pose = np.eye(4)
        pose[:3, :3] = rotation
        pose[:3, 3] = (1.0 - fraction) * start[:3, 3] + fraction * end[:3, 3]
        poses.append(pose)
    return poses


def _as_pose(pose: NDArray[np.floating[Any]], name: str) -> FloatArray:
    matrix = np.asarray(pose, dtype=np.float64)
    if matrix.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 matrix, got shape {matrix.shape}")
    return matrix


def render_with_depth(
    world: World,
    world_from_cam: NDArray[np.floating[Any]],
    intrinsics: Intrinsics,
    options: RenderOptions | None = None,
    world_from_cam_end: NDArray[np.floating[Any]] | None = None,
) -> tuple[ImageArray, NDArray[np.float32]]:
    """Render an image (H, W, 3) uint8 and its z-depth (H, W) float32 in metres along the camera's z axis.

    Depth is inf for sky and NaN where the camera model has no ray; with supersampling it is the nearest
    sub-sample of each pixel, and with motion blur that of the first pose (`world_from_cam`).
    `world_from_cam_end` is the pose at the end of the exposure, required (and only used) when
    `options.motion_blur_samples > 1`.
    """
    options = options or RenderOptions()
    start = _as_pose(world_from_cam, "world_from_cam")
    if options.motion_blur_samples > 1:
        if world_from_cam_end is None:
            raise ValueError("motion blur needs world_from_cam_end (the pose at the end of the exposure)")
        poses = _sub_poses(start, _as_pose(world_from_cam_end, "world_from_cam_end"), options.motion_blur_samples)
    else:
        poses = [start]
    s = options.supersampling
    sampled = scaled_intrinsics(intrinsics, s) if s > 1 else intrinsics
    rays = pixel_rays(sampled)
    angle = _pixel_angle(rays)
    radiance, depth = _render_pose(world, poses[0], rays, angle, options.shadows)
    for pose in poses[1:]:
        radiance += _render_pose(world, pose, rays, angle, options.shadows)[0]
    radiance /= np.float32(len(poses))
    h, w = intrinsics.height, intrinsics.width
    if s > 1:
        radiance = radiance.reshape(h, s, w, s, 3).mean(axis=(1, 3))
        depth = np.fmin.reduce(np.fmin.reduce(depth.reshape(h, s, w, s), axis=3), axis=1)
    value = radiance * np.float32(255.0 * options.exposure_gain)
    if options.noise_std_dn > 0:
        rng = np.random.default_rng(options.noise_seed)
        sigma = options.noise_std_dn * np.sqrt(np.maximum(value, 1.0) / 128.0)
        value = value + (sigma * rng.standard_normal(value.shape)).astype(np.float32)
    image = np.clip(np.rint(value), 0, 255).astype(np.uint8)
    return image, depth.astype(np.float32)


def render(
    world: World,
    world_from_cam: NDArray[np.floating[Any]],
    intrinsics: Intrinsics,
    options: RenderOptions | None = None,
    world_from_cam_end: NDArray[np.floating[Any]] | None = None,
) -> ImageArray:
    """Render the image (H, W, 3) uint8 that `intrinsics` sees from `world_from_cam` (see `render_with_depth`)."""
    image, _ = render_with_depth(world, world_from_cam, intrinsics, options, world_from_cam_end)
    return image
