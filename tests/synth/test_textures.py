"""Procedural textures: photos load offline, noise is deterministic, nothing repeats, detail is band-limited."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter

from pivot_testbed.synth.textures import PHOTO_NAMES, TextureTable, albedo, photo_size_px, value_noise
from pivot_testbed.synth.world import World


def secondary_autocorrelation_peak(image: np.ndarray, exclude_px: float = 8.0) -> float:
    """Largest normalized autocorrelation of a high-passed image at shifts beyond `exclude_px` (1 = a copy)."""
    detail = image - gaussian_filter(image, 3.0)
    detail -= detail.mean()
    h, w = detail.shape
    spectrum = np.fft.rfft2(detail, s=(2 * h, 2 * w))
    correlation = np.fft.irfft2(np.abs(spectrum) ** 2, s=(2 * h, 2 * w))
    dy = np.fft.fftfreq(2 * h, 1.0 / (2 * h)).astype(int)[:, None]
    dx = np.fft.fftfreq(2 * w, 1.0 / (2 * w)).astype(int)[None, :]
    overlap = (h - np.abs(dy)) * (w - np.abs(dx))
    normalized = correlation / np.maximum(overlap, 1) / (correlation[0, 0] / (h * w))
    considered = (np.abs(dy) <= h // 2) & (np.abs(dx) <= w // 2) & (np.hypot(dy, dx) > exclude_px)
    return float(normalized[considered].max())


def ground_albedo(world: World, extent_m: float, step_m: float, footprint_m: float) -> np.ndarray:
    """Ground colour (grey) on a regular grid of east/north texture coordinates."""
    table = TextureTable.from_materials(world.materials)
    ground = next(i for i, m in enumerate(world.materials) if m.name == "ground")
    coords = np.arange(0.0, extent_m, step_m)
    u, v = np.meshgrid(coords, coords)
    uv = np.column_stack([u.ravel(), v.ravel()]) + world.face_uv_offset[world.face_material == ground][0]
    colour = albedo(table, np.full(len(uv), ground), uv, np.full(len(uv), footprint_m))
    return np.asarray(colour.mean(axis=1).reshape(len(coords), len(coords)), dtype=np.float64)


def test_every_photo_loads_offline() -> None:
    for name in PHOTO_NAMES:
        width, height = photo_size_px(name)
        assert width >= 300 and height >= 170, name


def test_value_noise_is_deterministic_bounded_and_salted() -> None:
    rng = np.random.default_rng(0)
    u, v = rng.uniform(-1e4, 1e4, (2, 100_000))
    a = value_noise(u, v, 7)
    np.testing.assert_array_equal(a, value_noise(u, v, 7))
    assert a.min() >= -1.0 and a.max() <= 1.0 and abs(float(a.mean())) < 0.01
    assert np.corrcoef(a, value_noise(u, v, 8))[0, 1] < 0.02
    # Continuous: nearby points have nearby values.
    assert np.abs(value_noise(u + 1e-4, v, 7) - a).max() < 1e-3


def test_ground_texture_never_repeats(world: World) -> None:
    """40 m of ground at 5 cm: no shifted copy of the detail anywhere; a tiled control is caught at once."""
    image = ground_albedo(world, 40.0, 0.05, 0.05)
    assert secondary_autocorrelation_peak(image) < 0.2
    tiled = np.tile(image[:100, :100], (8, 8)) + np.random.default_rng(0).normal(0.0, 0.01, (800, 800))
    assert secondary_autocorrelation_peak(tiled) > 0.8


def test_distant_patches_look_different(world: World) -> None:
    image = ground_albedo(world, 40.0, 0.05, 0.05)
    image -= gaussian_filter(image, 3.0)
    patches = [image[r : r + 64, c : c + 64].ravel() for r in range(0, 800, 160) for c in range(0, 800, 160)]
    correlation = np.corrcoef(np.stack(patches))
    assert np.abs(correlation[np.triu_indices(len(patches), 1)]).max() < 0.25


def test_detail_is_band_limited_by_the_footprint(world: World) -> None:
    """Sample-to-sample change at 1 cm spacing: strong for a 1 cm footprint, mostly smoothed away for 30 cm."""

    def roughness(footprint_m: float) -> float:
        return float(np.abs(np.diff(ground_albedo(world, 4.0, 0.01, footprint_m), axis=1)).mean())

    assert roughness(0.01) > 5.0 * roughness(0.3)
