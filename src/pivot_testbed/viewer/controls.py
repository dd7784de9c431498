"""The viewer's layer controls (the "Layers" tab): global switches, budgets, sizes, one folder per trajectory.

This module only creates the GUI elements; `viewer.app` attaches what they do.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import TypeVar

import numpy as np
import viser

from pivot_testbed.viewer.layers import ColorMode, Rgb

T = TypeVar("T")


def set_value(handle: viser.GuiInputHandle[T], value: T) -> None:
    """Set a GUI input as a user would: the client shows it and its `on_update` callbacks run."""
    # viser defines the setter apart from the getter, which mypy reads as a read-only property.
    handle.value = value  # type: ignore[misc]


class Layer(StrEnum):
    """The per-trajectory layers that can be shown or hidden."""

    OPTIMIZED = "optimized"
    """COLMAP-optimized frustums, filled, with the frame's thumbnail."""
    MEASURED = "measured"
    """Measured (GPS + gimbal) frustums, wireframe."""
    ERRORS = "errors"
    """Segments from each frame's measured to its optimized camera centre."""
    TRUE = "true"
    """True poses (synthetic scenes only), wireframe."""


@dataclass(frozen=True, eq=False)
class TrajectoryControls:
    """A trajectory's folder: a checkbox per layer and its colour."""

    name: str
    toggles: dict[Layer, viser.GuiCheckboxHandle]
    color: viser.GuiRgbHandle


@dataclass(frozen=True, eq=False)
class Controls:
    """Every element of the Layers tab."""

    show_all: dict[Layer, viser.GuiButtonHandle]
    hide_all: viser.GuiButtonHandle
    color_mode: viser.GuiDropdownHandle[str]
    colorbar: viser.GuiImageHandle
    reset_colors: viser.GuiButtonHandle
    frustum_budget: viser.GuiNumberHandle[int]
    frustum_size_m: viser.GuiSliderHandle[float]
    frames_status: viser.GuiMarkdownHandle
    show_points: viser.GuiCheckboxHandle
    point_budget: viser.GuiNumberHandle[int]
    point_size_m: viser.GuiSliderHandle[float]
    points_status: viser.GuiMarkdownHandle
    trajectories: dict[str, TrajectoryControls]


def _two_digits(value: float) -> float:
    return float(f"{value:.2g}")


def _size_slider(gui: viser.GuiApi, label: str, default: float, hint: str) -> viser.GuiSliderHandle[float]:
    """A slider from a tenth to ten times `default`, with round bounds."""
    low, high = _two_digits(default / 10.0), _two_digits(default * 10.0)
    initial = min(max(_two_digits(default), low), high)
    return gui.add_slider(label, min=low, max=high, step=_two_digits(low / 10.0), initial_value=initial, hint=hint)


def build_controls(
    gui: viser.GuiApi,
    names: Sequence[str],
    colors: dict[str, Rgb],
    registered: dict[str, tuple[int, int]],
    layers: Sequence[Layer],
    frame_count: int,
    frustum_budget: int,
    frustum_size_m: float,
    point_count: int,
    point_budget: int,
    point_size_m: float,
) -> Controls:
    """Create the Layers tab's elements in the current GUI container.

    Args:
        registered: per trajectory, (registered frames, frames), shown in its folder's title.
        layers: the layers this scene has (`Layer.TRUE` only on synthetic scenes).
    """
    with gui.add_folder("Show"):
        show_all = {layer: gui.add_button(f"all {layer.value}") for layer in layers}
        hide_all = gui.add_button("hide all frames")
    with gui.add_folder("Colour"):
        modes = [m.value for m in ColorMode]
        color_mode = gui.add_dropdown("colour by", modes, initial_value=ColorMode.TRAJECTORY.value)
        colorbar = gui.add_image(np.full((8, 8, 3), 255, dtype=np.uint8), label="error scale", visible=False)
        reset_colors = gui.add_button("reset trajectory colours")
    with gui.add_folder("Frames"):
        budget = gui.add_number(
            "frustum budget", min(frustum_budget, frame_count), min=0, max=max(frame_count, 1), step=1,
            hint="At most this many frames get frustums, spread evenly over each trajectory.",
        )  # fmt: skip
        size = _size_slider(gui, "frustum size (m)", frustum_size_m, "Depth of the drawn frustums, metres.")
        frames_status = gui.add_markdown("")
    with gui.add_folder("Points"):
        show_points = gui.add_checkbox("show points", True)
        points = gui.add_number(
            "point budget", min(point_budget, point_count), min=0, max=max(point_count, 1), step=1,
            hint="At most this many points are drawn: a fixed random sample of the cloud.",
        )  # fmt: skip
        point_size = _size_slider(gui, "point size (m)", point_size_m, "Point size, metres.")
        points_status = gui.add_markdown("")
    trajectories = {}
    for name in names:
        done, total = registered[name]
        with gui.add_folder(f"{name} ({done}/{total} reg.)", expand_by_default=False):
            toggles = {layer: gui.add_checkbox(layer.value, layer is not Layer.TRUE) for layer in layers}
            color = gui.add_rgb("colour", colors[name])
        trajectories[name] = TrajectoryControls(name, toggles, color)
    return Controls(
        show_all=show_all,
        hide_all=hide_all,
        color_mode=color_mode,
        colorbar=colorbar,
        reset_colors=reset_colors,
        frustum_budget=budget,
        frustum_size_m=size,
        frames_status=frames_status,
        show_points=show_points,
        point_budget=points,
        point_size_m=point_size,
        points_status=points_status,
        trajectories=trajectories,
    )
