"""The viewer itself: one viser server showing one scene, and what its controls do.

Scene graph (ENU world, metres, +z up): `/points` (the sparse cloud, at most the point budget, as
offsets from the cloud's centre, float16 where that is precise enough), `/trajectories/<name>/...` (each
trajectory's frames, see `viewer.frame_nodes`) and `/selected` (the clicked frame), so a scene of any
size is a few dozen scene nodes. The page is usable once the points, frustums and tables are in;
thumbnails, then the charts, follow from a background thread.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Literal

import numpy as np
import viser

from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.viewer.controls import Controls, Layer, build_controls, set_value
from pivot_testbed.viewer.figures import colorbar_image
from pivot_testbed.viewer.frame_nodes import FrustumLayer, TrajectoryNodes
from pivot_testbed.viewer.layers import (
    TRUE_POSE_RGB,
    ColorArray,
    ColorMode,
    ErrorScale,
    FloatArray,
    IntArray,
    Rgb,
    camera_extent,
    default_trajectory_colors,
    error_scale,
    frame_colors,
    frame_details,
    frustum_instances,
    frustum_selection,
    point_subset,
    trajectory_poses,
)
from pivot_testbed.viewer.loading import ViewerScene, contained_image, load_viewer_scene
from pivot_testbed.viewer.panels import ChartsPanel, FramePanel, ScenePanel
from pivot_testbed.viewer.tables import scene_row, trajectory_row
from pivot_testbed.viewer.thumbnails import (
    THUMBNAIL_LONG_SIDE_PX,
    ThumbnailCache,
    fit_size,
    load_image,
)

FRUSTUM_SIZE_FRACTION = 0.02
"""Default frustum depth as a fraction of the AABB diagonal of all camera centres."""
POINT_SIZE_FRACTION = 0.001
"""Default point size as a fraction of the diagonal of the cloud's 1-99 percentile box."""
SELECTED_RGB: Rgb = (255, 0, 64)
FRAME_IMAGE_LONG_SIDE_PX = 480
FLOAT16_MAX_ERROR_POINTS = 0.25
"""float16 positions are used when their rounding error stays under this fraction of the default point size."""
SELECTION_SOURCES = (PoseSource.OPTIMIZED, PoseSource.MEASURED, PoseSource.TRUE)
"""The pose a selected frame is marked at: the first it has."""


@dataclass(frozen=True)
class ViewerConfig:
    """How `pivot view` serves a scene."""

    host: str = "127.0.0.1"
    """Interface to bind; localhost unless told otherwise."""
    port: int = 8080
    """Port to bind (0: any free port); viser moves to the next free one if it is taken."""
    point_budget: int = 300_000
    """At most this many points are drawn at first (a fixed random sample); the point budget control raises it."""
    point_precision: Literal["auto", "float32"] = "auto"
    """How point positions are sent: "auto" sends them as float16 offsets from the cloud's centre when that
    rounds no coordinate by more than a quarter of the default point size (`half_precision_ok`), else float32."""
    frustum_budget: int = 2_000
    """At most this many frames get frustums (spread evenly over each trajectory)."""
    thumbnail_px: int = THUMBNAIL_LONG_SIDE_PX
    """Longest side of a frustum thumbnail, pixels."""


def _ignore_event(action: Callable[..., None], *args_and_event: Any) -> None:
    """Call `action` with the arguments bound before the GUI event, dropping the event."""
    action(*args_and_event[:-1])


