"""The trajectory-distance heatmap of a report, for scenes that store their matrices and scenes that do not."""

from __future__ import annotations

from pathlib import Path

from PIL import Image

from pivot_testbed.bench.report import heatmap_figure
from pivot_testbed.distance.scene_matrix import scene_distances
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene


def test_heatmap_uses_stored_matrices_or_computes_them(tmp_path: Path) -> None:
    scene = example_scene(frames_per_trajectory=6)
    save_scene(scene, tmp_path / "bare")
    assert heatmap_figure(tmp_path / "bare", tmp_path / "bare.png")  # none stored: computed as `pivot distance`
    stored = scene.model_copy(update={"distances": scene_distances(scene, source=PoseSource.OPTIMIZED).to_records()})
    save_scene(stored, tmp_path / "stored")
    assert heatmap_figure(tmp_path / "stored", tmp_path / "stored.png")
    for name in ("bare", "stored"):
        with Image.open(tmp_path / f"{name}.png") as image:
            assert image.width > 3 * image.height  # the t, r and tr panels side by side


def test_no_heatmap_without_registered_frames(tmp_path: Path) -> None:
    scene = example_scene(frames_per_trajectory=6)
    for frame in scene.frames():
        frame.poses.pop(PoseSource.OPTIMIZED, None)
        frame.registered = False
    save_scene(scene, tmp_path / "scene")
    assert not heatmap_figure(tmp_path / "scene", tmp_path / "none.png")
    assert not (tmp_path / "none.png").exists()
