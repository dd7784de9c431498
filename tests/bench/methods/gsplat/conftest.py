"""A COLMAP export of the tiny scene (OO, optimized intrinsics: OPENCV and OPENCV_FISHEYE cameras) and its
training views, shared by the gsplat method's tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from pivot_testbed.bench.methods.builtin.training_views import TrainingView, read_model, read_training_views
from pivot_testbed.export import ExportCondition, ExportFormat, ExportOptions, Holdout, Roles, export_scene

FAST = {"iterations": 14, "downscale": 4, "max_gaussians": 1500, "refine_every": 4, "sh_degree": 1}
"""Options for a training that only has to run (densification included: it grows and prunes at iteration 12)."""


@pytest.fixture(scope="session")
def gsplat_export(tiny_scene: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    options = ExportOptions(
        format=ExportFormat.COLMAP,
        condition=ExportCondition.parse("OO", "optimized"),
        roles=Roles(holdout=Holdout(fraction=0.15), seed=0),  # trains the orbits and the fisheye traversal
    )
    return export_scene(tiny_scene, tmp_path_factory.mktemp("gsplat") / "export", options).out


@pytest.fixture(scope="session")
def gsplat_views(gsplat_export: Path) -> list[TrainingView]:
    return read_training_views(gsplat_export, read_model(gsplat_export))
