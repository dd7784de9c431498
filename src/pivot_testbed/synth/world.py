"""A procedural outdoor world: terrain, buildings, a tower, walls, trees, crates and vehicles.

World frame: East-North-Up metres (z up), origin at the scene centre on the ground (`height_at(0, 0)
== 0`). The scene of interest spans `size_m` across (a disc of radius `size_m / 2` holds the objects);
the terrain extends to 1.25 `size_m` from the centre and rises into hills beyond the scene, so oblique
views see ground rather than the void. Everything is a single triangle mesh with one material per
triangle; each material belongs to one object, so no two objects share colours or texture coordinates.
`make_world(seed)` is deterministic: the same seed gives identical arrays.

Texture coordinates: each triangle has two tangent axes (`face_uv_axes`, unit vectors in the world) and
an offset (`face_uv_offset`, metres); a point p on it has (u, v) = (axes @ p) + offset. The terrain uses
east and north; other faces use the horizontal direction along the face (u, to the right seen from
outside) and the down-slope direction (v, downwards, as image rows). The offset is the material's random
offset plus a term that depends on the face plane, so every plane reads its own part of the
non-repeating texture domain of `synth.textures`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray

from pivot_testbed.synth.textures import Material, Surface, photo_size_px, value_noise

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_TERRAIN_CELLS = 150
"""Terrain grid cells along each axis (the spacing is 2.5 size_m / 150: 1 m for a 60 m scene)."""
_TERRAIN_HALF_EXTENT = 1.25
"""Half-width of the terrain, in units of size_m."""


class ObstacleKind(StrEnum):
    """What an obstacle is (buildings and the tower are what `World.buildings` lists)."""

    BUILDING = "building"
    TOWER = "tower"
    WALL = "wall"
    TREE = "tree"
    CRATE = "crate"
    VEHICLE = "vehicle"


@dataclass(frozen=True, eq=False)
class Obstacle:
    """An object standing on the terrain, as a vertical prism: convex footprint and height range (ENU m)."""

    name: str
    kind: ObstacleKind
    footprint_xy: FloatArray
    """(K, 2) corners of the convex footprint, counter-clockwise seen from above."""
    base_z: float
    top_z: float

    def outside_distance_m(self, xy: NDArray[np.floating[Any]]) -> FloatArray:
        """A lower bound on the horizontal distance from points (N, 2) to the footprint (<= 0 inside).

        It is the largest signed distance to an edge line: exact along the edges, smaller than the true
        distance near corners, so `distance > clearance` is a safe test for being clear.
        """
        points = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        start = self.footprint_xy
        edge = np.roll(start, -1, axis=0) - start
        outward = np.column_stack([edge[:, 1], -edge[:, 0]]) / np.linalg.norm(edge, axis=1, keepdims=True)
        offsets = np.einsum("nkj,kj->nk", points[:, None, :] - start[None, :, :], outward)
        return np.asarray(offsets.max(axis=1), dtype=np.float64)


@dataclass(frozen=True, eq=False)
class Terrain:
    """A heightfield on a regular grid, triangulated along the (i, j) -> (i + 1, j + 1) diagonals."""

    origin_xy: tuple[float, float]
    """East and north of grid vertex (0, 0) (metres)."""
    spacing_m: float
    heights_m: FloatArray
    """(rows, columns) heights; row i is north = origin_y + i spacing, column j east = origin_x + j spacing."""

    def height_at(self, x: NDArray[np.floating[Any]] | float, y: NDArray[np.floating[Any]] | float) -> FloatArray:
        """Terrain height (metres) at east `x`, north `y`, exactly on the mesh's triangles (clamped at the edge)."""
        x_arr, y_arr = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        rows, cols = self.heights_m.shape
        fx = np.clip((x_arr - self.origin_xy[0]) / self.spacing_m, 0.0, cols - 1.0)
        fy = np.clip((y_arr - self.origin_xy[1]) / self.spacing_m, 0.0, rows - 1.0)
        j = np.minimum(np.floor(fx).astype(np.int64), cols - 2)
        i = np.minimum(np.floor(fy).astype(np.int64), rows - 2)
        tx, ty = fx - j, fy - i
        h = self.heights_m
        ha, hb, hc, hd = h[i, j], h[i, j + 1], h[i + 1, j], h[i + 1, j + 1]
        lower = ha + tx * (hb - ha) + ty * (hd - hb)
        upper = ha + ty * (hc - ha) + tx * (hd - hc)
        return np.asarray(np.where(tx >= ty, lower, upper), dtype=np.float64)

    def mesh_arrays(self) -> tuple[FloatArray, IntArray]:
        """Vertices (V, 3) and counter-clockwise (up-facing) triangles (F, 3) of the heightfield."""
        rows, cols = self.heights_m.shape
        xs = self.origin_xy[0] + self.spacing_m * np.arange(cols)
        ys = self.origin_xy[1] + self.spacing_m * np.arange(rows)
        gx, gy = np.meshgrid(xs, ys)
        vertices = np.column_stack([gx.ravel(), gy.ravel(), self.heights_m.ravel()])
        index = np.arange(rows * cols).reshape(rows, cols)
        a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
        c, d = index[1:, :-1].ravel(), index[1:, 1:].ravel()
        faces = np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])])
        return vertices, faces


