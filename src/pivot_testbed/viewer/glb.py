"""A minimal binary glTF 2.0 (GLB) writer for one textured, unlit, double-sided set of quads.

This is how all of a trajectory's frustum thumbnails reach the browser in one message: the quads are
the frustums' image planes in world coordinates (ENU, metres) and the texture is a JPEG atlas
(`thumbnails.pack_atlases`). The material uses `KHR_materials_unlit`, so thumbnails keep their
colours under any lighting.
"""

from __future__ import annotations

import io
import json
import struct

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


def encode_jpeg(image: NDArray[np.uint8], quality: int = 85) -> bytes:
    """(H, W, 3) uint8 as JPEG bytes."""
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="JPEG", quality=quality)
    return buffer.getvalue()


def _padded(data: bytes, fill: bytes = b"\0") -> bytes:
    return data + fill * (-len(data) % 4)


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
    offsets = np.cumsum([0] + [len(_padded(b)) for b in blobs]).tolist()
    document = {
        "asset": {"version": "2.0", "generator": "pivot_testbed.viewer.glb"},
        "extensionsUsed": ["KHR_materials_unlit"],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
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
        "buffers": [{"byteLength": offsets[-1]}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": offsets[i], "byteLength": len(blob)} for i, blob in enumerate(blobs)
        ],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": _FLOAT,
                "count": len(positions),
                "type": "VEC3",
                "min": positions.min(axis=0).tolist(),
                "max": positions.max(axis=0).tolist(),
            },
            {"bufferView": 1, "componentType": _FLOAT, "count": len(positions), "type": "VEC2"},
            {"bufferView": 2, "componentType": _UINT32, "count": int(indices.size), "type": "SCALAR"},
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
