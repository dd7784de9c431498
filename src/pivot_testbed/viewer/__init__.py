"""The trajectory-aware scene viewer (viser): points, frustums by pose source, errors, statistics panels.

`pivot view SCENE` serves it; `start_viewer` does the same from Python. The arrays it draws are built
without viser in `viewer.layers` (and `viewer.tables` for the panels' numbers).
"""

from pivot_testbed.viewer.app import SceneViewer, ViewerConfig, start_viewer
from pivot_testbed.viewer.controls import Layer
from pivot_testbed.viewer.layers import ColorMode
from pivot_testbed.viewer.loading import ViewerScene, load_viewer_scene

__all__ = ["ColorMode", "Layer", "SceneViewer", "ViewerConfig", "ViewerScene", "load_viewer_scene", "start_viewer"]
