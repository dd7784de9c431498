"""Non-repeating procedural textures: surface colour as a function of world position.

A surface point is textured through 2-D texture coordinates (u, v) in metres: its position projected
onto two tangent axes of its face plus a large per-plane offset (see `synth.world`), so no two planes
sample the same part of the texture domain. On those coordinates each `Material` layers

1. a macro mix of two base colours by low-frequency value noise,
2. multi-octave value noise (wavelengths 2 m down to 3 cm), each octave rotated and hashed on its own
   integer lattice (a 32-bit hash: no period within the world),
3. optional cells (bricks, tiles, planks, stones): a random tone per cell, rows shifted by a random
   amount (not a fixed stagger), and darker joints,
4. optional windows: per cell of a grid whose rows (floors) are shifted by random amounts, a dark
   rectangle of random size, position and tone, present with a given probability,
5. optional specks (pebbles, leaves, bushes): one random dot per cell of a jittered grid, on one or
   more grids of growing spacing,
6. optional real photographic texture from scikit-image's bundled images (loaded offline), with a
   per-material scale, origin and hue rotation, mirrored at its borders (`synth.world` scales each
   photo so that its object spans at most one copy).

Every layer is band-limited by the pixel footprint (the size of a pixel on the surface, metres):
octaves finer than two footprints fade out, cell joints and speck edges are box-filtered analytically,
and photos are read from a mip pyramid with trilinear interpolation. So textures do not alias without
supersampling (geometric edges still do) and a surface looks the same from nearby views. Colours are
display RGB in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Float32Array = NDArray[np.float32]
IntArray = NDArray[np.int64]

OCTAVE_WAVELENGTHS_M: tuple[float, ...] = tuple(2.0 / 2.0**k for k in range(7))
"""Wavelengths of the detail octaves (metres): 2 m, 1 m, ..., 3.1 cm."""
PHOTO_NAMES: tuple[str, ...] = (
    "grass",
    "gravel",
    "brick",
    "moon",
    "camera",
    "coins",
    "text",
    "page",
    "rocket",
    "coffee",
    "astronaut",
    "chelsea",
    "immunohistochemistry",
)
"""The scikit-image images (`skimage.data.<name>()`, all bundled with the package) used as photo textures."""
_MIP_LEVELS = 7
_MACRO_OCTAVES = (1.0, 0.37)
"""Wavelength ratios of the two octaves of the macro colour mix (relative to `macro_wavelength_m`)."""


class Surface(StrEnum):
    """The kind of surface a material covers (it sets the palette and layers `synth.world` picks)."""

    GROUND = "ground"
    WALL = "wall"
    ROOF = "roof"
    CONCRETE = "concrete"
    STONE = "stone"
    FOLIAGE = "foliage"
    BARK = "bark"
    WOOD = "wood"
    PAINT = "paint"


@dataclass(frozen=True)
class Material:
    """The appearance of one object's surface: base colours and the texture layers on top (metres)."""

    name: str
    surface: Surface
    colour_a: tuple[float, float, float]
    """First base colour (display RGB in [0, 1])."""
    colour_b: tuple[float, float, float]
    """Second base colour, mixed in by the macro noise."""
    macro_wavelength_m: float = 8.0
    """Wavelength of the macro colour mix."""
    macro_sharpness: float = 0.25
    """Half-width of the mix transition in noise units (small = sharp patches, 0.5 = smooth blend)."""
    detail_contrast: float = 0.25
    """Amplitude of the first detail octave (2 m), as a relative brightness change."""
    detail_roughness: float = 0.8
    """Amplitude ratio between successive detail octaves (higher keeps more fine detail)."""
    cell_size_m: tuple[float, float] = (0.0, 0.0)
    """Width (along u) and height (along v) of the cells; zero turns the cell layer off."""
    cell_tone: float = 0.0
    """Largest relative brightness change of a cell."""
    joint_width_m: float = 0.0
    """Half-width of the joints between cells."""
    joint_darkening: float = 0.0
    """Relative darkening inside a joint."""
    window_cell_m: tuple[float, float] = (0.0, 0.0)
    """Width and height of the window grid cells (one window per cell at most); zero turns windows off."""
    window_fraction: tuple[float, float] = (0.5, 0.5)
    """Mean window width and height as fractions of the cell."""
    window_density: float = 0.0
    """Probability that a cell has a window."""
    window_darkening: float = 0.0
    """Mean relative darkening of a window."""
    speck_spacing_m: float = 0.0
    """Spacing of the finest speck grid; zero turns the speck layer off."""
    speck_grids: int = 1
    """Number of speck grids, each 3.1 times coarser than the previous."""
    speck_tone: float = 0.0
    """Largest relative brightness change of a speck (random sign)."""
    speck_density: float = 0.0
    """Probability that a grid cell holds a speck."""
    photo: str | None = None
    """Name of the photo texture (one of `PHOTO_NAMES`), or None."""
    photo_weight: float = 0.0
    """Blend weight of the photo: the colour is multiplied by lerp(1, 2 * photo, weight)."""
    photo_m_per_px: float = 0.02
    """Size of one photo pixel on the surface (metres)."""
    photo_origin_m: tuple[float, float] = (0.0, 0.0)
    """Texture coordinates (u, v) of the photo's top-left corner."""
    photo_hue_rad: float = 0.0
    """Rotation of the photo's colours about the grey axis."""


