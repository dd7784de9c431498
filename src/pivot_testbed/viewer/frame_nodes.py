"""One trajectory's frames in the viser scene graph: a node per pose layer, the error segments, the thumbnails.

Under `/trajectories/<name>/`: `optimized` (filled frustums), `measured` and `true` (wireframe frustums),
each one unlit GLB mesh of all the layer's frustums with a colour per frame (`glb.colored_glb`);
`errors` (measured -> optimized centre segments, one line-segments node) and `thumbnails/<k>` (the
frames' images on the optimized frustums' image planes, one textured GLB per atlas). A click on a layer
names its frame by intersecting the click ray with the layer's frustums (`layers.pick_frustum`).
Colours, visibility and the frame budget are decided by `viewer.app`.

Why GLB meshes rather than viser's instanced `add_batched_meshes_simple`: with software WebGL (headless
Chromium, SwiftShader) 2,000 lit instanced frustums per layer cost 0.5-0.8 s of GPU time per frame
against 0.05-0.08 s as unlit GLB triangles or lines (`benchmarks/viewer_load.py`), and the viewer
renders a frame at least once a second.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
import viser

from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.model import Trajectory
from pivot_testbed.viewer.controls import Layer
from pivot_testbed.viewer.glb import colored_glb, encode_jpeg, textured_quads_glb
from pivot_testbed.viewer.layers import (
    FRUSTUM_EDGES,
    FRUSTUM_SIDES,
    ColorArray,
    FloatArray,
    FrustumInstances,
    FrustumShape,
    IntArray,
    TrajectoryPoses,
    correction_segments,
    frustum_instances,
    frustum_shape,
    frustum_vertices,
    image_quads,
    pick_frustum,
    pick_quad,
)
from pivot_testbed.viewer.loading import contained_image
from pivot_testbed.viewer.thumbnails import ImageArray, pack_atlases, thumbnail_size

LAYER_SOURCE = {Layer.OPTIMIZED: PoseSource.OPTIMIZED, Layer.MEASURED: PoseSource.MEASURED, Layer.TRUE: PoseSource.TRUE}
FRUSTUM_LAYERS = (Layer.OPTIMIZED, Layer.MEASURED, Layer.TRUE)
FILLED_LAYERS = (Layer.OPTIMIZED,)
"""Layers drawn as filled (translucent) frustums; the others are wireframes."""
FILLED_OPACITY = 0.35
SEGMENT_THICKNESS_PX = 2.0

FrameClick = Callable[[int, "viser.ClientHandle | None"], None]
"""Called with the index (in the trajectory) of a clicked frame and the client that clicked."""


@dataclass(eq=False)
class FrustumLayer:
    """One pose layer's frustums as drawn: which frames, how deep, in which colours, and its scene node."""

    layer: Layer
    instances: FrustumInstances
    shape: FrustumShape
    size_m: float
    colors: ColorArray
    """(M, 3) uint8, one per frustum, in `instances` order."""
    node: viser.SceneNodeHandle | None = None
    vertices_m: FloatArray = field(default_factory=lambda: np.zeros((0, 5, 3)))
    """(M, 5, 3) world vertices (apex, then image-plane corners), as last sent."""

    @property
    def filled(self) -> bool:
        return self.layer in FILLED_LAYERS

    def __len__(self) -> int:
        return len(self.instances)

    def glb(self) -> bytes:
        """The layer as one unlit GLB: the frustums' sides (filled) or edges (wireframe), coloured per frame."""
        self.vertices_m = frustum_vertices(self.instances, self.shape, self.size_m)
        count = len(self.instances)
        base = 5 * np.arange(count, dtype=np.int64)[:, None, None]
        colors = np.repeat(self.colors, 5, axis=0)
        vertices = self.vertices_m.reshape(-1, 3)
        if self.filled:
            return colored_glb(vertices, colors, base + FRUSTUM_SIDES[None], "triangles", FILLED_OPACITY)
        return colored_glb(vertices, colors, base + FRUSTUM_EDGES[None], "lines")