@dataclass(frozen=True)
class Lighting:
    """Sun and sky: a directional sun (Lambert) plus ambient light, and a sky gradient (display RGB)."""

    sun_direction: tuple[float, float, float]
    """Unit vector from the scene towards the sun (ENU)."""
    sun_intensity: float = 0.75
    """Brightness factor of a surface facing the sun squarely (relative to its albedo)."""
    ambient: float = 0.38
    """Brightness factor of the sky light (on horizontal faces; vertical ones get 85% of it)."""
    sky_zenith: tuple[float, float, float] = (0.36, 0.55, 0.84)
    sky_horizon: tuple[float, float, float] = (0.78, 0.84, 0.90)


@dataclass(frozen=True, eq=False)
class World:
    """A synthetic scene: one triangle mesh in ENU metres with per-triangle materials, and its layout."""

    seed: int
    size_m: float
    """Diameter of the scene of interest (metres); objects stand within `radius_m` of the centre."""
    mesh: trimesh.Trimesh = field(repr=False)
    face_material: IntArray = field(repr=False)
    """(F,) index into `materials` of each triangle."""
    face_uv_axes: FloatArray = field(repr=False)
    """(F, 2, 3) tangent axes (u, v) of each triangle's texture coordinates."""
    face_uv_offset: FloatArray = field(repr=False)
    """(F, 2) offset of each triangle's texture coordinates (metres)."""
    materials: tuple[Material, ...] = field(repr=False)
    obstacles: tuple[Obstacle, ...]
    terrain: Terrain = field(repr=False)
    lighting: Lighting

    @property
    def bounds(self) -> FloatArray:
        """(2, 3) axis-aligned bounds of the mesh (min, max), ENU metres."""
        return np.asarray(self.mesh.bounds, dtype=np.float64)

    @property
    def centre(self) -> FloatArray:
        """The scene centre on the ground, (3,): the world origin."""
        return np.array([0.0, 0.0, float(self.terrain.height_at(0.0, 0.0))])

    @property
    def radius_m(self) -> float:
        """Radius of the scene of interest (metres)."""
        return self.size_m / 2.0

    @property
    def buildings(self) -> tuple[Obstacle, ...]:
        """The buildings and the tower (what a flight must keep clear of)."""
        return tuple(o for o in self.obstacles if o.kind in (ObstacleKind.BUILDING, ObstacleKind.TOWER))

    def height_at(self, x: NDArray[np.floating[Any]] | float, y: NDArray[np.floating[Any]] | float) -> FloatArray:
        """Terrain height (metres) at east `x`, north `y` (the ground only, not objects on it)."""
        return self.terrain.height_at(x, y)

    def is_free(self, points: NDArray[np.floating[Any]], clearance_m: float = 2.0) -> BoolArray:
        """Whether points (N, 3) are at least `clearance_m` above the terrain and away from every obstacle.

        Obstacles are their prisms grown by `clearance_m` (conservatively near footprint corners).
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        free = p[:, 2] >= self.height_at(p[:, 0], p[:, 1]) + clearance_m
        for obstacle in self.obstacles:
            level = (p[:, 2] > obstacle.base_z - clearance_m) & (p[:, 2] < obstacle.top_z + clearance_m)
            near = obstacle.outside_distance_m(p[:, :2]) < clearance_m
            free &= ~(level & near)
        return free


# --- construction ---------------------------------------------------------------------------------------


class _MeshBuilder:
    """Accumulates triangles with their material and the axis used on horizontal faces."""

    def __init__(self) -> None:
        self.vertices: list[FloatArray] = []
        self.faces: list[IntArray] = []
        self.materials: list[IntArray] = []
        self.flat_axes: list[FloatArray] = []
        self.count = 0

    def add(self, vertices: FloatArray, faces: IntArray, material: int, yaw_rad: float = 0.0) -> None:
        self.vertices.append(np.asarray(vertices, dtype=np.float64))
        self.faces.append(np.asarray(faces, dtype=np.int64) + self.count)
        self.materials.append(np.full(len(faces), material, dtype=np.int64))
        self.flat_axes.append(np.tile([np.cos(yaw_rad), np.sin(yaw_rad), 0.0], (len(faces), 1)))
        self.count += len(vertices)

    def prism(
        self, footprint: FloatArray, z0: float, z1: float, material: int, yaw_rad: float, top: int | None
    ) -> None:
        """Vertical walls over a convex counter-clockwise footprint (K, 2) from z0 to z1, capped with
        material `top` (no cap if None)."""
        k = len(footprint)
        bottom = np.column_stack([footprint, np.full(k, z0)])
        upper = np.column_stack([footprint, np.full(k, z1)])
        i = np.arange(k)
        n = (i + 1) % k
        self.add(
            np.vstack([bottom, upper]),
            np.vstack([np.column_stack([i, n, k + n]), np.column_stack([i, k + n, k + i])]),
            material,
            yaw_rad,
        )
        if top is not None:
            self.add(upper, np.column_stack([np.zeros(k - 2, dtype=np.int64), i[1:-1], i[2:]]), top, yaw_rad)

    def cone(self, ring: FloatArray, z0: float, apex: FloatArray, material: int) -> None:
        """A cone from a counter-clockwise base ring (K, 2) at height z0 to `apex` (3,), with a base."""
        k = len(ring)
        base = np.column_stack([ring, np.full(k, z0)])
        centre = np.array([[ring[:, 0].mean(), ring[:, 1].mean(), z0]])
        i = np.arange(k)
        n = (i + 1) % k
        faces = np.vstack([np.column_stack([i, n, np.full(k, k)]), np.column_stack([np.full(k, k + 1), n, i])])
        self.add(np.vstack([base, apex[None, :], centre]), faces, material)

    def build(self) -> tuple[FloatArray, IntArray, IntArray, FloatArray]:
        return (
            np.vstack(self.vertices),
            np.vstack(self.faces),
            np.concatenate(self.materials),
            np.vstack(self.flat_axes),
        )


def _rectangle(centre: FloatArray, width: float, depth: float, yaw_rad: float) -> FloatArray:
    """Counter-clockwise corners (4, 2) of a width x depth rectangle, width along the rotated x axis."""
    local = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]) * [width, depth]
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.asarray(local @ np.array([[c, s], [-s, c]]) + centre, dtype=np.float64)


def _ring(centre: FloatArray, radius: float, sides: int, phase: float) -> FloatArray:
    angle = phase + 2.0 * np.pi * np.arange(sides) / sides
    return np.asarray(centre + radius * np.column_stack([np.cos(angle), np.sin(angle)]), dtype=np.float64)


class _Site:
    """Places objects as discs that keep clear of each other and of the scene edge."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.discs: list[tuple[float, float, float]] = []

    def place(
        self, radius: float, max_distance: float, min_distance: float = 0.0, gap: float = 2.5
    ) -> FloatArray | None:
        """Centre (2,) of a free disc of `radius` lying within `max_distance` of the origin, or None."""
        outer = max_distance - radius
        if outer <= min_distance:
            return None
        for _ in range(400):
            r = np.sqrt(self.rng.uniform(min_distance**2, outer**2))
            angle = self.rng.uniform(0.0, 2.0 * np.pi)
            x, y = r * np.cos(angle), r * np.sin(angle)
            if all(np.hypot(x - dx, y - dy) > radius + dr + gap for dx, dy, dr in self.discs):
                self.discs.append((x, y, radius))
                return np.array([x, y])
        return None