@dataclass(frozen=True)
class _Photos:
    """All photo textures and their mip levels flattened into one (T, 3) array."""

    texels: Float32Array
    offset: IntArray
    """(P, L) index of the first texel of photo p at level l."""
    width: IntArray
    height: IntArray


def _load_photo(name: str) -> Float32Array:
    import skimage.data

    image = np.asarray(getattr(skimage.data, name)(), dtype=np.float32) / 255.0
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    image = image[:, :, :3]
    # Normalize each channel to mean 0.5 and a common contrast, so a photo modulates rather than recolours.
    mean = image.mean(axis=(0, 1), keepdims=True)
    std = float(image.std()) + 1e-6
    return np.asarray(np.clip(0.5 + (image - mean) * (0.2 / std), 0.0, 1.0), dtype=np.float32)


@lru_cache(maxsize=1)
def _photos() -> _Photos:
    chunks: list[Float32Array] = []
    offset = np.zeros((len(PHOTO_NAMES), _MIP_LEVELS), dtype=np.int64)
    width = np.zeros_like(offset)
    height = np.zeros_like(offset)
    total = 0
    for p, name in enumerate(PHOTO_NAMES):
        level = _load_photo(name)
        for lvl in range(_MIP_LEVELS):
            offset[p, lvl], height[p, lvl], width[p, lvl] = total, level.shape[0], level.shape[1]
            chunks.append(level.reshape(-1, 3))
            total += level.shape[0] * level.shape[1]
            h, w = level.shape[0] // 2 * 2, level.shape[1] // 2 * 2
            level = level[:h, :w].reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3))
    return _Photos(texels=np.concatenate(chunks).astype(np.float32), offset=offset, width=width, height=height)


def photo_size_px(name: str) -> tuple[int, int]:
    """Width and height (pixels) of a photo texture at full resolution."""
    photos = _photos()
    p = PHOTO_NAMES.index(name)
    return int(photos.width[p, 0]), int(photos.height[p, 0])


def _rotate_hue(rgb: Float32Array, cos: Float32Array, sin: Float32Array) -> Float32Array:
    """Rotate colours (N, 3) about the grey axis k = (1, 1, 1) / sqrt(3) (Rodrigues' formula, per row)."""
    mean = rgb.mean(axis=1, keepdims=True)
    cross = np.column_stack([rgb[:, 2] - rgb[:, 1], rgb[:, 0] - rgb[:, 2], rgb[:, 1] - rgb[:, 0]])
    rotated = cos[:, None] * rgb + (sin * np.float32(1.0 / np.sqrt(3.0)))[:, None] * cross
    rotated += (1.0 - cos)[:, None] * mean
    return np.asarray(rotated, dtype=np.float32)