@dataclass(eq=False)
class ThumbnailAtlas:
    """One atlas of thumbnails: which optimized instances it covers, its texture, where and how it is drawn."""

    instance_positions: IntArray
    """Positions in the optimized `FrustumInstances` of the thumbnails, in atlas order."""
    uv_rects: FloatArray
    jpeg: bytes
    quads_m: FloatArray = field(default_factory=lambda: np.zeros((0, 4, 3)))
    node: viser.GlbHandle | None = None


class TrajectoryNodes:
    """The scene nodes of one trajectory under the current frame selection."""

    def __init__(self, scene_api: viser.SceneApi, trajectory: Trajectory, poses: TrajectoryPoses) -> None:
        self._scene_api = scene_api
        self.trajectory = trajectory
        self.poses = poses
        self.shapes: dict[PoseSource, FrustumShape] = {s: frustum_shape(trajectory, s) for s in LAYER_SOURCE.values()}
        self.selection: IntArray = np.zeros(0, dtype=np.int64)
        self.instances: dict[PoseSource, FrustumInstances] = {}
        self.segment_frames: IntArray = np.zeros(0, dtype=np.int64)
        self.frustums: dict[Layer, FrustumLayer] = {}
        self.nodes: dict[Layer, viser.SceneNodeHandle] = {}
        self.atlases: list[ThumbnailAtlas] = []

    @property
    def root(self) -> str:
        return f"/trajectories/{self.trajectory.name}"

    def frame_indices(self, layer: Layer) -> IntArray:
        """The frames (indices in the trajectory) drawn by a layer, in node order."""
        if layer is Layer.ERRORS:
            return self.segment_frames
        return self.instances[LAYER_SOURCE[layer]].frame_indices

    def rebuild(
        self,
        selection: IntArray,
        layers: Sequence[Layer],
        size_m: float,
        colors: Callable[[Layer, IntArray], ColorArray],
        visible: Callable[[Layer], bool],
        on_click: FrameClick,
    ) -> None:
        """Replace every node (thumbnails included: they come back with `show_thumbnails`) for `selection`."""
        for node in [*self.nodes.values(), *(a.node for a in self.atlases if a.node is not None)]:
            node.remove()
        self.nodes, self.frustums, self.atlases, self.selection = {}, {}, [], selection
        for layer in FRUSTUM_LAYERS:
            source = LAYER_SOURCE[layer]
            instances = self.instances[source] = frustum_instances(self.poses, source, selection)
            if len(instances) == 0 or layer not in layers:
                continue
            drawn = FrustumLayer(layer, instances, self.shapes[source], size_m, colors(layer, instances.frame_indices))
            self.nodes[layer] = self._add_frustum_layer(drawn, visible(layer), on_click)
            self.frustums[layer] = drawn
        self.segment_frames, segments = correction_segments(self.poses, selection)
        if len(segments):
            self.nodes[Layer.ERRORS] = self._scene_api.add_line_segments(
                f"{self.root}/{Layer.ERRORS.value}",
                segments,
                np.repeat(colors(Layer.ERRORS, self.segment_frames)[:, None, :], 2, axis=1),
                thickness=SEGMENT_THICKNESS_PX,
                thickness_units="screen",
                visible=visible(Layer.ERRORS),
            )

    def _add_frustum_layer(self, drawn: FrustumLayer, visible: bool, on_click: FrameClick) -> viser.SceneNodeHandle:
        """Send a pose layer's frustums as one node, which names the clicked frame."""
        node = self._scene_api.add_glb(
            f"{self.root}/{drawn.layer.value}", drawn.glb(), cast_shadow=False, receive_shadow=False, visible=visible
        )
        node.on_click(partial(self._clicked_frustum, drawn, on_click))
        drawn.node = node
        return node

    def _update_frustum_layer(self, drawn: FrustumLayer) -> None:
        """Send a pose layer's new colours or size (the node stays, with its visibility and click handler)."""
        if isinstance(drawn.node, viser.GlbHandle):
            drawn.node.glb_data = drawn.glb()

    @staticmethod
    def _clicked_frustum(drawn: FrustumLayer, on_click: FrameClick, event: viser.SceneNodePointerEvent) -> None:
        index = pick_frustum(event.ray_origin, event.ray_direction, drawn.vertices_m)
        frame_index = clicked_frame(drawn.instances, index)
        if frame_index is not None:
            on_click(frame_index, event.client)

    def set_visible(self, layer: Layer, visible: bool) -> None:
        node = self.nodes.get(layer)
        if node is not None:
            node.visible = visible
        if layer is Layer.OPTIMIZED:
            for atlas in self.atlases:
                if atlas.node is not None:
                    atlas.node.visible = visible

    def set_colors(self, layer: Layer, colors: ColorArray) -> None:
        """Colour a layer's frames ((M, 3) uint8, in `frame_indices(layer)` order)."""
        drawn = self.frustums.get(layer)
        if drawn is not None:
            drawn.colors = colors
            self._update_frustum_layer(drawn)
        node = self.nodes.get(layer)
        if isinstance(node, viser.LineSegmentsHandle):
            node.colors = np.repeat(colors[:, None, :], 2, axis=1)

    def set_size(self, size_m: float, on_click: FrameClick) -> None:
        """Draw the frustums `size_m` deep; the thumbnails move to the new image planes."""
        for drawn in self.frustums.values():
            drawn.size_m = size_m
            self._update_frustum_layer(drawn)
        for index, atlas in enumerate(self.atlases):
            self._add_atlas(index, atlas, size_m, on_click)

    # Thumbnails.

    def thumbnail_request(self, folder: Path, long_side_px: int) -> tuple[list[Path | None], tuple[int, int]]:
        """The images of the optimized frustums (in instance order) and the thumbnail size for them."""
        instances = self.instances.get(PoseSource.OPTIMIZED)
        frames = self.trajectory.frames
        indices = () if instances is None else instances.frame_indices
        paths = [contained_image(folder, frames[int(i)].image) for i in indices]
        return paths, thumbnail_size(self.shapes[PoseSource.OPTIMIZED].aspect, long_side_px)

    @staticmethod
    def pack(thumbnails: Sequence[ImageArray]) -> list[ThumbnailAtlas]:
        """Thumbnails in instance order as encoded atlases (slow part, done outside any lock)."""
        atlases, start = [], 0
        for atlas in pack_atlases(thumbnails):
            positions = np.arange(start, start + len(atlas.uv_rects))
            atlases.append(ThumbnailAtlas(positions, atlas.uv_rects, encode_jpeg(atlas.image)))
            start += len(atlas.uv_rects)
        return atlases

    def show_thumbnails(self, atlases: list[ThumbnailAtlas], size_m: float, on_click: FrameClick) -> None:
        """Draw packed atlases on the optimized frustums (made for the current selection)."""
        self.atlases = atlases
        for index, atlas in enumerate(atlases):
            self._add_atlas(index, atlas, size_m, on_click)

    def _add_atlas(self, index: int, atlas: ThumbnailAtlas, size_m: float, on_click: FrameClick) -> None:
        instances = self.instances[PoseSource.OPTIMIZED]
        chosen = atlas.instance_positions
        covered = FrustumInstances(
            instances.frame_indices[chosen], instances.wxyz[chosen], instances.positions_m[chosen],
            instances.rotations[chosen],
        )  # fmt: skip
        atlas.quads_m = image_quads(covered, self.shapes[PoseSource.OPTIMIZED], size_m)
        optimized = self.nodes.get(Layer.OPTIMIZED)
        atlas.node = self._scene_api.add_glb(
            f"{self.root}/thumbnails/{index}",
            textured_quads_glb(atlas.quads_m, atlas.uv_rects, atlas.jpeg),
            cast_shadow=False,
            receive_shadow=False,
            visible=optimized is not None and optimized.visible,
        )
        atlas.node.on_click(partial(self._clicked_thumbnail, atlas, covered, on_click))

    @staticmethod
    def _clicked_thumbnail(
        atlas: ThumbnailAtlas, covered: FrustumInstances, on_click: FrameClick, event: viser.SceneNodePointerEvent
    ) -> None:
        frame_index = clicked_frame(covered, pick_quad(event.ray_origin, event.ray_direction, atlas.quads_m))
        if frame_index is not None:
            on_click(frame_index, event.client)


def clicked_frame(instances: FrustumInstances, instance_index: int | None) -> int | None:
    """The frame (index in its trajectory) of a picked instance of a layer, if the pick names one."""
    if instance_index is None or not 0 <= instance_index < len(instances):
        return None
    return int(instances.frame_indices[instance_index])