_WALL_COLOURS = (
    (0.86, 0.82, 0.74),
    (0.80, 0.69, 0.53),
    (0.70, 0.44, 0.34),
    (0.61, 0.62, 0.64),
    (0.90, 0.88, 0.84),
    (0.76, 0.60, 0.40),
    (0.56, 0.61, 0.50),
    (0.66, 0.55, 0.60),
    (0.48, 0.52, 0.62),
)
_ROOF_COLOURS = (
    (0.56, 0.25, 0.18),
    (0.30, 0.32, 0.37),
    (0.41, 0.28, 0.20),
    (0.26, 0.40, 0.31),
    (0.46, 0.46, 0.49),
    (0.22, 0.22, 0.25),
    (0.62, 0.38, 0.22),
)
_PAINT_COLOURS = ((0.72, 0.10, 0.10), (0.12, 0.25, 0.60), (0.85, 0.85, 0.82), (0.15, 0.15, 0.17), (0.85, 0.65, 0.1))
_WALL_PHOTOS = ("brick", "camera", "coffee", "astronaut", "rocket", "chelsea", "immunohistochemistry", "moon")
_CELL_STYLES: tuple[tuple[tuple[float, float], float, float, float], ...] = (
    ((0.24, 0.075), 0.12, 0.007, 0.35),
    ((0.60, 0.30), 0.10, 0.010, 0.35),
    ((1.50, 1.00), 0.08, 0.015, 0.50),
    ((0.0, 0.0), 0.0, 0.0, 0.0),
)
"""Wall cell layers: (cell size, tone, joint half-width, joint darkening); the last is plain plaster."""