@dataclass(frozen=True, eq=False)
class TextureTable:
    """The materials of a world packed into per-material arrays (index = material id)."""

    colour_a: Float32Array
    colour_b: Float32Array
    macro_wavelength_m: FloatArray
    macro_sharpness: Float32Array
    octave_amplitude: Float32Array
    """(K, octaves) amplitude of each detail octave."""
    cell_size_m: FloatArray
    cell_tone: Float32Array
    joint_width_m: FloatArray
    joint_darkening: Float32Array
    window_cell_m: FloatArray
    window_fraction: Float32Array
    window_density: Float32Array
    window_darkening: Float32Array
    speck_spacing_m: FloatArray
    speck_grids: IntArray
    speck_tone: Float32Array
    speck_density: Float32Array
    photo_index: IntArray
    photo_weight: Float32Array
    photo_m_per_px: FloatArray
    photo_origin_m: FloatArray
    photo_hue_cos: Float32Array
    photo_hue_sin: Float32Array
    """Cosine and sine of each material's photo hue rotation."""

    @classmethod
    def from_materials(cls, materials: tuple[Material, ...] | list[Material]) -> TextureTable:
        def column(values: list[Any], dtype: Any) -> Any:
            return np.asarray(values, dtype=dtype)

        octave = np.arange(len(OCTAVE_WAVELENGTHS_M))
        for material in materials:
            if material.photo is not None and material.photo not in PHOTO_NAMES:
                raise ValueError(f"material {material.name!r}: unknown photo {material.photo!r}")
        return cls(
            colour_a=column([m.colour_a for m in materials], np.float32),
            colour_b=column([m.colour_b for m in materials], np.float32),
            macro_wavelength_m=column([m.macro_wavelength_m for m in materials], np.float64),
            macro_sharpness=column([max(m.macro_sharpness, 1e-3) for m in materials], np.float32),
            octave_amplitude=column(
                [m.detail_contrast * m.detail_roughness**octave for m in materials], np.float32
            ).reshape(len(materials), len(octave)),
            cell_size_m=column([m.cell_size_m for m in materials], np.float64).reshape(len(materials), 2),
            cell_tone=column([m.cell_tone for m in materials], np.float32),
            joint_width_m=column([m.joint_width_m for m in materials], np.float64),
            joint_darkening=column([m.joint_darkening for m in materials], np.float32),
            window_cell_m=column([m.window_cell_m for m in materials], np.float64).reshape(len(materials), 2),
            window_fraction=column([m.window_fraction for m in materials], np.float32).reshape(len(materials), 2),
            window_density=column([m.window_density for m in materials], np.float32),
            window_darkening=column([m.window_darkening for m in materials], np.float32),
            speck_spacing_m=column([m.speck_spacing_m for m in materials], np.float64),
            speck_grids=column([m.speck_grids for m in materials], np.int64),
            speck_tone=column([m.speck_tone for m in materials], np.float32),
            speck_density=column([m.speck_density for m in materials], np.float32),
            photo_index=column(
                [-1 if m.photo is None or m.photo_weight <= 0 else PHOTO_NAMES.index(m.photo) for m in materials],
                np.int64,
            ),
            photo_weight=column([m.photo_weight for m in materials], np.float32),
            photo_m_per_px=column([m.photo_m_per_px for m in materials], np.float64),
            photo_origin_m=column([m.photo_origin_m for m in materials], np.float64).reshape(len(materials), 2),
            photo_hue_cos=column([np.cos(m.photo_hue_rad) for m in materials], np.float32),
            photo_hue_sin=column([np.sin(m.photo_hue_rad) for m in materials], np.float32),
        )


# --- hashing and noise -------------------------------------------------------------------------------

_P1 = np.uint32(0x8DA6B343)
_P2 = np.uint32(0xD8163841)
_M1 = np.uint32(0x7FEB352D)
_M2 = np.uint32(0x846CA68B)


def _mix(h: NDArray[np.uint32]) -> NDArray[np.uint32]:
    """Finalize a 32-bit hash in place (the `lowbias32` mixer) and return it."""
    h ^= h >> np.uint32(16)
    h *= _M1
    h ^= h >> np.uint32(15)
    h *= _M2
    h ^= h >> np.uint32(16)
    return h


def _lattice(x: FloatArray) -> tuple[NDArray[np.uint32], Float32Array]:
    """Integer lattice index (wrapped to 32 bits) and fractional part of coordinates."""
    cell = np.floor(x)
    return cell.astype(np.int64).astype(np.uint32), (x - cell).astype(np.float32)


def _hash2(ix: NDArray[np.uint32], iy: NDArray[np.uint32], salt: int) -> NDArray[np.uint32]:
    return _mix((ix * _P1) ^ (iy * _P2) ^ np.uint32(salt & 0xFFFFFFFF))


def _unit(h: NDArray[np.uint32], byte: int) -> Float32Array:
    """One byte of a hash as a number in [0, 1]."""
    return ((h >> np.uint32(8 * byte)) & np.uint32(0xFF)).astype(np.float32) * np.float32(1.0 / 255.0)