def _robust_diagonal_m(positions_m: FloatArray, sample: int = 100_000) -> float:
    """Diagonal of the 1-99 percentile box of (N, 3) points (of an evenly strided sample of them), metres."""
    if len(positions_m) == 0:
        return 0.0
    low, high = np.percentile(positions_m[:: max(1, len(positions_m) // sample)], [1.0, 99.0], axis=0)
    return float(np.linalg.norm(high - low))


def half_precision_ok(offsets_m: FloatArray, point_size_m: float) -> bool:
    """Whether (N, 3) offsets from a centre survive float16: in range, no coordinate rounded by over a quarter point.

    float16 rounds a value in [2^e, 2^(e+1)) to a multiple of 2^(e-10), so by at most 2^(e-11): about
    1/2048 of the coordinate, largest for the largest one.
    """
    if len(offsets_m) == 0:
        return True
    largest = float(np.abs(offsets_m).max())
    if not np.isfinite(largest) or largest >= 65504.0:
        return False
    rounding_m = 2.0 ** (np.floor(np.log2(largest)) - 11.0) if largest > 0 else 0.0
    return bool(rounding_m <= FLOAT16_MAX_ERROR_POINTS * point_size_m)


class SceneViewer:
    """A running viewer of one scene. Build it with `start_viewer`; `stop()` ends the server.

    The public methods are what the controls do, so scripts and tests can drive the viewer the same way.
    """

    def __init__(self, data: ViewerScene, config: ViewerConfig) -> None:
        self.data = data
        self.config = config
        self._lock = threading.RLock()
        scene = data.scene
        poses = [trajectory_poses(t) for t in scene.trajectories]
        self.layers = [Layer.OPTIMIZED, Layer.MEASURED, Layer.ERRORS]
        if any(p.has(PoseSource.TRUE).any() for p in poses):
            self.layers.append(Layer.TRUE)
        self.default_colors = default_trajectory_colors(scene.trajectory_names)
        self._scales: dict[ColorMode, ErrorScale | None] = {
            mode: error_scale(poses, mode) for mode in (ColorMode.TRANSLATION_ERROR, ColorMode.ROTATION_ERROR)
        }
        self.mode = ColorMode.TRAJECTORY
        centre_m, diagonal_m = camera_extent(poses)
        self.frustum_size_m = FRUSTUM_SIZE_FRACTION * diagonal_m if diagonal_m > 0 else 1.0
        cloud = data.cloud
        self.point_count = 0 if cloud is None else len(cloud)
        cloud_diagonal_m = 0.0 if cloud is None else _robust_diagonal_m(cloud.positions_m)
        self.point_size_m = POINT_SIZE_FRACTION * (cloud_diagonal_m or diagonal_m or 100.0)
        self.point_centre_m = np.zeros(3)
        self.point_precision: Literal["float16", "float32"] = "float32"
        if cloud is not None and len(cloud):
            low, high = cloud.positions_m.min(axis=0), cloud.positions_m.max(axis=0)
            self.point_centre_m = (low + high) / 2.0
            half_extent = np.maximum(np.abs(low - self.point_centre_m), np.abs(high - self.point_centre_m))
            if config.point_precision == "auto" and half_precision_ok(half_extent[None], self.point_size_m):
                self.point_precision = "float16"
        self.unreadable_images = 0
        self._thumbnail_cache = ThumbnailCache()
        # One worker: the thumbnails of the initial view come first, then the charts (they share 2 cores with
        # the browser, and the scene matters first).
        self._background = ThreadPoolExecutor(max_workers=1, thread_name_prefix="pivot-viewer")
        self._thumbnail_job: Future[None] | None = None
        self._charts_job: Future[None] | None = None
        self._generation = 0
        self._points: viser.PointCloudHandle | None = None
        self._resetting = False

        self.server = serve(config.host, config.port, f"pivot view: {scene.name}")
        self._views: dict[str, TrajectoryNodes] = {}
        try:
            self._views = {
                t.name: TrajectoryNodes(self.server.scene, t, p) for t, p in zip(scene.trajectories, poses, strict=True)
            }
            self.server.scene.set_up_direction("+z")
            reach = max(diagonal_m, 10.0)
            self.server.initial_camera.position = tuple(centre_m + reach * np.array([0.0, -0.7, 0.55]))
            self.server.initial_camera.look_at = tuple(centre_m)
            self.server.initial_camera.up = (0.0, 0.0, 1.0)
            self.controls = self._build_gui()
            self.frustum_size_m = float(self.controls.frustum_size_m.value)  # the slider rounds it
            self._wire_controls()
            self._show_points(config.point_budget)
            self.set_frustum_budget(config.frustum_budget)
            self._charts_job = self._background.submit(self.charts.draw, self.trajectory_colors())
        except BaseException:
            self.stop()
            raise

    # Building.

    def _build_gui(self) -> Controls:
        gui = self.server.gui
        gui.configure_theme(control_width="large", show_logo=False)
        scene = self.data.scene
        rows = [trajectory_row(v.trajectory, v.poses) for v in self._views.values()]
        tabs = gui.add_tab_group()
        with tabs.add_tab("Layers"):
            controls = build_controls(
                gui,
                names=list(self._views),
                colors=self.default_colors,
                registered={n: (int(v.poses.registered.sum()), len(v.poses)) for n, v in self._views.items()},
                layers=self.layers,
                frame_count=sum(len(v.poses) for v in self._views.values()),
                frustum_budget=self.config.frustum_budget,
                frustum_size_m=self.frustum_size_m,
                point_count=self.point_count,
                point_budget=self.config.point_budget,
                point_size_m=self.point_size_m,
            )
        with tabs.add_tab("Scene"):
            self.scene_panel = ScenePanel(
                gui, scene.name, scene_row(scene, [v.poses for v in self._views.values()], self._cloud_size()), rows
            )
        with tabs.add_tab("Charts"):
            self.charts = ChartsPanel(gui, scene, rows)
        with tabs.add_tab("Frame"):
            self.frame_panel = FramePanel(gui)
        self.scene_panel.set_problems(self.data.problems)
        return controls

    def _cloud_size(self) -> int | None:
        return None if self.data.cloud is None else len(self.data.cloud)

    def _wire_controls(self) -> None:
        c = self.controls
        for layer, button in c.show_all.items():
            button.on_click(partial(_ignore_event, self.show_only, layer))
        c.hide_all.on_click(lambda _: self.show_only(None))
        c.color_mode.on_update(lambda _: self.set_color_mode(ColorMode(c.color_mode.value)))
        c.reset_colors.on_click(lambda _: self.reset_colors())
        c.frustum_budget.on_update(lambda _: self.set_frustum_budget(int(c.frustum_budget.value)))
        c.frustum_size_m.on_update(lambda _: self.set_frustum_size(float(c.frustum_size_m.value)))
        c.show_points.on_update(lambda _: self._set_points_visible(c.show_points.value))
        c.point_budget.on_update(lambda _: self._show_points(int(c.point_budget.value)))
        c.point_size_m.on_update(lambda _: self._set_point_size(float(c.point_size_m.value)))
        for name, controls in c.trajectories.items():
            for layer, toggle in controls.toggles.items():
                toggle.on_update(partial(_ignore_event, self._apply_visibility, name, layer))
            controls.color.on_update(partial(_ignore_event, self._color_changed, name))

    # Points.

    def _show_points(self, budget: int) -> None:
        cloud = self.data.cloud
        if cloud is None:
            self.controls.points_status.content = "_no point cloud_"
            return
        indices = point_subset(len(cloud), max(budget, 0))
        with self._lock:
            self._points = self.server.scene.add_point_cloud(
                "/points",
                cloud.positions_m[indices] - self.point_centre_m,
                cloud.colors_rgb[indices],
                point_size=float(self.controls.point_size_m.value),
                point_shape="circle",
                precision=self.point_precision,
                point_shading="flat",
                position=self.point_centre_m,
                visible=bool(self.controls.show_points.value),
            )
        self.controls.points_status.content = f"showing {len(indices):,} of {len(cloud):,} points"

    def _set_points_visible(self, visible: bool) -> None:
        if self._points is not None:
            self._points.visible = visible

    def _set_point_size(self, size_m: float) -> None:
        if self._points is not None:
            self._points.point_size = size_m

    # Frames.

    def set_frustum_budget(self, budget: int) -> None:
        """Show frustums for at most `budget` frames, spread evenly over each trajectory (nested across budgets)."""
        with self._lock:
            views = list(self._views.values())
            selections = frustum_selection([len(v.poses) for v in views], max(budget, 0))
            with self.server.atomic():
                for view, selection in zip(views, selections, strict=True):
                    name = view.trajectory.name
                    view.rebuild(
                        selection,
                        self.layers,
                        self.frustum_size_m,
                        colors=partial(self._frame_colors, view),
                        visible=partial(self._wanted, name),
                        on_click=partial(self._clicked, name),
                    )
            self._generation += 1
            generation = self._generation
        shown = sum(len(s) for s in selections)
        total = sum(len(v.poses) for v in views)
        unregistered = sum(int((~v.poses.registered).sum()) for v in views)
        self.controls.frames_status.content = (
            f"frustums for {shown:,} of {total:,} frames; {unregistered:,} unregistered (measured pose only)"
        )
        self._thumbnail_job = self._background.submit(self._load_thumbnails, generation)

    def _wanted(self, name: str, layer: Layer) -> bool:
        return bool(self.controls.trajectories[name].toggles[layer].value)

    def set_frustum_size(self, size_m: float) -> None:
        """Draw every frustum `size_m` deep (thumbnails follow)."""
        with self._lock:
            self.frustum_size_m = size_m
            with self.server.atomic():
                for name, view in self._views.items():
                    view.set_size(size_m, partial(self._clicked, name))

    def _load_thumbnails(self, generation: int) -> None:
        unreadable_total = 0
        for name, view in list(self._views.items()):
            if generation != self._generation:
                return
            paths, size_px = view.thumbnail_request(self.data.folder, self.config.thumbnail_px)
            images, unreadable = self._thumbnail_cache.get_many(paths, size_px)
            atlases = view.pack(images)
            with self._lock:
                if generation != self._generation:
                    return
                unreadable_total += unreadable
                view.show_thumbnails(atlases, self.frustum_size_m, partial(self._clicked, name))
        self.unreadable_images = unreadable_total
        if unreadable_total:
            self.scene_panel.set_problems(
                [*self.data.problems, f"images: {unreadable_total} missing or unreadable (grey thumbnails)"]
            )

    def wait_until_complete(self, timeout_s: float | None = None) -> None:
        """Block until the background work is done: the charts drawn, the current budget's thumbnails shown."""
        if self._charts_job is not None:
            self._charts_job.result(timeout=timeout_s)
        if self._thumbnail_job is not None:
            self._thumbnail_job.result(timeout=timeout_s)

    # Visibility and colour.

    def _apply_visibility(self, name: str, layer: Layer) -> None:
        with self._lock:
            self._views[name].set_visible(layer, self._wanted(name, layer))

    def show_only(self, layer: Layer | None) -> None:
        """Show `layer` for every trajectory and hide the others (None hides every frame layer)."""
        for controls in self.controls.trajectories.values():
            for each, toggle in controls.toggles.items():
                set_value(toggle, each is layer)

    def set_color_mode(self, mode: ColorMode) -> None:
        """Colour frustums and segments by trajectory, or by translation or rotation error (with a colour bar)."""
        self.mode = mode
        if self.controls.color_mode.value != mode.value:
            set_value(self.controls.color_mode, mode.value)
            return  # the dropdown's callback calls back here
        scale = self._scales.get(mode)
        if scale is not None:
            self.controls.colorbar.image = colorbar_image(scale)
        self.controls.colorbar.visible = scale is not None
        with self._lock, self.server.atomic():
            for name in self._views:
                self._recolor(name)

    def reset_colors(self) -> None:
        """Give every trajectory its default colour back."""
        self._resetting = True
        try:
            for name, controls in self.controls.trajectories.items():
                set_value(controls.color, self.default_colors[name])
        finally:
            self._resetting = False
        self.charts.recolor(self.trajectory_colors())

    def _color_changed(self, name: str) -> None:
        self._recolor(name)
        if not self._resetting:
            self.charts.recolor(self.trajectory_colors())

    def trajectory_colors(self) -> dict[str, Rgb]:
        return {name: tuple(c.color.value) for name, c in self.controls.trajectories.items()}  # type: ignore[misc]

    def _frame_colors(self, view: TrajectoryNodes, layer: Layer, frame_indices: IntArray) -> ColorArray:
        if layer is Layer.TRUE:
            return np.tile(np.asarray(TRUE_POSE_RGB, dtype=np.uint8), (len(frame_indices), 1))
        rgb = self.trajectory_colors()[view.trajectory.name]
        return frame_colors(view.poses, frame_indices, self.mode, rgb, self._scales.get(self.mode))

    def _recolor(self, name: str) -> None:
        view = self._views[name]
        with self._lock:
            for layer in (Layer.OPTIMIZED, Layer.MEASURED, Layer.ERRORS):
                if layer in view.nodes:
                    view.set_colors(layer, self._frame_colors(view, layer, view.frame_indices(layer)))

    # Selection.

    def _clicked(self, trajectory: str, frame_index: int, client: viser.ClientHandle | None) -> None:
        self.select_frame(trajectory, frame_index, client)

    def select_frame(self, trajectory: str, frame_index: int, client: viser.ClientHandle | None = None) -> None:
        """Show a frame's details and image in the Frame tab and mark it in the scene."""
        view = self._views[trajectory]
        frame = view.trajectory.frames[frame_index]
        path = contained_image(self.data.folder, frame.image)
        size_px = None if path is None else fit_size(path, FRAME_IMAGE_LONG_SIDE_PX)
        image = None if path is None or size_px is None else load_image(path, size_px)
        self.frame_panel.show(frame_details(frame), image)
        source = next((s for s in SELECTION_SOURCES if s in frame.poses), None)
        if source is not None:
            shape = view.shapes[source]
            instances = frustum_instances(view.poses, source, np.array([frame_index]))
            self.server.scene.add_camera_frustum(
                "/selected",
                fov=shape.vertical_fov_rad,
                aspect=shape.aspect,
                scale=self.frustum_size_m * 1.2,
                thickness=4.0,
                thickness_units="screen",
                color=SELECTED_RGB,
                wxyz=instances.wxyz[0],
                position=instances.positions_m[0],
            )
        if client is not None:
            client.add_notification(f"frame {frame.id}", "details in the Frame tab", auto_close_seconds=4.0)

    # Inspection and shutdown.

    def layer_node(self, trajectory: str, layer: Layer) -> viser.SceneNodeHandle | None:
        """The scene node of a trajectory's layer (None when that layer has nothing to draw)."""
        return self._views[trajectory].nodes.get(layer)

    def frustum_layer(self, trajectory: str, layer: Layer) -> FrustumLayer | None:
        """A trajectory's drawn pose layer (its frames, colours, depth and node); None when it draws nothing."""
        return self._views[trajectory].frustums.get(layer)

    def thumbnail_nodes(self, trajectory: str) -> list[viser.GlbHandle]:
        return [a.node for a in self._views[trajectory].atlases if a.node is not None]

    @property
    def points_node(self) -> viser.PointCloudHandle | None:
        return self._points

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def stop(self) -> None:
        """Stop loading thumbnails and stop the server."""
        with self._lock:
            self._generation += 1
        self._background.shutdown(wait=True, cancel_futures=True)
        self.server.stop()


def start_viewer(scene_path: str | Path, config: ViewerConfig | None = None) -> SceneViewer:
    """Load a scene folder and serve it; returns once everything but the thumbnails is in the scene.

    Raises:
        ValueError: the host or port cannot be served on (`check_address`), or the server did not start
            (`ViewerStartError`).
    """
    config = config or ViewerConfig()
    check_address(config.host, config.port)
    return SceneViewer(load_viewer_scene(scene_path), config)


SERVER_START_TIMEOUT_S = 30.0
"""How long the server may take to bind before the start is given up."""


class ViewerStartError(ValueError):
    """The viewer's server did not start (its thread failed, or it did not bind in time)."""


def check_address(host: str, port: int) -> None:
    """Raise ValueError naming `--host` or `--port` unless `host` resolves to an address this machine can bind
    and `port` is 0 (any free port) or 1-65535. A port that is taken is no error: viser moves to the next."""
    if not 0 <= port <= 65535:
        raise ValueError(f"--port {port}: expected a port from 1 to 65535 (or 0: any free port)")
    try:
        family, kind, protocol, _, address = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)[0]
    except (OSError, UnicodeError) as error:
        raise ValueError(f"--host {host!r}: not an IP address or a name this machine resolves ({error})") from None
    try:
        with socket.socket(family, kind, protocol) as probe:
            probe.bind((address[0], 0))
    except OSError as error:
        raise ValueError(f"--host {host!r}: this machine cannot serve on {address[0]} ({error.strerror})") from None


def serve(host: str, port: int, label: str, timeout_s: float = SERVER_START_TIMEOUT_S) -> viser.ViserServer:
    """A started viser server, or `ViewerStartError` with the reason.

    viser starts its server in a thread and waits, without a timeout, for that thread to say it is bound; a
    thread that fails instead (a port beyond 65535 after moving up from a taken one, an address that cannot
    be bound) would leave the caller waiting forever. So the server is built in a helper thread while this
    one watches for a thread failing (`threading.excepthook`) and for the time running out.
    """
    failures: list[BaseException] = []
    previous_hook = threading.excepthook

    def record(args: threading.ExceptHookArgs) -> None:
        failures.append(args.exc_value if args.exc_value is not None else RuntimeError(str(args.exc_type)))

    built: Future[viser.ViserServer] = Future()

    def build() -> None:
        try:
            built.set_result(viser.ViserServer(host=host, port=port, label=label))
        except BaseException as error:  # handed to the waiting thread, which raises it
            built.set_exception(error)

    threading.excepthook = record
    try:
        threading.Thread(target=build, name="pivot-viewer-start", daemon=True).start()
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                return built.result(timeout=0.05)
            except TimeoutError:
                pass
            if failures:
                error = failures[0]
                raise ViewerStartError(
                    f"the viewer's server on {host}:{port} did not start: {type(error).__name__}: {error}"
                ) from error
            if time.monotonic() > deadline:
                raise ViewerStartError(f"the viewer's server on {host}:{port} did not start within {timeout_s:g} s")
    finally:
        threading.excepthook = previous_hook
