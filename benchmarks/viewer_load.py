"""Load time of `pivot view` at scale: 2,000 frames with thumbnails and 1,000,000 sparse points.

Builds such a scene in a temporary folder (the example scene's four trajectories scaled up, a small
JPEG per frame, a random point cloud), then times, in the same run:

- the server: from `start_viewer` (reading scene.json and the PLY included) to the server holding
  everything but the background work (points, frustums, segments, tables: "ready"), and to the
  thumbnails on every frustum and the charts drawn ("complete"); against a naive baseline that adds
  each frame on its own, one message at a time (a filled `add_camera_frustum` with its thumbnail for the
  optimized pose, a wireframe one for the measured pose, one `add_line_segments` for the error segment),
  as PIVOT v1 did;
- with `--browser`, the whole load in headless Chromium (software WebGL, SwiftShader; needs Debian's
  `chromium`), for the viewer as it is ("after") and as it was before these changes ("before": every
  point of the cloud drawn at first, as float32, and each pose layer as one of viser's lit instanced
  meshes, `add_batched_meshes_simple`), and for the viewer with its point budget raised to the whole
  cloud, interleaved round by round so that all see the same machine load.

A browser run starts with Chromium already open on a blank page and its clock at `start_viewer`, so
"usable" and "complete" include the server's work. The page is **usable** when all of these hold:

1. the control panel is shown with its status lines ("frustums for N of M frames", "showing N of M
   points");
2. the browser's scene graph holds every node of the initial view, each with its geometry loaded:
   the point cloud and every visible pose layer and error segments of every trajectory;
3. the renderer has drawn each of those (a hook on three.js's `onAfterRender` of every visible mesh,
   line and point object under them), the point cloud with every point within the budget, and the
   frame is finished (the page answers again: with software WebGL a frame's task ends when SwiftShader
   has rendered it).

It is **complete** when, in addition, every thumbnail atlas is loaded in the browser and drawn. After
that the benchmark times a few forced frames (ms per frame: how the page responds once loaded) and
checks a screenshot: the 3D canvas must not be blank (pixel standard deviation above 8, as
`tests/viewer/test_browser.py` checks).

    .venv/bin/python benchmarks/viewer_load.py [--frames 2000] [--points 1000000] [--browser] [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import viser
from PIL import Image
from scipy.spatial.transform import Rotation

import pivot_testbed.viewer.app as viewer_app
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene
from pivot_testbed.scene.points import PointCloud, write_points_ply
from pivot_testbed.viewer import Layer, SceneViewer, ViewerConfig, load_viewer_scene, start_viewer
from pivot_testbed.viewer.frame_nodes import FILLED_OPACITY, FrameClick, FrustumLayer, TrajectoryNodes
from pivot_testbed.viewer.layers import frustum_shape, frustum_vertices, point_subset
from pivot_testbed.viewer.thumbnails import load_image, thumbnail_size

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.viewer.browser import Browser, find_chromium

IMAGE_SIZE_PX = (192, 108)
"""Width and height of the frame images written for the benchmark."""
TARGET_S = 5.0
DRAWN_STD = 8.0
CANVAS_REGION = (slice(160, 800), slice(0, 860))
"""Rows and columns of the 1280x800 page that only the 3D canvas covers (as in tests/viewer/test_browser.py)."""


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


# The viewer before these changes, for the same-run comparison.


class LitInstancedNodes(TrajectoryNodes):
    """The previous frame layers: each pose layer one of viser's lit instanced meshes (standard material)."""

    def _add_frustum_layer(self, drawn: FrustumLayer, visible: bool, on_click: FrameClick) -> viser.SceneNodeHandle:
        vertices, faces = drawn.shape.mesh()
        drawn.vertices_m = frustum_vertices(drawn.instances, drawn.shape, drawn.size_m)
        node = self._scene_api.add_batched_meshes_simple(
            f"{self.root}/{drawn.layer.value}",
            vertices,
            faces,
            batched_wxyzs=drawn.instances.wxyz,
            batched_positions=drawn.instances.positions_m,
            batched_scales=np.full(len(drawn), drawn.size_m),
            batched_colors=drawn.colors,
            wireframe=not drawn.filled,
            opacity=FILLED_OPACITY if drawn.filled else None,
            side="double",
            lod="off",
            cast_shadow=False,
            receive_shadow=False,
            visible=visible,
        )
        node.on_click(partial(self._clicked_frustum, drawn, on_click))
        drawn.node = node
        return node

    def _update_frustum_layer(self, drawn: FrustumLayer) -> None:
        if isinstance(drawn.node, viser.BatchedMeshHandle):
            drawn.vertices_m = frustum_vertices(drawn.instances, drawn.shape, drawn.size_m)
            drawn.node.batched_colors = drawn.colors
            drawn.node.batched_scales = np.full(len(drawn), drawn.size_m)


@dataclass(frozen=True)
class Variant:
    name: str
    config: ViewerConfig
    previous: bool = False
    """Draw the frame layers as before (`LitInstancedNodes`)."""