def value_noise(u: FloatArray, v: FloatArray, salt: int) -> Float32Array:
    """Smooth 2-D value noise in [-1, 1] on the unit integer lattice; `salt` picks an independent field."""
    iu, fu = _lattice(u)
    iv, fv = _lattice(v)
    a0 = iu * _P1
    a1 = a0 + _P1
    b0 = iv * _P2 ^ np.uint32(salt & 0xFFFFFFFF)
    b1 = (iv + np.uint32(1)) * _P2 ^ np.uint32(salt & 0xFFFFFFFF)
    scale = np.float32(2.0 / 4294967295.0)
    c00 = _mix(a0 ^ b0).astype(np.float32) * scale
    c10 = _mix(a1 ^ b0).astype(np.float32) * scale
    c01 = _mix(a0 ^ b1).astype(np.float32) * scale
    c11 = _mix(a1 ^ b1).astype(np.float32) * scale
    su = fu * fu * (np.float32(3.0) - np.float32(2.0) * fu)
    sv = fv * fv * (np.float32(3.0) - np.float32(2.0) * fv)
    top = c00 + (c10 - c00) * su
    bottom = c01 + (c11 - c01) * su
    return top + (bottom - top) * sv - np.float32(1.0)


def _rotated(uv: FloatArray, angle_rad: float, wavelength: FloatArray | float) -> tuple[FloatArray, FloatArray]:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return (c * uv[:, 0] - s * uv[:, 1]) / wavelength, (s * uv[:, 0] + c * uv[:, 1]) / wavelength


def _band_weight(feature_m: FloatArray | float, footprint_m: FloatArray) -> Float32Array:
    """1 where a feature spans >= 4 pixel footprints, 0 below 2, log-linear in between."""
    ratio = np.asarray(feature_m, dtype=np.float64) / np.maximum(footprint_m, 1e-9)
    return np.clip(np.log2(np.maximum(ratio, 1e-9)) - 1.0, 0.0, 1.0).astype(np.float32)


def _coverage(inside_m: FloatArray, footprint_m: FloatArray) -> Float32Array:
    """Fraction of a pixel of width `footprint_m` lying inside an edge at signed distance `inside_m`."""
    return np.clip(inside_m / np.maximum(footprint_m, 1e-9) + 0.5, 0.0, 1.0).astype(np.float32)


# --- layers --------------------------------------------------------------------------------------------


def _macro_mix(table: TextureTable, m: IntArray, uv: FloatArray) -> Float32Array:
    field = np.zeros(len(m), dtype=np.float32)
    for k, ratio in enumerate(_MACRO_OCTAVES):
        u, v = _rotated(uv, 0.7 + 1.3 * k, table.macro_wavelength_m[m] * ratio)
        field += np.float32(1.0 / (1.0 + k)) * value_noise(u, v, 1000 + k)
    field *= np.float32(1.0 / sum(1.0 / (1.0 + k) for k in range(len(_MACRO_OCTAVES))))
    sharp = table.macro_sharpness[m]
    t = np.clip((field + sharp) / (2.0 * sharp), 0.0, 1.0)
    t = t * t * (np.float32(3.0) - np.float32(2.0) * t)
    colour_a = np.take(table.colour_a, m, axis=0)
    return colour_a + (np.take(table.colour_b, m, axis=0) - colour_a) * t[:, None]


def _detail(table: TextureTable, m: IntArray, uv: FloatArray, footprint_m: FloatArray) -> Float32Array:
    """Relative brightness change of the detail octaves, band-limited by the footprint."""
    total = np.zeros(len(m), dtype=np.float32)
    for k, wavelength in enumerate(OCTAVE_WAVELENGTHS_M):
        weight = _band_weight(wavelength, footprint_m) * table.octave_amplitude[m, k]
        active = np.flatnonzero(weight > 0.0)
        if active.size == 0:
            continue
        u, v = _rotated(uv[active], 0.41 + 2.1 * k, wavelength)
        total[active] += weight[active] * value_noise(u, v, 2000 + k)
    return total


