"""Shared inputs for the method tests: the synthetic exports, trained once per session (training is the slow part)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pycolmap
import pytest
from PIL import Image

from pivot_testbed.bench.methods import BuiltinMethod, EvalCamera, read_eval_cameras
from pivot_testbed.export import ExportCondition, ExportFormat, ExportOptions, Holdout, Roles, export_scene
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene
from pivot_testbed.synth.world import make_world
from tests.bench.methods.synthetic import SyntheticFrame, render_frames, write_export

PERTURBATION = {"rotation_deg": 3.0, "shift_m": 1.0}
"""Training-pose error of the MM-like export: about what GPS and a gimbal reading are off by."""


@dataclass(frozen=True)
class TrainedRun:
    export: Path
    work: Path
    renders: Path
    cameras: list[EvalCamera]


@pytest.fixture(scope="session", autouse=True)
def quiet_colmap() -> None:
    """COLMAP's log to stderr (no files in /tmp), warnings and errors only."""
    pycolmap.logging.logtostderr = True
    pycolmap.logging.minloglevel = 2


@pytest.fixture(scope="session")
def synthetic_frames() -> list[SyntheticFrame]:
    return render_frames(make_world(0))


def _trained(root: Path, frames: list[SyntheticFrame], rotation_deg: float = 0.0, shift_m: float = 0.0) -> TrainedRun:
    export = write_export(root / "export", frames, rotation_deg, shift_m)
    method = BuiltinMethod()
    method.train(export, root / "work", seed=0)
    cameras = read_eval_cameras(export)
    method.render(export, root / "work", cameras, root / "renders")
    return TrainedRun(export, root / "work", root / "renders", cameras)


@pytest.fixture(scope="session")
def clean_run(
    tmp_path_factory: pytest.TempPathFactory, synthetic_frames: list[SyntheticFrame], colmap: Any
) -> TrainedRun:
    """Trained and rendered at the true poses."""
    return _trained(tmp_path_factory.mktemp("clean"), synthetic_frames)


@pytest.fixture(scope="session")
def perturbed_run(
    tmp_path_factory: pytest.TempPathFactory, synthetic_frames: list[SyntheticFrame], colmap: Any
) -> TrainedRun:
    """Trained at training poses rotated and shifted (`PERTURBATION`), rendered at the true evaluation poses."""
    return _trained(tmp_path_factory.mktemp("perturbed"), synthetic_frames, **PERTURBATION)


@pytest.fixture(scope="session")
def example_export(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real `export_scene` COLMAP export of the example scene (noise images: nothing to reconstruct)."""
    root = tmp_path_factory.mktemp("example")
    scene = example_scene(frames_per_trajectory=8)
    rng = np.random.default_rng(3)
    for frame in scene.frames():
        trajectory = scene.trajectory(frame.trajectory_name)
        intrinsics = next(iter(trajectory.intrinsics.values()))
        pixels = rng.integers(0, 255, (intrinsics.height, intrinsics.width, 3), dtype=np.uint8)
        (root / "scene" / frame.image).parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(pixels).save(root / "scene" / frame.image, quality=90)
    save_scene(scene, root / "scene")
    options = ExportOptions(
        format=ExportFormat.COLMAP,
        condition=ExportCondition.parse("OM", "optimized"),
        roles=Roles(holdout=Holdout(fraction=0.25), seed=1),
    )
    return export_scene(root / "scene", root / "export", options).out