@contextmanager
def frame_nodes_of(variant: Variant) -> Iterator[None]:
    if not variant.previous:
        yield
        return
    viewer_app.TrajectoryNodes = LitInstancedNodes  # type: ignore[misc]
    try:
        yield
    finally:
        viewer_app.TrajectoryNodes = TrajectoryNodes  # type: ignore[misc]


def launch(folder: Path, variant: Variant) -> SceneViewer:
    with frame_nodes_of(variant):
        return start_viewer(folder, variant.config)


# Server side.


def time_viewer(folder: Path) -> tuple[float, float, SceneViewer]:
    """Seconds to ready and to complete, and the viewer (stop it)."""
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


def time_naive(folder: Path, thumbnail_px: int, point_budget: int) -> tuple[float, int]:
    """Seconds to add the scene frame by frame (one message per frustum and segment) as PIVOT v1 did; the nodes."""
    start = time.perf_counter()
    nodes = 1
    data = load_viewer_scene(folder)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        if data.cloud is not None:
            indices = point_subset(len(data.cloud), point_budget)
            positions = data.cloud.positions_m[indices].astype(np.float32)
            server.scene.add_point_cloud("/points", positions, data.cloud.colors_rgb[indices], precision="float32")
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


# Browser side.


DRAWN_HOOK_JS = """(() => {
  // Marks every three.js object the renderer draws (`__pivotDrawn`): through Object3D.prototype's
  // onAfterRender, patched as soon as the viewer's scene exists, and on each object that overrides it.
  const mark = (previous) => function (...args) {
    this.__pivotDrawn = true;
    return previous.apply(this, args);
  };
  let base = null;
  setInterval(() => {
    const m = window.__viserMutable;
    if (!m || !m.scene) return;
    if (base === null) {
      let prototype = Object.getPrototypeOf(m.scene);
      while (prototype && !Object.prototype.hasOwnProperty.call(prototype, "onAfterRender")) {
        prototype = Object.getPrototypeOf(prototype);
      }
      if (!prototype) return;
      base = prototype.onAfterRender = mark(prototype.onAfterRender);
    }
    m.scene.traverse((o) => {
      if (o.onAfterRender !== base && !o.__pivotHooked) {
        o.__pivotHooked = true;
        o.onAfterRender = mark(o.onAfterRender);
      }
    });
  }, 10);
})()"""


def _drawn_js(names: list[str], points: int) -> str:
    """JS: whether the controls are shown and every drawable under the named nodes has been drawn."""
    return f"""((names, points) => {{
  const m = window.__viserMutable;
  if (!m || !document.body) return false;
  const text = document.body.innerText;
  if (!(text.includes('frustums for') && text.includes(' points'))) return false;
  const shown = (o) => {{ for (; o; o = o.parent) if (!o.visible) return false; return true; }};
  return names.every((name) => {{
    const root = m.nodeRefFromName[name];
    if (!root) return false;
    let drawables = 0, drawn = 0;
    root.traverse((o) => {{
      if (!(o.isMesh || o.isLine || o.isPoints) || !shown(o)) return;
      drawables++;
      const current = !o.isPoints || o.geometry.attributes.position.count === points;
      if (o.__pivotDrawn && current) drawn++;
    }});
    return drawables > 0 && drawn === drawables;
  }});
}})({json.dumps(names)}, {points})"""


FRAME_TIME_JS = """new Promise((resolve) => {
  const m = window.__viserMutable, times = [];
  let last = performance.now();
  const tick = () => {
    const now = performance.now();
    times.push(now - last);
    last = now;
    if (times.length > 4) { resolve(times.slice(1)); return; }
    m.requestRender();
    requestAnimationFrame(tick);
  };
  m.requestRender();
  requestAnimationFrame(tick);
})"""


def _poll(browser: Browser, expression: str, timeout_s: float = 180.0) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = browser.evaluate(expression)
        if value is not None and value is not False:
            return value
        time.sleep(0.05)
    raise TimeoutError(f"page never satisfied: {expression[:200]}")


def initial_nodes(viewer: SceneViewer) -> tuple[list[str], list[str]]:
    """The node names of the initial view (visible points and frame layers) and of the thumbnails."""
    points = viewer.points_node
    shown, thumbnails = [points.name] if points is not None and points.visible else [], []
    for name in viewer.data.scene.trajectory_names:
        nodes = [viewer.layer_node(name, layer) for layer in Layer]
        shown += [node.name for node in nodes if node is not None and node.visible]
        thumbnails += [node.name for node in viewer.thumbnail_nodes(name) if node.visible]
    return shown, thumbnails


@dataclass(frozen=True)
class BrowserRun:
    ready_s: float
    usable_s: float
    complete_s: float
    frame_ms: float
    points_shown: int
    points_mb: float
    canvas_std: float


