"""A minimal binary glTF 2.0 (GLB) writer for the viewer's unlit geometry: textured quads, coloured triangles or lines.

This is how a trajectory's frames reach the browser in a few messages: the frustums of a pose layer as
one mesh (filled: triangles; wireframe: line segments) with a colour per vertex, and its thumbnails as
quads on the frustums' image planes textured from a JPEG atlas (`thumbnails.pack_atlases`). Every
material uses `KHR_materials_unlit`: three.js draws it with its cheapest material, keeps the colours
under any lighting, and (measured with software WebGL) costs several times less per frame than viser's
lit batched meshes. Coordinates are world coordinates (ENU, metres).
"""

from __future__ import annotations

import io
import json
import struct
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from PIL import Image

_GLB_MAGIC = 0x46546C67
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942
_FLOAT = 5126
_UINT32 = 5125
_LINEAR = 9729
_LINEAR_MIPMAP_LINEAR = 9987
_CLAMP_TO_EDGE = 33071
PRIMITIVE_MODES = {"lines": 1, "triangles": 4}
"""glTF primitive modes by name."""


def encode_jpeg(image: NDArray[np.uint8], quality: int = 85) -> bytes:
    """(H, W, 3) uint8 as JPEG bytes."""
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="JPEG", quality=quality)
    return buffer.getvalue()


def srgb_to_linear(colors_rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    """sRGB uint8 colours as linear floats in [0, 1] (glTF vertex colours are linear; three.js shows them as sRGB)."""
    c = np.asarray(colors_rgb, dtype=np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def _padded(data: bytes, fill: bytes = b"\0") -> bytes:
    return data + fill * (-len(data) % 4)


def _position_accessor(positions: NDArray[np.float32]) -> dict[str, Any]:
    return {
        "bufferView": 0,
        "componentType": _FLOAT,
        "count": len(positions),
        "type": "VEC3",
        "min": positions.min(axis=0).tolist(),
        "max": positions.max(axis=0).tolist(),
    }


def _glb(document: dict[str, Any], blobs: list[bytes]) -> bytes:
    """A GLB of `document` with one buffer holding `blobs` (buffer view i = blob i)."""
    offsets = np.cumsum([0] + [len(_padded(b)) for b in blobs]).tolist()
    document = {
        "asset": {"version": "2.0", "generator": "pivot_testbed.viewer.glb"},
        "extensionsUsed": ["KHR_materials_unlit"],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        **document,
        "buffers": [{"byteLength": offsets[-1]}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": offsets[i], "byteLength": len(blob)} for i, blob in enumerate(blobs)
        ],
    }
    json_chunk = _padded(json.dumps(document, separators=(",", ":")).encode("utf-8"), b" ")
    bin_chunk = b"".join(_padded(blob) for blob in blobs)
    total = 12 + 8 + len(json_chunk) + 8 + len(bin_chunk)
    return b"".join(
        [
            struct.pack("<III", _GLB_MAGIC, 2, total),
            struct.pack("<II", len(json_chunk), _CHUNK_JSON),
            json_chunk,
            struct.pack("<II", len(bin_chunk), _CHUNK_BIN),
            bin_chunk,
        ]
    )


def textured_quads_glb(corners_m: NDArray[np.float64], uv_rects: NDArray[np.float64], jpeg: bytes) -> bytes:
    """A GLB of M quads textured from one JPEG.

    Args:
        corners_m: (M, 4, 3) quad corners (top-left, top-right, bottom-right, bottom-left of the image).
        uv_rects: (M, 4) texture rectangles u0, v0, u1, v1 (v down from the top of the texture).
        jpeg: the texture.
    """
    count = len(corners_m)
    if corners_m.shape != (count, 4, 3) or uv_rects.shape != (count, 4) or count == 0:
        raise ValueError(
            f"expected (M, 4, 3) corners and (M, 4) rectangles, M > 0, got {corners_m.shape}, {uv_rects.shape}"
        )
    positions = corners_m.reshape(-1, 3).astype(np.float32)
    u0, v0, u1, v1 = uv_rects.T
    uvs = np.stack([np.stack([u0, v0], 1), np.stack([u1, v0], 1), np.stack([u1, v1], 1), np.stack([u0, v1], 1)], 1)
    base = 4 * np.arange(count, dtype=np.uint32)[:, None]
    indices = (base + np.array([0, 1, 2, 0, 2, 3], dtype=np.uint32)).astype(np.uint32)
    blobs = [positions.tobytes(), uvs.reshape(-1, 2).astype(np.float32).tobytes(), indices.tobytes(), jpeg]
    document = {
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "materials": [
            {
                "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0},
                "doubleSided": True,
                "extensions": {"KHR_materials_unlit": {}},
            }
        ],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [
            {"magFilter": _LINEAR, "minFilter": _LINEAR_MIPMAP_LINEAR, "wrapS": _CLAMP_TO_EDGE, "wrapT": _CLAMP_TO_EDGE}
        ],
        "images": [{"bufferView": 3, "mimeType": "image/jpeg"}],
        "accessors": [
            _position_accessor(positions),
            {"bufferView": 1, "componentType": _FLOAT, "count": len(positions), "type": "VEC2"},
            {"bufferView": 2, "componentType": _UINT32, "count": int(indices.size), "type": "SCALAR"},
        ],
    }
    return _glb(document, blobs)


def colored_glb(
    vertices_m: NDArray[np.float64],
    colors_rgb: NDArray[np.uint8],
    indices: NDArray[np.integer[Any]],
    mode: Literal["triangles", "lines"],
    opacity: float = 1.0,
) -> bytes:
    """A GLB of one unlit, double-sided primitive with a colour per vertex.

    Args:
        vertices_m: (V, 3) positions.
        colors_rgb: (V, 3) uint8 sRGB colours (stored linear, as glTF wants).
        indices: (K, 3) triangles or (K, 2) line segments, indices into the vertices.
        mode: "triangles" (filled) or "lines" (1-pixel line segments).
        opacity: below 1, the primitive is alpha-blended at this opacity.
    """
    width = {"triangles": 3, "lines": 2}[mode]
    count = len(vertices_m)
    if vertices_m.shape != (count, 3) or colors_rgb.shape != (count, 3) or count == 0:
        raise ValueError(f"expected (V, 3) vertices and colours, V > 0, got {vertices_m.shape}, {colors_rgb.shape}")
    flat = np.asarray(indices).reshape(-1, width).astype(np.uint32)
    if len(flat) == 0 or int(flat.max()) >= count:
        raise ValueError(f"expected {mode} indexing {count} vertices, got {len(flat)} with max {flat.max(initial=0)}")
    positions = vertices_m.astype(np.float32)
    blobs = [positions.tobytes(), srgb_to_linear(colors_rgb).tobytes(), flat.tobytes()]
    material: dict[str, Any] = {
        "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, float(opacity)], "metallicFactor": 0.0},
        "doubleSided": True,
        "extensions": {"KHR_materials_unlit": {}},
    }
    if opacity < 1.0:
        material["alphaMode"] = "BLEND"
    primitive = {"attributes": {"POSITION": 0, "COLOR_0": 1}, "indices": 2, "material": 0}
    primitive["mode"] = PRIMITIVE_MODES[mode]
    document = {
        "meshes": [{"primitives": [primitive]}],
        "materials": [material],
        "accessors": [
            _position_accessor(positions),
            {"bufferView": 1, "componentType": _FLOAT, "count": count, "type": "VEC3"},
            {"bufferView": 2, "componentType": _UINT32, "count": int(flat.size), "type": "SCALAR"},
        ],
    }
    return _glb(document, blobs)
