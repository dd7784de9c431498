"""Load time of `pivot view` at scale: 2,000 frames with thumbnails and 1,000,000 sparse points.

Builds such a scene in a temporary folder (the example scene's four trajectories scaled up, a small
JPEG per frame, a random point cloud), then times, in the same run:

- the viewer: from `start_viewer` (reading scene.json and the PLY included) to the server holding
  everything but the background work (points, frustums, segments, tables: "ready"), and to the
  thumbnails on every frustum and the charts drawn ("complete");
- a naive baseline: the same scene and point cloud, but each frame added on its own, one message at a
  time (a filled `add_camera_frustum` with its thumbnail for the optimized pose, a wireframe one for the
  measured pose, one `add_line_segments` for the error segment), as PIVOT v1 did;

and prints the ratio. Target: complete in under 5 s. With `--browser`, also times headless Chromium
(software WebGL) from opening the page to the viewer's controls being shown (needs `chromium`).

    .venv/bin/python benchmarks/viewer_load.py [--frames 2000] [--points 1000000] [--browser]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import viser
from PIL import Image
from scipy.spatial.transform import Rotation

from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene
from pivot_testbed.scene.points import PointCloud, write_points_ply
from pivot_testbed.viewer import Layer, SceneViewer, ViewerConfig, load_viewer_scene, start_viewer
from pivot_testbed.viewer.layers import frustum_shape
from pivot_testbed.viewer.thumbnails import load_image, thumbnail_size

IMAGE_SIZE_PX = (192, 108)
"""Width and height of the frame images written for the benchmark."""


def build_scene(folder: Path, frames: int, points: int, seed: int = 0) -> None:
    """The example scene with `frames` frames in all, a JPEG per frame and `points` random points."""
    scene = example_scene(seed=seed, frames_per_trajectory=max(1, frames // 4))
    scene = scene.model_copy(update={"points": "sparse/points.ply"})
    rng = np.random.default_rng(seed)
    width, height = IMAGE_SIZE_PX
    ramp = np.linspace(0, 255, width, dtype=np.float64)[None, :, None]
    for t, trajectory in enumerate(scene.trajectories):
        for i, frame in enumerate(trajectory.frames):
            path = folder / frame.image
            path.parent.mkdir(parents=True, exist_ok=True)
            tint = np.array([60 * t, 255 * i / len(trajectory.frames), 128.0])
            pixels = np.broadcast_to(0.5 * ramp + 0.5 * tint, (height, width, 3))
            Image.fromarray(np.clip(pixels, 0, 255).astype(np.uint8)).save(path, quality=85)
    positions = rng.normal(size=(points, 3)) * np.array([25.0, 25.0, 4.0])
    colors = rng.integers(0, 256, size=(points, 3), dtype=np.uint8)
    write_points_ply(folder / "sparse" / "points.ply", PointCloud(positions, colors))
    save_scene(scene, folder)


def time_viewer(folder: Path) -> tuple[float, float, SceneViewer]:
    """Seconds to ready and to complete, the URL, and the viewer (left running for the browser step)."""
    start = time.perf_counter()
    viewer = start_viewer(folder, ViewerConfig(port=0))
    ready = time.perf_counter() - start
    viewer.wait_until_complete()
    return ready, time.perf_counter() - start, viewer


def scene_nodes(viewer: SceneViewer) -> int:
    """How many scene nodes the viewer drew its points and frames with."""
    names = viewer.data.scene.trajectory_names
    layers = sum(viewer.layer_node(name, layer) is not None for name in names for layer in Layer)
    return layers + sum(len(viewer.thumbnail_nodes(name)) for name in names) + (viewer.points_node is not None)


def time_naive(folder: Path, thumbnail_px: int) -> tuple[float, int]:
    """Seconds to add the same scene frame by frame, one message per frustum and segment; the nodes added."""
    start = time.perf_counter()
    nodes = 1
    data = load_viewer_scene(folder)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        if data.cloud is not None:
            server.scene.add_point_cloud(
                "/points", data.cloud.positions_m.astype(np.float32), data.cloud.colors_rgb, precision="float32"
            )
        for trajectory in data.scene.trajectories:
            optimized_shape = frustum_shape(trajectory, PoseSource.OPTIMIZED)
            measured_shape = frustum_shape(trajectory, PoseSource.MEASURED)
            size_px = thumbnail_size(optimized_shape.aspect, thumbnail_px)
            for frame in trajectory.frames:
                name = f"/{frame.id}"
                measured, optimized = frame.pose(PoseSource.MEASURED), frame.pose(PoseSource.OPTIMIZED)
                if optimized is not None:
                    server.scene.add_camera_frustum(
                        f"{name}/optimized",
                        fov=optimized_shape.vertical_fov_rad,
                        aspect=optimized_shape.aspect,
                        image=load_image(folder / frame.image, size_px),
                        variant="filled",
                        wxyz=_wxyz(optimized.rotation),
                        position=optimized.position_m,
                    )
                    nodes += 1
                if measured is not None:
                    server.scene.add_camera_frustum(
                        f"{name}/measured",
                        fov=measured_shape.vertical_fov_rad,
                        aspect=measured_shape.aspect,
                        wxyz=_wxyz(measured.rotation),
                        position=measured.position_m,
                    )
                    nodes += 1
                if measured is not None and optimized is not None:
                    segment = np.stack([measured.position_m, optimized.position_m])[None]
                    server.scene.add_line_segments(f"{name}/error", segment, (255, 0, 0))
                    nodes += 1
        return time.perf_counter() - start, nodes
    finally:
        server.stop()


def _wxyz(rotation: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(rotation).as_quat(scalar_first=True)


def time_browser(url: str, scratch: Path) -> float:
    """Seconds from opening the page in headless Chromium to the viewer's controls being shown."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from tests.viewer.browser import Browser, find_chromium

    executable = find_chromium()
    if executable is None:
        raise SystemExit("--browser needs chromium on PATH (Debian package `chromium`)")
    with Browser(executable, scratch / "chromium", timeout_s=120.0) as browser:
        start = time.perf_counter()
        browser.navigate(url)
        browser.wait_for("document.body && document.body.innerText.includes('frustums for')", timeout_s=120.0)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2000)
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--browser", action="store_true", help="also time headless Chromium opening the page")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="pivot-viewer-bench-") as tmp:
        folder = Path(tmp) / "scene"
        start = time.perf_counter()
        build_scene(folder, args.frames, args.points)
        print(f"scene: {args.frames} frames, {args.points:,} points, built in {time.perf_counter() - start:.1f} s")
        naive_s, naive_nodes = time_naive(folder, ViewerConfig().thumbnail_px)
        ready_s, complete_s, viewer = time_viewer(folder)
        try:
            print(f"viewer: ready (points, frustums, segments, tables) in {ready_s:.2f} s")
            print(f"viewer: complete (every thumbnail, the charts) in {complete_s:.2f} s (target < 5 s)")
            print(f"naive per-frame messages: {naive_s:.2f} s; batched is {naive_s / complete_s:.1f}x faster")
            print(f"scene nodes: {scene_nodes(viewer)} batched, {naive_nodes:,} naive")
            if args.browser:
                browser_s = time_browser(viewer.url, Path(tmp))
                print(f"browser: page to controls shown in {browser_s:.2f} s (software WebGL)")
        finally:
            viewer.stop()


if __name__ == "__main__":
    main()
