"""The viewer's information panels: the scene and trajectory tables, the charts, the clicked frame.

Tables are Markdown; charts are matplotlib figures rendered to images (`viewer.figures`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import viser

from pivot_testbed.distance import Variant
from pivot_testbed.scene.model import DistanceMatrix, Scene
from pivot_testbed.viewer.figures import bubble_chart_image, chamfer_heatmap_image
from pivot_testbed.viewer.layers import Rgb
from pivot_testbed.viewer.markdown import (
    frame_markdown,
    problems_markdown,
    scene_table,
    trajectory_table,
)
from pivot_testbed.viewer.tables import SceneRow, TrajectoryRow, distance_matrices

ImageArray = np.ndarray
_BLANK = np.full((8, 8, 3), 255, dtype=np.uint8)


class ScenePanel:
    """The Scene tab: the scene table, the trajectory table and what the viewer showed without."""

    def __init__(self, gui: viser.GuiApi, name: str, row: SceneRow, rows: Sequence[TrajectoryRow]) -> None:
        gui.add_markdown(scene_table(name, row))
        gui.add_markdown(trajectory_table(rows))
        self._problems = gui.add_markdown(problems_markdown([]))

    def set_problems(self, problems: Sequence[str]) -> None:
        self._problems.content = problems_markdown(problems)


class ChartsPanel:
    """The Charts tab: the error bubble chart and the directed Chamfer heatmap with its t / r / tr switch.

    Created empty; `draw` (slow: it computes the Chamfer matrices) fills it, from a background thread.
    """

    def __init__(self, gui: viser.GuiApi, scene: Scene, rows: Sequence[TrajectoryRow]) -> None:
        self._scene = scene
        self._rows = list(rows)
        self._matrices: dict[Variant, DistanceMatrix] = {}
        self._missing: str | None = "computing…"
        self.bubbles = gui.add_image(_BLANK, label="errors per trajectory")
        self.variant = gui.add_dropdown("Chamfer variant", [v.value for v in Variant], initial_value=Variant.T.value)
        self.note = gui.add_markdown("_computing the Chamfer matrices…_")
        self.heatmap = gui.add_image(_BLANK, label="directed Chamfer D(A -> B)", visible=False)
        self.variant.on_update(lambda _: self.show_variant(Variant(self.variant.value)))

    def draw(self, colors: Mapping[str, Rgb]) -> None:
        """Render the bubble chart, compute (or read) the Chamfer matrices and show the chosen variant."""
        self.recolor(colors)
        self._matrices, self._missing = distance_matrices(self._scene)
        self.show_variant(Variant(self.variant.value))

    def show_variant(self, variant: Variant) -> None:
        """Draw the Chamfer matrix of `variant` (or say why there is none)."""
        matrix = self._matrices.get(variant)
        if matrix is None:
            self.note.content = f"_{self._missing or 'no matrix'}_"
            self.heatmap.visible = False
            return
        skipped = "; ".join(f"{name}: {reason}" for name, reason in matrix.skipped.items())
        self.note.content = f"_skipped: {skipped}_" if skipped else ""
        self.heatmap.image = chamfer_heatmap_image(matrix)
        self.heatmap.visible = True

    def recolor(self, colors: Mapping[str, Rgb]) -> None:
        self.bubbles.image = bubble_chart_image(self._rows, colors)


class FramePanel:
    """The Frame tab: the details of the last clicked frame and its image."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.details = gui.add_markdown("_Click a frustum to see its frame._")
        self.image = gui.add_image(_BLANK, label="image", visible=False)

    def show(self, details: dict[str, Any], image: ImageArray | None) -> None:
        text = frame_markdown(details)
        self.details.content = text if image is not None else text + "\n\n_image not readable_"
        if image is not None:
            self.image.image = image
        self.image.visible = image is not None