def _cells(table: TextureTable, m: IntArray, uv: FloatArray, footprint_m: FloatArray) -> Float32Array:
    """Brightness factor of the cell layer (1 where a material has none)."""
    factor = np.ones(len(m), dtype=np.float32)
    size = np.take(table.cell_size_m, m, axis=0)
    active = np.flatnonzero(size[:, 1] > 0.0)
    if active.size == 0:
        return factor
    m, size, fp = m[active], size[active], footprint_m[active]
    row, fv = _lattice(uv[active, 1] / size[:, 1])
    shift = _unit(_hash2(row, row, 3001), 0).astype(np.float64)
    col, fu = _lattice(uv[active, 0] / size[:, 0] + shift)
    h = _hash2(col, row, 3002)
    tone = (_unit(h, 0) * 2.0 - 1.0) * table.cell_tone[m]
    resolved = _band_weight(size[:, 1], fp)
    joint = table.joint_width_m[m]
    distance_m = np.minimum(np.minimum(fu, 1.0 - fu) * size[:, 0], np.minimum(fv, 1.0 - fv) * size[:, 1])
    in_joint = _coverage(joint - distance_m, fp)
    mean_joint = np.clip(2.0 * joint / size[:, 0] + 2.0 * joint / size[:, 1], 0.0, 1.0).astype(np.float32)
    joint_share = resolved * in_joint + (1.0 - resolved) * mean_joint
    factor[active] = (1.0 + resolved * tone) * (1.0 - table.joint_darkening[m] * joint_share)
    return factor


def _windows(table: TextureTable, m: IntArray, uv: FloatArray, footprint_m: FloatArray) -> Float32Array:
    """Brightness factor of the window layer (1 where a material has none)."""
    factor = np.ones(len(m), dtype=np.float32)
    cell = np.take(table.window_cell_m, m, axis=0)
    active = np.flatnonzero(cell[:, 1] > 0.0)
    if active.size == 0:
        return factor
    m, cell, fp = m[active], cell[active], footprint_m[active]
    row, fv = _lattice(uv[active, 1] / cell[:, 1])
    shift = _unit(_hash2(row, row, 5001), 0).astype(np.float64)
    col, fu = _lattice(uv[active, 0] / cell[:, 0] + shift)
    h = _hash2(col, row, 5002)
    fraction = np.take(table.window_fraction, m, axis=0)
    half_u = 0.5 * fraction[:, 0] * (0.7 + 0.6 * _unit(h, 0))
    half_v = 0.5 * fraction[:, 1] * (0.7 + 0.6 * _unit(h, 1))
    centre_u = 0.5 + (0.5 - half_u) * (_unit(h, 2) - 0.5)
    present = (_unit(h, 3) < table.window_density[m]).astype(np.float32)
    darkening = table.window_darkening[m] * (0.6 + 0.8 * _unit(_mix(h.copy()), 0))
    inside_u = (half_u - np.abs(fu - centre_u)) * cell[:, 0]
    inside_v = (half_v - np.abs(fv - 0.5)) * cell[:, 1]
    cover = _coverage(inside_u, fp) * _coverage(inside_v, fp)
    resolved = _band_weight(2.0 * np.minimum(half_u * cell[:, 0], half_v * cell[:, 1]), fp)
    mean_cover = table.window_density[m] * fraction[:, 0] * fraction[:, 1]
    factor[active] = 1.0 - darkening * (resolved * present * cover + (1.0 - resolved) * mean_cover)
    return factor


def _specks(table: TextureTable, m: IntArray, uv: FloatArray, footprint_m: FloatArray) -> Float32Array:
    """Brightness factor of the speck layers (1 where a material has none)."""
    factor = np.ones(len(m), dtype=np.float32)
    for grid in range(int(table.speck_grids.max(initial=0))):
        active = np.flatnonzero((table.speck_spacing_m[m] > 0.0) & (table.speck_grids[m] > grid))
        if active.size == 0:
            break
        factor[active] *= _speck_grid(table, m[active], uv[active], footprint_m[active], grid)
    return factor


def _speck_grid(table: TextureTable, m: IntArray, uv: FloatArray, fp: FloatArray, grid: int) -> Float32Array:
    spacing = table.speck_spacing_m[m] * 3.1**grid
    u, v = _rotated(uv, 0.9 + 1.7 * grid, spacing)
    iu, fu = _lattice(u)
    iv, fv = _lattice(v)
    h = _hash2(iu, iv, 4001 + grid)
    radius = 0.08 + 0.17 * _unit(h, 2)
    centre_u = radius + (1.0 - 2.0 * radius) * _unit(h, 0)
    centre_v = radius + (1.0 - 2.0 * radius) * _unit(h, 1)
    present = (_unit(h, 3) < table.speck_density[m]).astype(np.float32)
    sign = np.where((h & np.uint32(1 << 20)) > 0, np.float32(1.0), np.float32(-1.0))
    tone = sign * table.speck_tone[m] * (0.5 + 0.5 * _unit(_mix(h.copy()), 0))
    distance = np.hypot(fu - centre_u, fv - centre_v) * spacing
    resolved = _band_weight(2.0 * radius * spacing, fp)
    inside = _coverage(radius * spacing - distance, fp)
    mean_cover = np.float32(np.pi) * radius * radius
    return np.asarray(1.0 + present * tone * (resolved * inside + (1.0 - resolved) * mean_cover), dtype=np.float32)


