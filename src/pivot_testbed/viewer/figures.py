"""Matplotlib figures of the viewer's panels, rendered off-screen (Agg, no pyplot) to RGB arrays."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from numpy.typing import NDArray

from pivot_testbed.scene.model import DistanceMatrix
from pivot_testbed.viewer.layers import ErrorScale, Rgb
from pivot_testbed.viewer.tables import TrajectoryRow

ImageArray = NDArray[np.uint8]
PANEL_WIDTH_IN = 4.2
DPI = 100


def render(figure: Figure) -> ImageArray:
    """The figure as an (H, W, 3) uint8 array."""
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


def colorbar_image(scale: ErrorScale) -> ImageArray:
    """A horizontal colour bar of an error scale, labelled with its quantity, unit and clipping."""
    figure = Figure(figsize=(PANEL_WIDTH_IN, 0.85), dpi=DPI, layout="constrained")
    axes = figure.add_subplot()
    mappable = matplotlib.cm.ScalarMappable(Normalize(0.0, scale.vmax), matplotlib.colormaps[scale.colormap])
    bar = figure.colorbar(mappable, cax=axes, orientation="horizontal", extend="max")
    bar.set_label(f"{scale.mode.value} ({scale.unit}), measured vs optimized", fontsize=8)
    bar.ax.tick_params(labelsize=7)
    return render(figure)


def bubble_chart_image(rows: Sequence[TrajectoryRow], colors: Mapping[str, Rgb]) -> ImageArray:
    """Mean translation vs mean rotation error per trajectory (measured vs optimized), bubble area = frames."""
    figure = Figure(figsize=(PANEL_WIDTH_IN, 3.2), dpi=DPI, layout="constrained")
    axes = figure.add_subplot()
    shown = [r for r in rows if r.mean_translation_error_m is not None and r.mean_rotation_error_deg is not None]
    points = [(r.mean_translation_error_m or 0.0, r.mean_rotation_error_deg or 0.0) for r in shown]
    if shown:
        largest = max(r.frames for r in shown) or 1
        axes.scatter(
            [x for x, _ in points],
            [y for _, y in points],
            s=[40.0 + 600.0 * r.frames / largest for r in shown],
            c=[np.asarray(colors[r.name]) / 255.0 for r in shown],
            alpha=0.6,
            edgecolors="black",
            linewidths=0.5,
        )
        for r, point in zip(shown, points, strict=True):
            axes.annotate(r.name, point, fontsize=6, ha="center")
        axes.margins(0.2)
    else:
        axes.text(0.5, 0.5, "no trajectory has registered frames", ha="center", va="center", transform=axes.transAxes)
    left_out = len(rows) - len(shown)
    note = f" ({left_out} without errors left out)" if left_out else ""
    axes.set_title(f"trajectories, bubble area = frames{note}", fontsize=8)
    axes.set_xlabel("mean translation error (m)", fontsize=8)
    axes.set_ylabel("mean rotation error (deg)", fontsize=8)
    axes.tick_params(labelsize=7)
    axes.grid(alpha=0.3)
    return render(figure)


def chamfer_heatmap_image(matrix: DistanceMatrix) -> ImageArray:
    """The directed Chamfer matrix D(row -> column) as a heatmap, titled with its parameters."""
    values = np.asarray(matrix.values, dtype=np.float64)
    n = max(len(matrix.rows), len(matrix.columns))
    size = PANEL_WIDTH_IN if n <= 8 else min(PANEL_WIDTH_IN + 0.12 * (n - 8), 8.0)
    figure = Figure(figsize=(size, size * 0.9), dpi=DPI, layout="constrained")
    axes = figure.add_subplot()
    image = axes.imshow(values, cmap="magma_r")
    figure.colorbar(image, ax=axes, shrink=0.8).ax.tick_params(labelsize=6)
    axes.set_xticks(range(len(matrix.columns)), matrix.columns, rotation=60, ha="right", fontsize=6)
    axes.set_yticks(range(len(matrix.rows)), matrix.rows, fontsize=6)
    if n <= 12:
        middle = (float(values.min()) + float(values.max())) / 2.0 if values.size else 0.0
        for (i, j), value in np.ndenumerate(values):
            shade = "white" if value > middle else "black"
            axes.text(j, i, f"{value:.3f}", ha="center", va="center", fontsize=5, color=shade)
    axes.set_xlabel("reference B", fontsize=7)
    axes.set_ylabel("evaluated A", fontsize=7)
    axes.set_title(
        f"D(A -> B), d_{matrix.variant}, {matrix.pose_source.value} poses, k={matrix.k},\n"
        f"s_t={matrix.scale_t_m:.2f} m, s_r={matrix.scale_r_deg:g} deg, w=({matrix.weight_t:g}, {matrix.weight_r:g})",
        fontsize=7,
    )
    return render(figure)
