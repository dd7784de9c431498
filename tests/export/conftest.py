"""Fixtures for the export tests (builders in `tests.export.scenes`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.model import Scene
from tests.export.scenes import FRAMES, write_scene


@pytest.fixture()
def scene() -> Scene:
    return example_scene(frames_per_trajectory=FRAMES)


@pytest.fixture(scope="session")
def scene_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example scene on disk, shared by the tests (read only: exports link its images, never write them)."""
    return write_scene(tmp_path_factory.mktemp("export") / "scene", example_scene(frames_per_trajectory=FRAMES))


@pytest.fixture()
def make_scene_dir(tmp_path: Path) -> Callable[..., Path]:
    def make(scene: Scene, name: str = "variant", with_points: bool = True) -> Path:
        return write_scene(tmp_path / name, scene, with_points)

    return make