def _photo(table: TextureTable, m: IntArray, uv: FloatArray, footprint_m: FloatArray) -> Float32Array:
    """Colour factor of the photo layer, (M, 3) (1 where a material has none)."""
    factor = np.ones((len(m), 3), dtype=np.float32)
    index = table.photo_index[m]
    active = np.flatnonzero(index >= 0)
    if active.size == 0:
        return factor
    photos = _photos()
    m, p, fp = m[active], index[active], footprint_m[active]
    scale = table.photo_m_per_px[m]
    px = (uv[active] - np.take(table.photo_origin_m, m, axis=0)) / scale[:, None]
    level = np.clip(np.log2(np.maximum(fp / scale, 1e-9)), 0.0, _MIP_LEVELS - 1.0)
    low = np.floor(level).astype(np.int64)
    high = np.minimum(low + 1, _MIP_LEVELS - 1)
    blend = (level - low).astype(np.float32)[:, None]
    colour = _sample_level(photos, p, low, px) * (1.0 - blend) + _sample_level(photos, p, high, px) * blend
    colour = _rotate_hue(colour, table.photo_hue_cos[m], table.photo_hue_sin[m])
    weight = table.photo_weight[m][:, None]
    factor[active] = 1.0 + weight * (2.0 * colour - 1.0)
    return factor


def _mirrored(x: Float32Array, size: Float32Array) -> Float32Array:
    """Mirrored-repeat addressing: fold continuous coordinates into [0, size] (a triangle wave)."""
    period = np.float32(2.0) * size
    folded = x - period * np.floor(x / period)
    return np.asarray(size - np.abs(folded - size), dtype=np.float32)


def _sample_level(photos: _Photos, p: IntArray, level: IntArray, px: FloatArray) -> Float32Array:
    """Bilinear lookup at level `level` of photo `p`, at full-resolution pixel coordinates `px` (centres at +0.5)."""
    width, height, offset = photos.width[p, level], photos.height[p, level], photos.offset[p, level]
    inverse = np.exp2(-level.astype(np.float32))
    x = _mirrored((px[:, 0] * inverse).astype(np.float32), width.astype(np.float32)) - np.float32(0.5)
    y = _mirrored((px[:, 1] * inverse).astype(np.float32), height.astype(np.float32)) - np.float32(0.5)
    x0, y0 = np.floor(x), np.floor(y)
    tx, ty = (x - x0)[:, None], (y - y0)[:, None]
    xi, yi = x0.astype(np.int64), y0.astype(np.int64)
    xa, xb = np.clip(xi, 0, width - 1), np.clip(xi + 1, 0, width - 1)
    ya, yb = np.clip(yi, 0, height - 1), np.clip(yi + 1, 0, height - 1)
    row_a, row_b = offset + ya * width, offset + yb * width
    texels = photos.texels
    top = np.take(texels, row_a + xa, axis=0)
    top += (np.take(texels, row_a + xb, axis=0) - top) * tx
    bottom = np.take(texels, row_b + xa, axis=0)
    bottom += (np.take(texels, row_b + xb, axis=0) - bottom) * tx
    top += (bottom - top) * ty
    return top


def albedo(table: TextureTable, material_ids: IntArray, uv_m: FloatArray, footprint_m: FloatArray) -> Float32Array:
    """Surface colour (M, 3), display RGB in [0, 1], of surface points.

    `material_ids` (M,) index the table; `uv_m` (M, 2) are the points' texture coordinates (metres);
    `footprint_m` (M,) is the size of the pixel on the surface (metres), which band-limits the layers.
    """
    m = np.asarray(material_ids, dtype=np.int64)
    uv = np.asarray(uv_m, dtype=np.float64)
    footprint = np.asarray(footprint_m, dtype=np.float64)
    colour = _macro_mix(table, m, uv)
    brightness = (1.0 + _detail(table, m, uv, footprint)) * _cells(table, m, uv, footprint)
    brightness *= _windows(table, m, uv, footprint)
    brightness *= _specks(table, m, uv, footprint)
    colour *= np.maximum(brightness, 0.0)[:, None]
    colour *= _photo(table, m, uv, footprint)
    return np.clip(colour, 0.0, 1.0).astype(np.float32)