class _Palette:
    """Draws the materials of one world; each object gets its own random colours, offsets and photo window."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.materials: list[Material] = []
        self.offsets: list[FloatArray] = []

    def _jitter(self, colour: tuple[float, float, float], amount: float) -> tuple[float, float, float]:
        c = np.clip(np.asarray(colour) * self.rng.uniform(1.0 - amount, 1.0 + amount, 3), 0.02, 0.98)
        return (float(c[0]), float(c[1]), float(c[2]))

    def _pick(self, options: tuple[Any, ...]) -> Any:
        return options[int(self.rng.integers(len(options)))]

    def add(
        self, name: str, surface: Surface, extent_m: float, photo_corner_m: float | None = None, **fields: Any
    ) -> int:
        """Register a material with its own random texture offset (metres).

        A photo is scaled so `extent_m` spans at most its shorter side; its top-left corner lies at
        texture coordinates (`photo_corner_m`, `photo_corner_m`) before the offset, or anywhere if None.
        """
        offset = self.rng.uniform(0.0, 1e4, 2)
        photo = fields.get("photo")
        if photo is not None:
            width, height = photo_size_px(photo)
            fields.setdefault("photo_m_per_px", extent_m / min(width, height) * self.rng.uniform(1.0, 1.4))
            fields.setdefault("photo_hue_rad", self.rng.uniform(-np.pi, np.pi))
            corner = self.rng.uniform(0.0, 1e4, 2) if photo_corner_m is None else offset + photo_corner_m
            fields["photo_origin_m"] = (float(corner[0]), float(corner[1]))
        self.materials.append(Material(name=name, surface=surface, **fields))
        self.offsets.append(offset)
        return len(self.materials) - 1

    def ground(self, extent_m: float) -> int:
        """The terrain: grass and earth patches, pebbles, and the grass photo spread once over it all."""
        return self.add(
            "ground",
            Surface.GROUND,
            extent_m,
            photo_corner_m=-extent_m / 2.0,
            colour_a=self._jitter((0.33, 0.45, 0.20), 0.08),
            colour_b=self._jitter((0.52, 0.44, 0.31), 0.08),
            macro_wavelength_m=16.0,
            macro_sharpness=0.15,
            detail_contrast=0.24,
            detail_roughness=0.92,
            speck_spacing_m=0.45,
            speck_grids=3,
            speck_tone=0.32,
            speck_density=0.55,
            photo="grass",
            photo_weight=0.35,
            photo_m_per_px=extent_m / min(photo_size_px("grass")),
            photo_hue_rad=0.0,
        )

    def wall(self, name: str, extent_m: float) -> int:
        size, tone, joint, dark = self._pick(_CELL_STYLES)
        colour = self._jitter(self._pick(_WALL_COLOURS), 0.06)
        plain = size[1] == 0.0
        return self.add(
            name,
            Surface.WALL,
            extent_m,
            colour_a=colour,
            colour_b=self._jitter(colour, 0.15),
            macro_wavelength_m=self.rng.uniform(3.0, 7.0),
            macro_sharpness=0.4,
            detail_contrast=0.22 if plain else 0.12,
            detail_roughness=0.78,
            cell_size_m=size,
            cell_tone=tone,
            joint_width_m=joint,
            joint_darkening=dark,
            speck_spacing_m=0.7 if plain else 0.0,
            speck_tone=0.25,
            speck_density=0.35,
            window_cell_m=(self.rng.uniform(2.2, 3.5), self.rng.uniform(2.8, 3.4)),
            window_fraction=(self.rng.uniform(0.3, 0.55), self.rng.uniform(0.4, 0.6)),
            window_density=self.rng.uniform(0.5, 0.9),
            window_darkening=self.rng.uniform(0.45, 0.7),
            photo=self._pick(_WALL_PHOTOS),
            photo_weight=self.rng.uniform(0.25, 0.45),
        )

    def roof(self, name: str, extent_m: float) -> int:
        colour = self._jitter(self._pick(_ROOF_COLOURS), 0.08)
        return self.add(
            name,
            Surface.ROOF,
            extent_m,
            colour_a=colour,
            colour_b=self._jitter(colour, 0.2),
            macro_wavelength_m=self.rng.uniform(4.0, 8.0),
            macro_sharpness=0.35,
            detail_contrast=0.15,
            cell_size_m=(self.rng.uniform(0.25, 0.4), self.rng.uniform(0.18, 0.3)),
            cell_tone=0.18,
            joint_width_m=0.012,
            joint_darkening=0.45,
            photo=self._pick(("gravel", "moon", "brick", "coins")),
            photo_weight=0.25,
        )

    def concrete(self, name: str, extent_m: float) -> int:
        colour = self._jitter((0.66, 0.65, 0.62), 0.08)
        return self.add(
            name,
            Surface.CONCRETE,
            extent_m,
            colour_a=colour,
            colour_b=self._jitter(colour, 0.15),
            macro_wavelength_m=6.0,
            detail_contrast=0.16,
            cell_size_m=(1.2, 0.8),
            cell_tone=0.1,
            joint_width_m=0.012,
            joint_darkening=0.4,
            speck_spacing_m=0.5,
            speck_tone=0.2,
            speck_density=0.3,
            window_cell_m=(1.5, 3.0),
            window_fraction=(0.4, 0.3),
            window_density=0.4,
            window_darkening=0.6,
            photo=self._pick(("camera", "coins", "text")),
            photo_weight=0.3,
        )

    def stone(self, name: str, extent_m: float) -> int:
        colour = self._jitter((0.60, 0.56, 0.50), 0.1)
        return self.add(
            name,
            Surface.STONE,
            extent_m,
            colour_a=colour,
            colour_b=self._jitter(colour, 0.2),
            macro_wavelength_m=3.0,
            detail_contrast=0.2,
            cell_size_m=(self.rng.uniform(0.35, 0.55), self.rng.uniform(0.2, 0.3)),
            cell_tone=0.3,
            joint_width_m=0.02,
            joint_darkening=0.5,
            photo="gravel",
            photo_weight=0.3,
        )

    def foliage(self, name: str, extent_m: float) -> int:
        colour = self._jitter((0.20, 0.36, 0.14), 0.15)
        return self.add(
            name,
            Surface.FOLIAGE,
            extent_m,
            colour_a=colour,
            colour_b=self._jitter((0.32, 0.42, 0.16), 0.15),
            macro_wavelength_m=2.0,
            macro_sharpness=0.4,
            detail_contrast=0.35,
            detail_roughness=0.9,
            speck_spacing_m=0.25,
            speck_grids=2,
            speck_tone=0.5,
            speck_density=0.8,
            photo="grass",
            photo_weight=0.3,
        )

    def bark(self, name: str, extent_m: float) -> int:
        colour = self._jitter((0.36, 0.26, 0.17), 0.1)
        return self.add(
            name,
            Surface.BARK,
            extent_m,
            colour_a=colour,
            colour_b=self._jitter(colour, 0.2),
            macro_wavelength_m=1.0,
            detail_contrast=0.3,
            photo="gravel",
            photo_weight=0.3,
        )

    def wood(self, name: str, extent_m: float) -> int:
        colour = self._jitter((0.62, 0.46, 0.28), 0.1)
        return self.add(
            name,
            Surface.WOOD,
            extent_m,
            colour_a=colour,
            colour_b=self._jitter(colour, 0.15),
            macro_wavelength_m=1.5,
            detail_contrast=0.12,
            cell_size_m=(2.0, self.rng.uniform(0.1, 0.18)),
            cell_tone=0.2,
            joint_width_m=0.006,
            joint_darkening=0.5,
            photo=self._pick(("text", "page", "coins", "chelsea", "coffee")),
            photo_weight=0.4,
        )

    def paint(self, name: str, extent_m: float) -> int:
        colour = self._jitter(self._pick(_PAINT_COLOURS), 0.1)
        return self.add(
            name,
            Surface.PAINT,
            extent_m,
            colour_a=colour,
            colour_b=self._jitter(colour, 0.1),
            macro_wavelength_m=3.0,
            detail_contrast=0.06,
            cell_size_m=(1.1, 0.45),
            cell_tone=0.05,
            joint_width_m=0.01,
            joint_darkening=0.5,
            photo=self._pick(("rocket", "astronaut", "chelsea")),
            photo_weight=0.3,
        )


def _terrain(rng: np.random.Generator, size_m: float) -> Terrain:
    half = _TERRAIN_HALF_EXTENT * size_m
    spacing = 2.0 * half / _TERRAIN_CELLS
    coords = -half + spacing * np.arange(_TERRAIN_CELLS + 1)
    gx, gy = np.meshgrid(coords, coords)
    salt = int(rng.integers(1 << 30))
    shift = rng.uniform(0.0, 1e4, 2)
    scale = size_m / 60.0
    relief = np.zeros_like(gx)
    for k, (wavelength, amplitude) in enumerate(((32.0, 1.3), (14.0, 0.5), (6.0, 0.15))):
        relief += (
            amplitude
            * scale
            * value_noise(
                (gx.ravel() + shift[0]) / (wavelength * scale), (gy.ravel() + shift[1]) / (wavelength * scale), salt + k
            ).reshape(gx.shape)
        )
    # Hills beyond the scene: rising with distance, their height varying around the horizon.
    distance = np.hypot(gx, gy) / size_m
    rise = np.clip((distance - 0.6) / 0.65, 0.0, 1.0)
    rise = rise * rise * (3.0 - 2.0 * rise)
    variation = 0.6 + 0.5 * value_noise((gx.ravel() + shift[1]) / 35.0, (gy.ravel() + shift[0]) / 35.0, salt + 7)
    heights = relief + rise * 0.22 * size_m * variation.reshape(gx.shape)
    centre = _TERRAIN_CELLS // 2
    heights -= heights[centre, centre]
    return Terrain(origin_xy=(-half, -half), spacing_m=spacing, heights_m=np.asarray(heights, dtype=np.float64))


class _Layout:
    """Draws the objects of one world into a mesh builder and records them as obstacles."""

    def __init__(self, rng: np.random.Generator, terrain: Terrain, palette: _Palette, builder: _MeshBuilder) -> None:
        self.rng = rng
        self.terrain = terrain
        self.palette = palette
        self.builder = builder
        self.obstacles: list[Obstacle] = []

    def _base(self, footprint: FloatArray) -> tuple[float, float]:
        """Lowest and highest terrain under a footprint (corners and centre)."""
        points = np.vstack([footprint, footprint.mean(axis=0)])
        heights = self.terrain.height_at(points[:, 0], points[:, 1])
        return float(heights.min()), float(heights.max())

    def building(self, index: int, centre: FloatArray, width: float, depth: float, yaw: float) -> None:
        footprint = _rectangle(centre, width, depth, yaw)
        low, high = self._base(footprint)
        eave = high + self.rng.uniform(4.0, 11.0)
        name = f"building_{index}"
        wall = self.palette.wall(f"{name}/wall", max(width, depth, eave - low))
        roof = self.palette.roof(f"{name}/roof", max(width, depth))
        base = low - 0.5
        if self.rng.uniform() < 0.25:
            self.builder.prism(footprint, base, eave, wall, yaw, top=roof)
            top = eave
        else:
            self.builder.prism(footprint, base, eave, wall, yaw, top=None)
            top = eave + self.rng.uniform(0.25, 0.5) * min(width, depth)
            self._gable(footprint, eave, top, wall, roof, yaw)
        self.obstacles.append(Obstacle(name, ObstacleKind.BUILDING, footprint, base, top))

    def _gable(self, footprint: FloatArray, eave: float, ridge: float, wall: int, roof: int, yaw: float) -> None:
        """A gable roof over a rectangle (corners as `_rectangle` orders them), ridge along its width."""
        e = np.column_stack([footprint, np.full(4, eave)])
        mid_west = np.append((footprint[0] + footprint[3]) / 2.0, ridge)
        mid_east = np.append((footprint[1] + footprint[2]) / 2.0, ridge)
        vertices = np.vstack([e, mid_west, mid_east])  # 0..3 eaves, 4 west ridge end, 5 east ridge end
        self.builder.add(vertices, np.array([[0, 1, 5], [0, 5, 4], [2, 3, 4], [2, 4, 5]]), roof, yaw)
        self.builder.add(vertices, np.array([[1, 2, 5], [3, 0, 4]]), wall, yaw)

    def tower(self, centre: FloatArray) -> None:
        side = self.rng.uniform(3.0, 4.5)
        yaw = self.rng.uniform(0.0, np.pi)
        footprint = _rectangle(centre, side, side, yaw)
        low, high = self._base(footprint)
        top = high + self.rng.uniform(16.0, 24.0)
        wall = self.palette.concrete("tower/wall", top - low)
        roof = self.palette.roof("tower/roof", side)
        self.builder.prism(footprint, low - 0.5, top, wall, yaw, top=None)
        apex = np.append(centre, top + self.rng.uniform(2.0, 4.0))
        self.builder.cone(footprint, top, apex, roof)
        self.obstacles.append(Obstacle("tower", ObstacleKind.TOWER, footprint, low - 0.5, float(apex[2])))

    def wall(self, index: int, centre: FloatArray, length: float) -> None:
        yaw = self.rng.uniform(0.0, np.pi)
        footprint = _rectangle(centre, length, 0.4, yaw)
        low, high = self._base(footprint)
        top = high + self.rng.uniform(1.6, 2.6)
        material = self.palette.stone(f"wall_{index}", length)
        self.builder.prism(footprint, low - 0.3, top, material, yaw, top=material)
        self.obstacles.append(Obstacle(f"wall_{index}", ObstacleKind.WALL, footprint, low - 0.3, top))

    def tree(self, index: int, centre: FloatArray) -> None:
        low, _ = self._base(_ring(centre, 0.3, 4, 0.0))
        trunk_top = low + self.rng.uniform(1.2, 2.2)
        radius = self.rng.uniform(1.3, 2.4)
        apex = np.append(centre + self.rng.uniform(-0.2, 0.2, 2), trunk_top + self.rng.uniform(3.5, 7.0))
        bark = self.palette.bark(f"tree_{index}/trunk", 2.0)
        leaves = self.palette.foliage(f"tree_{index}/foliage", 2.0 * radius)
        trunk = _ring(centre, self.rng.uniform(0.18, 0.3), 8, 0.0)
        self.builder.prism(trunk, low - 0.3, trunk_top, bark, 0.0, top=None)
        ring = _ring(centre, radius, 12, self.rng.uniform(0.0, np.pi))
        self.builder.cone(ring, trunk_top - 0.5, apex, leaves)
        self.obstacles.append(Obstacle(f"tree_{index}", ObstacleKind.TREE, ring, low - 0.3, float(apex[2])))

    def crate(self, index: int, centre: FloatArray) -> None:
        side = self.rng.uniform(0.8, 1.6)
        yaw = self.rng.uniform(0.0, np.pi)
        footprint = _rectangle(centre, side, side * self.rng.uniform(0.7, 1.0), yaw)
        low, high = self._base(footprint)
        top = high + side * self.rng.uniform(0.6, 1.0)
        material = self.palette.wood(f"crate_{index}", side)
        self.builder.prism(footprint, low - 0.2, top, material, yaw, top=material)
        if self.rng.uniform() < 0.4:
            upper = _rectangle(centre, 0.6 * side, 0.6 * side, yaw + self.rng.uniform(-0.5, 0.5))
            lid = top + 0.6 * side
            upper_material = self.palette.wood(f"crate_{index}/upper", side)
            self.builder.prism(upper, top, lid, upper_material, yaw, top=upper_material)
            top = lid
        self.obstacles.append(Obstacle(f"crate_{index}", ObstacleKind.CRATE, footprint, low - 0.2, top))

    def vehicle(self, index: int, centre: FloatArray) -> None:
        yaw = self.rng.uniform(0.0, 2.0 * np.pi)
        footprint = _rectangle(centre, 4.4, 1.8, yaw)
        low, high = self._base(footprint)
        body_top = high + 0.95
        paint = self.palette.paint(f"vehicle_{index}", 4.4)
        self.builder.prism(footprint, low - 0.2, body_top, paint, yaw, top=paint)
        forward = np.array([np.cos(yaw), np.sin(yaw)])
        cabin = _rectangle(centre - 0.4 * forward, 2.3, 1.6, yaw)
        self.builder.prism(cabin, body_top, body_top + 0.6, paint, yaw, top=paint)
        self.obstacles.append(Obstacle(f"vehicle_{index}", ObstacleKind.VEHICLE, footprint, low - 0.2, body_top + 0.6))


def _face_uv(
    mesh: trimesh.Trimesh, face_material: IntArray, flat_axes: FloatArray, offsets: FloatArray, ground: int
) -> tuple[FloatArray, FloatArray]:
    """Tangent axes (F, 2, 3) and offsets (F, 2) of every triangle's texture coordinates."""
    normals = np.asarray(mesh.face_normals, dtype=np.float64)
    up = np.array([0.0, 0.0, 1.0])
    u_axis = np.cross(up, normals)
    length = np.linalg.norm(u_axis, axis=1)
    horizontal = length < 0.3
    u_axis = np.where(horizontal[:, None], flat_axes, u_axis / np.maximum(length, 1e-12)[:, None])
    # Project the fallback axis into the face plane so both axes stay in the face.
    u_axis -= np.einsum("ij,ij->i", u_axis, normals)[:, None] * normals
    u_axis /= np.linalg.norm(u_axis, axis=1, keepdims=True)
    v_axis = np.cross(u_axis, normals)
    plane = np.einsum("ij,ij->i", normals, np.asarray(mesh.triangles[:, 0], dtype=np.float64))
    plane_term = np.column_stack(
        [
            97.31 * plane + normals @ np.array([531.7, 313.9, 177.3]),
            61.73 * plane + normals @ np.array([271.1, 419.3, 229.7]),
        ]
    )
    uv_offset = offsets[face_material] + plane_term
    is_ground = face_material == ground
    axes = np.stack([u_axis, v_axis], axis=1)
    axes[is_ground] = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    uv_offset[is_ground] = offsets[ground]
    return axes, uv_offset


