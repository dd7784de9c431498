"""What the viewer opens: a processed scene folder, its point cloud, and the problems it put up with.

A scene whose `scene.json` is invalid is an error (`SceneFileError`, the CLI prints it); a point cloud
that is missing or unreadable is not: the viewer opens without points and lists the problem.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pivot_testbed.fsutil import resolve_inside
from pivot_testbed.scene.io import load_scene, scene_file, scene_file_path
from pivot_testbed.scene.model import Scene
from pivot_testbed.scene.points import PointCloud, read_points_ply


@dataclass(frozen=True, eq=False)
class ViewerScene:
    """A loaded scene, the folder its relative paths start from, and its sparse points (if readable)."""

    scene: Scene
    folder: Path
    cloud: PointCloud | None
    problems: list[str] = field(default_factory=list)
    """Things the viewer shows without (e.g. `points: sparse/points.ply not found`)."""


def contained_image(folder: Path, image: str) -> Path | None:
    """A frame's image resolved inside the scene folder, or None where it resolves outside it (a symlink out).

    The viewer never reads such a file: it shows the frame as it shows an unreadable image.
    """
    try:
        return resolve_inside(folder, image, image)
    except ValueError:
        return None


def load_viewer_scene(path: str | Path) -> ViewerScene:
    """Load a scene folder (or its scene.json) and its point cloud, tolerating a missing or broken cloud."""
    file = scene_file(path)
    scene = load_scene(file)
    folder = file.parent
    problems: list[str] = []
    cloud = None
    if scene.points is None:
        problems.append("points: the scene names no point cloud")
    else:
        try:
            points_file = scene_file_path(scene, folder, "points")
            assert points_file is not None
            cloud = read_points_ply(points_file)
        except (FileNotFoundError, ValueError) as error:
            problems.append(f"points: {error}")
    return ViewerScene(scene=scene, folder=folder, cloud=cloud, problems=problems)
