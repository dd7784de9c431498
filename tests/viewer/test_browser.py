"""The viewer in a real browser: headless Chromium (software WebGL) draws the scene and shows the panels.

Needs Chromium (Debian `chromium`, installed by `scripts/system-packages.sh`); without it the tests fail and say so.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pivot_testbed.viewer import Layer, SceneViewer, ViewerConfig, start_viewer
from pivot_testbed.viewer.controls import set_value
from tests.system import require_executable
from tests.viewer.browser import Browser, find_chromium

CANVAS_REGION = (slice(160, 800), slice(0, 860))
"""Rows and columns of the 1280x800 page that only the 3D canvas covers (left of the control panel,
below the software-rendering notice)."""
DRAWN_STD = 8.0
"""Pixel standard deviation above which the canvas region counts as drawn (a blank canvas is ~0)."""
CONTROLS_SHOWN = "document.body && document.body.innerText.includes('frustums for')"


def canvas_std(page: np.ndarray) -> float:
    return float(page[CANVAS_REGION].astype(np.float64).std())


def wait_for_canvas(browser: Browser, drawn: bool, timeout_s: float = 60.0) -> np.ndarray:
    """Screenshots until the canvas region is drawn (or blank, with `drawn=False`); the last one."""
    deadline = time.monotonic() + timeout_s
    while True:
        page = browser.screenshot()
        if (canvas_std(page) > DRAWN_STD) == drawn or time.monotonic() > deadline:
            return page
        time.sleep(0.5)


@pytest.fixture(scope="module")
def served(scene_folder: Path) -> Iterator[SceneViewer]:
    viewer = start_viewer(scene_folder, ViewerConfig(port=0))
    try:
        viewer.wait_until_complete(timeout_s=60)
        yield viewer
    finally:
        viewer.stop()


@pytest.fixture(scope="module")
def browser(served: SceneViewer, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Browser]:
    chromium = find_chromium() or require_executable("chromium", "chromium")
    with Browser(chromium, tmp_path_factory.mktemp("chromium") / "profile", timeout_s=60.0) as opened:
        opened.navigate(served.url)
        opened.wait_for(CONTROLS_SHOWN, timeout_s=60.0)
        yield opened


def test_canvas_is_drawn_and_screenshot_saved(browser: Browser, tmp_path: Path) -> None:
    page = wait_for_canvas(browser, drawn=True)
    Image.fromarray(page).save(tmp_path / "viewer.png")
    assert page.shape == (800, 1280, 3)
    assert canvas_std(page) > DRAWN_STD, "the 3D canvas stayed blank"


def test_layer_controls_are_shown(browser: Browser, served: SceneViewer) -> None:
    text = browser.text()
    for label in ("Layers", "Scene", "Charts", "Frame", "all optimized", "all measured", "all errors", "all true"):
        assert label in text
    for label in ("hide all frames", "colour by", "frustum budget", "point budget", "frustums for 24 of 24 frames"):
        assert label in text
    assert "orbit_outward_low (4/6 reg.)" in text


def test_panels_are_shown(browser: Browser) -> None:
    assert browser.click_text("Scene")
    browser.wait_for("document.body.innerText.includes('AABB diagonal')")
    text = browser.text()
    for label in ("frames", "registered %", "sparse points", "mean reprojection error", "5,000", "Trajectories", "FOV"):
        assert label in text
    assert browser.click_text("Charts")
    browser.wait_for("document.body.innerText.includes('Chamfer variant')")
    assert "errors per trajectory" in browser.text() and "directed Chamfer" in browser.text()
    assert browser.click_text("Frame")
    browser.wait_for("document.body.innerText.includes('Click a frustum')")
    assert browser.click_text("Layers")
    browser.wait_for(CONTROLS_SHOWN)


def test_driving_controls_changes_what_the_browser_draws(browser: Browser, served: SceneViewer) -> None:
    """Hide every frame layer and the points through viser's API: the canvas goes blank; show them: drawn again."""
    wait_for_canvas(browser, drawn=True)
    served.show_only(None)
    set_value(served.controls.show_points, False)
    node = served.layer_node("orbit_inward_low", Layer.MEASURED)
    assert node is not None and not node.visible
    points = served.points_node
    assert points is not None and not points.visible
    blank = wait_for_canvas(browser, drawn=False)
    assert canvas_std(blank) <= DRAWN_STD, "hidden layers are still drawn"
    set_value(served.controls.show_points, True)
    served.show_only(Layer.MEASURED)
    assert node.visible
    assert canvas_std(wait_for_canvas(browser, drawn=True)) > DRAWN_STD


def test_each_frame_layer_alone_is_drawn(browser: Browser, served: SceneViewer) -> None:
    """The unlit GLB layers reach the canvas on their own: filled frustums and wireframes (and the segments)."""
    set_value(served.controls.show_points, False)
    try:
        for layer in (Layer.OPTIMIZED, Layer.MEASURED, Layer.ERRORS):
            served.show_only(None)
            blank = canvas_std(wait_for_canvas(browser, drawn=False))
            assert blank <= DRAWN_STD
            served.show_only(layer)
            if layer is Layer.ERRORS:  # 18 segments, 2 px thin: far from blank, though below DRAWN_STD
                time.sleep(3.0)
                assert canvas_std(browser.screenshot()) > blank + 1.0, "the error segments are not drawn"
            else:
                assert canvas_std(wait_for_canvas(browser, drawn=True)) > DRAWN_STD, f"{layer.value} is not drawn"
    finally:
        set_value(served.controls.show_points, True)
        served.show_only(Layer.MEASURED)
