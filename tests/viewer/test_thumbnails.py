"""Thumbnails (decoding, placeholders, atlases), the textured-quads GLB that carries them, the coloured GLBs."""

from __future__ import annotations

import io
import json
import struct
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from pivot_testbed.viewer.glb import colored_glb, encode_jpeg, srgb_to_linear, textured_quads_glb
from pivot_testbed.viewer.thumbnails import (
    PLACEHOLDER_GREY,
    ThumbnailCache,
    fit_size,
    load_image,
    pack_atlases,
    thumbnail_size,
)
from tests.viewer.conftest import read_colored_glb


@pytest.fixture()
def photo(tmp_path: Path) -> Path:
    """A 400x300 JPEG, red left half, blue right half."""
    pixels = np.zeros((300, 400, 3), dtype=np.uint8)
    pixels[:, :200, 0] = 255
    pixels[:, 200:, 2] = 255
    path = tmp_path / "photo.jpg"
    Image.fromarray(pixels).save(path, quality=95)
    return path


def test_thumbnail_sizes_keep_the_aspect() -> None:
    assert thumbnail_size(16 / 9, 96) == (96, 54)
    assert thumbnail_size(0.5, 96) == (48, 96)


def test_load_image_resizes_and_tolerates_bad_files(photo: Path, tmp_path: Path) -> None:
    image = load_image(photo, (40, 30))
    assert image is not None and image.shape == (30, 40, 3) and image.dtype == np.uint8
    assert image[15, 5, 0] > 200 and image[15, 35, 2] > 200
    assert fit_size(photo, 96) == (96, 72)
    broken = tmp_path / "broken.jpg"
    broken.write_bytes(b"not a jpeg")
    assert load_image(broken, (40, 30)) is None and fit_size(broken, 96) is None
    assert load_image(tmp_path / "missing.jpg", (40, 30)) is None


def test_cache_gives_placeholders_and_counts_them(photo: Path, tmp_path: Path) -> None:
    cache = ThumbnailCache(workers=2)
    images, unreadable = cache.get_many([photo, tmp_path / "missing.jpg", photo], (16, 12))
    assert unreadable == 1 and len(images) == 3
    assert (images[1] == PLACEHOLDER_GREY).all() and images[1].shape == (12, 16, 3)
    assert images[0] is images[2]  # decoded once
    small = ThumbnailCache(workers=1, max_entries=1)
    assert small.get_many([photo, tmp_path / "missing.jpg"], (16, 12))[1] == 1  # more than it holds: still served


def test_atlases_tile_thumbnails_and_split_at_the_size_limit() -> None:
    thumbnails = [np.full((10, 20, 3), i, dtype=np.uint8) for i in range(30)]
    atlases = pack_atlases(thumbnails, max_side_px=100)  # 5 columns x 10 rows = 50 per atlas
    assert len(atlases) == 1 and atlases[0].image.shape == (60, 100, 3)
    atlases = pack_atlases(thumbnails, max_side_px=50)  # 2 columns x 5 rows = 10 per atlas
    assert [len(a.uv_rects) for a in atlases] == [10, 10, 10]
    for atlas_index, atlas in enumerate(atlases):
        height, width = atlas.image.shape[:2]
        for i, (u0, v0, u1, v1) in enumerate(atlas.uv_rects):
            cell = atlas.image[round(v0 * height) : round(v1 * height), round(u0 * width) : round(u1 * width)]
            assert cell.shape == (10, 20, 3) and (cell == 10 * atlas_index + i).all()
    assert pack_atlases([]) == []


def _glb_json(glb: bytes) -> dict:
    magic, version, length = struct.unpack("<III", glb[:12])
    assert (magic, version, length) == (0x46546C67, 2, len(glb))
    chunk_length, chunk_type = struct.unpack("<II", glb[12:20])
    assert chunk_type == 0x4E4F534A
    return json.loads(glb[20 : 20 + chunk_length])


def test_glb_holds_textured_quads() -> None:
    corners = np.array(
        [[[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 0, 1], [2, 0, 1], [2, 1, 1], [0, 1, 1]]], dtype=float
    )
    rects = np.array([[0.0, 0.0, 0.5, 1.0], [0.5, 0.0, 1.0, 1.0]])
    jpeg = encode_jpeg(np.full((8, 16, 3), 128, dtype=np.uint8))
    glb = textured_quads_glb(corners, rects, jpeg)
    document = _glb_json(glb)
    assert document["images"][0]["mimeType"] == "image/jpeg"
    assert "KHR_materials_unlit" in document["materials"][0]["extensions"]
    scene = trimesh.load(io.BytesIO(glb), file_type="glb", process=False)
    mesh = next(iter(scene.geometry.values()))
    assert mesh.vertices.shape == (8, 3) and mesh.faces.shape == (4, 3)
    np.testing.assert_allclose(np.sort(mesh.vertices, axis=0), np.sort(corners.reshape(-1, 3), axis=0))
    np.testing.assert_allclose(mesh.visual.uv[:4, 0], [0.0, 0.5, 0.5, 0.0])
    with pytest.raises(ValueError):
        textured_quads_glb(np.zeros((0, 4, 3)), np.zeros((0, 4)), jpeg)


def test_colored_glb_holds_translucent_triangles_or_lines() -> None:
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    colors = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [128, 128, 128]], dtype=np.uint8)
    filled = read_colored_glb(colored_glb(vertices, colors, np.array([[0, 1, 2], [0, 2, 3]]), "triangles", 0.35))
    assert filled.mode == "triangles" and filled.blended and filled.opacity == pytest.approx(0.35)
    np.testing.assert_allclose(filled.positions, vertices)
    np.testing.assert_array_equal(filled.indices, [0, 1, 2, 0, 2, 3])
    np.testing.assert_allclose(filled.colors, srgb_to_linear(colors))
    assert filled.colors[3, 0] == pytest.approx(0.2159, abs=1e-4)  # sRGB 128 is linear 0.216
    lines = read_colored_glb(colored_glb(vertices, colors, np.array([[0, 1], [1, 2], [2, 3], [3, 0]]), "lines"))
    assert lines.mode == "lines" and not lines.blended and lines.opacity == 1.0
    np.testing.assert_array_equal(lines.indices, [0, 1, 1, 2, 2, 3, 3, 0])
    mesh = next(iter(trimesh.load(io.BytesIO(colored_glb(vertices, colors, np.array([[0, 1, 2]]), "triangles")),
                                  file_type="glb", process=False).geometry.values()))  # fmt: skip
    assert mesh.vertices.shape == (4, 3) and mesh.faces.tolist() == [[0, 1, 2]]  # another reader agrees
    with pytest.raises(ValueError):
        colored_glb(vertices, colors, np.array([[0, 1, 7]]), "triangles")  # an index past the vertices
    with pytest.raises(ValueError):
        colored_glb(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.uint8), np.zeros((0, 2)), "lines")