def make_world(seed: int, size_m: float = 60.0) -> World:
    """Build the world for `seed`: a scene `size_m` across (40-80 m is the intended range).

    Object counts grow with the scene's area: at 60 m one tower near the centre, 6 buildings, up to 3
    walls, 2 vehicles, 6 crates and 9 trees, placed in that order as non-overlapping discs inside the
    scene radius (an object that finds no free place after 400 tries is left out).
    """
    if size_m <= 0:
        raise ValueError(f"size_m must be positive, got {size_m}")
    rng = np.random.default_rng(seed)
    terrain = _terrain(rng, size_m)
    palette = _Palette(rng)
    builder = _MeshBuilder()
    ground = palette.ground(2.0 * _TERRAIN_HALF_EXTENT * size_m)
    vertices, faces = terrain.mesh_arrays()
    builder.add(vertices, faces, ground)

    layout = _Layout(rng, terrain, palette, builder)
    site = _Site(rng)
    area = (size_m / 60.0) ** 2
    radius = size_m / 2.0
    scale = float(np.clip(size_m / 60.0, 0.7, 1.3))  # object sizes follow the scene a little
    tower_at = site.place(3.5, 0.25 * radius)
    if tower_at is not None:
        layout.tower(tower_at)
    for index in range(max(3, round(6 * area))):
        width, depth = scale * rng.uniform(7.0, 14.0), scale * rng.uniform(5.0, 9.0)
        centre = site.place(0.5 * np.hypot(width, depth), radius, min_distance=0.2 * radius, gap=2.5)
        if centre is not None:
            layout.building(index, centre, width, depth, rng.uniform(0.0, np.pi))
    for index in range(max(2, round(3 * area))):
        length = scale * rng.uniform(6.0, 12.0)
        centre = site.place(0.5 * length, radius, gap=1.5)
        if centre is not None:
            layout.wall(index, centre, length)
    for index in range(max(1, round(2 * area))):
        centre = site.place(2.4, radius, gap=1.5)
        if centre is not None:
            layout.vehicle(index, centre)
    for index in range(max(3, round(6 * area))):
        centre = site.place(1.0, radius, gap=1.0)
        if centre is not None:
            layout.crate(index, centre)
    for index in range(max(4, round(9 * area))):
        centre = site.place(2.4, radius, gap=0.8)
        if centre is not None:
            layout.tree(index, centre)

    all_vertices, all_faces, face_material, flat_axes = builder.build()
    mesh = trimesh.Trimesh(vertices=all_vertices, faces=all_faces, process=False)
    axes, uv_offset = _face_uv(mesh, face_material, flat_axes, np.asarray(palette.offsets), ground)
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    elevation = np.radians(rng.uniform(38.0, 62.0))
    sun = (np.cos(elevation) * np.sin(azimuth), np.cos(elevation) * np.cos(azimuth), np.sin(elevation))
    return World(
        seed=seed,
        size_m=size_m,
        mesh=mesh,
        face_material=face_material,
        face_uv_axes=axes,
        face_uv_offset=uv_offset,
        materials=tuple(palette.materials),
        obstacles=tuple(layout.obstacles),
        terrain=terrain,
        lighting=Lighting(sun_direction=(float(sun[0]), float(sun[1]), float(sun[2]))),
    )
