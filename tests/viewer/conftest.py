"""A tiny scene to view: the example scene with a random point cloud and a small JPEG per frame."""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene
from pivot_testbed.scene.model import Scene
from pivot_testbed.scene.points import PointCloud, write_points_ply
from pivot_testbed.viewer import SceneViewer, ViewerConfig, start_viewer

POINTS = 5_000
_GLTF_MODES = {1: "lines", 4: "triangles"}


@dataclass(frozen=True)
class ColoredMesh:
    """What a `glb.colored_glb` GLB holds, read back independently of the writer."""

    mode: str
    positions: np.ndarray
    colors: np.ndarray
    """(V, 3) linear colours, as stored."""
    indices: np.ndarray
    opacity: float
    blended: bool


def read_colored_glb(glb: bytes) -> ColoredMesh:
    magic, version, length = struct.unpack("<III", glb[:12])
    assert (magic, version, length) == (0x46546C67, 2, len(glb))
    json_length, json_type = struct.unpack("<II", glb[12:20])
    assert json_type == 0x4E4F534A
    document = json.loads(glb[20 : 20 + json_length])
    bin_length, bin_type = struct.unpack("<II", glb[20 + json_length : 28 + json_length])
    assert bin_type == 0x004E4942
    binary = glb[28 + json_length : 28 + json_length + bin_length]
    (primitive,) = document["meshes"][0]["primitives"]
    material = document["materials"][primitive["material"]]
    assert "KHR_materials_unlit" in material["extensions"] and material["doubleSided"]

    def accessor(index: int, dtype: type, width: int) -> np.ndarray:
        spec = document["accessors"][index]
        view = document["bufferViews"][spec["bufferView"]]
        data = np.frombuffer(binary, dtype=dtype, count=spec["count"] * width, offset=view["byteOffset"])
        return data.reshape(spec["count"], width) if width > 1 else data

    attributes = primitive["attributes"]
    return ColoredMesh(
        mode=_GLTF_MODES[primitive["mode"]],
        positions=accessor(attributes["POSITION"], np.float32, 3),
        colors=accessor(attributes["COLOR_0"], np.float32, 3),
        indices=accessor(primitive["indices"], np.uint32, 1),
        opacity=material["pbrMetallicRoughness"]["baseColorFactor"][3],
        blended=material.get("alphaMode") == "BLEND",
    )


def write_images(scene: Scene, folder: Path, skip: set[str] | None = None) -> None:
    """A 64x36 JPEG per frame (colour by trajectory, brightness by index), except the frame ids in `skip`."""
    for t, trajectory in enumerate(scene.trajectories):
        for i, frame in enumerate(trajectory.frames):
            if skip and frame.id in skip:
                continue
            pixels = np.zeros((36, 64, 3), dtype=np.uint8)
            pixels[..., t % 3] = 255
            pixels[12:24, 20:44] = 40 * i % 256
            (folder / frame.image).parent.mkdir(parents=True, exist_ok=True)
            Image.fromarray(pixels).save(folder / frame.image, quality=90)


def write_points(folder: Path, count: int = POINTS, seed: int = 0) -> str:
    rng = np.random.default_rng(seed)
    positions = rng.normal(size=(count, 3)) * np.array([20.0, 20.0, 3.0])
    colors = rng.integers(0, 256, size=(count, 3), dtype=np.uint8)
    write_points_ply(folder / "sparse" / "points.ply", PointCloud(positions, colors))
    return "sparse/points.ply"


def write_viewer_scene(folder: Path, frames_per_trajectory: int = 6) -> Path:
    """The example scene (4 trajectories, 3 unregistered frames at 6 per trajectory) with points and images."""
    scene = example_scene(frames_per_trajectory=frames_per_trajectory)
    scene = scene.model_copy(update={"points": write_points(folder)})
    write_images(scene, folder)
    save_scene(scene, folder)
    return folder


@pytest.fixture(scope="module")
def scene_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_viewer_scene(tmp_path_factory.mktemp("viewer") / "scene")


@pytest.fixture()
def viewer(scene_folder: Path) -> Iterator[SceneViewer]:
    """A viewer of the tiny scene on a free localhost port, stopped at the end of the test."""
    running = start_viewer(scene_folder, ViewerConfig(port=0))
    try:
        running.wait_until_complete(timeout_s=60)
        yield running
    finally:
        running.stop()