def time_browser(folder: Path, variant: Variant, scratch: Path, executable: str) -> BrowserRun:
    """One load of the page in a fresh headless Chromium, timed from `start_viewer` (see the module docstring)."""
    with Browser(executable, scratch, timeout_s=180.0) as browser:
        time.sleep(0.5)  # let Chromium settle on its blank page
        start = time.perf_counter()
        viewer = launch(folder, variant)
        try:
            ready_s = time.perf_counter() - start
            browser.call("Page.addScriptToEvaluateOnNewDocument", source=DRAWN_HOOK_JS)
            browser.navigate(viewer.url)
            points = viewer.points_node
            shown = 0 if points is None or not points.visible else len(points.points)
            names, thumbnails = initial_nodes(viewer)
            _poll(browser, _drawn_js(names, shown))
            usable_s = time.perf_counter() - start
            viewer.wait_until_complete(timeout_s=180.0)
            names, thumbnails = initial_nodes(viewer)
            _poll(browser, _drawn_js(names + thumbnails, shown))
            complete_s = time.perf_counter() - start
            result = browser.call("Runtime.evaluate", expression=FRAME_TIME_JS, awaitPromise=True, returnByValue=True)
            frame_ms = statistics.median(result["result"]["value"])
            page = browser.screenshot()
            points_mb = 0.0 if points is None else (points.points.nbytes + points.colors.nbytes) / 1e6
            canvas_std = float(page[CANVAS_REGION].astype(np.float64).std())
            return BrowserRun(ready_s, usable_s, complete_s, frame_ms, shown, points_mb, canvas_std)
        finally:
            viewer.stop()


def _spread(values: list[float], unit: str = "s", digits: int = 2) -> str:
    median = statistics.median(values)
    return f"{median:.{digits}f} {unit} (range {min(values):.{digits}f}-{max(values):.{digits}f})"


def run_browser(folder: Path, rounds: int, points: int, tmp: Path) -> None:
    executable = find_chromium()
    if executable is None:
        raise SystemExit("--browser needs chromium on PATH (Debian package `chromium`)")
    after = ViewerConfig(port=0)
    variants = [
        Variant("before", ViewerConfig(port=0, point_budget=points, point_precision="float32"), previous=True),
        Variant("after", after),
        Variant("after, all points", ViewerConfig(port=0, point_budget=points)),
    ]
    runs: dict[str, list[BrowserRun]] = {v.name: [] for v in variants}
    for round_index in range(rounds):
        for variant in variants:
            run = time_browser(folder, variant, tmp / f"chromium-{round_index}-{len(runs[variant.name])}", executable)
            runs[variant.name].append(run)
            print(
                f"  round {round_index + 1} {variant.name:>17}: usable {run.usable_s:5.2f} s, complete"
                f" {run.complete_s:5.2f} s, {run.frame_ms:5.0f} ms/frame (server ready {run.ready_s:.2f} s;"
                f" load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)",
                flush=True,
            )
    print("browser (headless Chromium, software WebGL), from start_viewer, median of", rounds, "rounds:")
    for variant in variants:
        done = runs[variant.name]
        first = done[0]
        blank = [r.canvas_std for r in done if r.canvas_std <= DRAWN_STD]
        print(
            f"  {variant.name:>17}: {first.points_shown:,} points ({first.points_mb:.1f} MB);"
            f" usable {_spread([r.usable_s for r in done])}, complete {_spread([r.complete_s for r in done])},"
            f" {_spread([r.frame_ms for r in done], 'ms', 0)} per frame"
            + (f"; BLANK canvas in {len(blank)} runs" if blank else "")
        )
    before = statistics.median(r.usable_s for r in runs["before"])
    usable = statistics.median(r.usable_s for r in runs["after"])
    complete = statistics.median(r.complete_s for r in runs["after"])
    verdict = "met" if usable < TARGET_S else "NOT met"
    print(
        f"usable page: {usable:.2f} s against {before:.2f} s before ({before / usable:.1f}x);"
        f" target < {TARGET_S:.0f} s {verdict}; complete (every thumbnail drawn) {complete:.2f} s"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2000)
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--browser", action="store_true", help="also time headless Chromium loading the page")
    parser.add_argument("--rounds", type=int, default=3, help="browser rounds (each loads every variant once)")
    parser.add_argument("--skip-server", action="store_true", help="skip the server-side comparison")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="pivot-viewer-bench-") as tmp:
        folder = Path(tmp) / "scene"
        start = time.perf_counter()
        build_scene(folder, args.frames, args.points)
        print(f"scene: {args.frames} frames, {args.points:,} points, built in {time.perf_counter() - start:.1f} s")
        if not args.skip_server:
            naive_s, naive_nodes = time_naive(folder, ViewerConfig().thumbnail_px, args.points)
            ready_s, complete_s, viewer = time_viewer(folder)
            try:
                print(f"server: ready (points, frustums, segments, tables) in {ready_s:.2f} s")
                print(f"server: complete (every thumbnail, the charts) in {complete_s:.2f} s")
                print(f"naive per-frame messages: {naive_s:.2f} s; batched is {naive_s / complete_s:.1f}x faster")
                print(f"scene nodes: {scene_nodes(viewer)} batched, {naive_nodes:,} naive")
            finally:
                viewer.stop()
        if args.browser:
            run_browser(folder, args.rounds, args.points, Path(tmp))


if __name__ == "__main__":
    main()
