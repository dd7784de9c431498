"""The nerfstudio environment (required unless PIVOT_SKIP_NERFSTUDIO=1) and a tiny export for it.

The export is the example scene at 80 x 45 pixels (a quarter of its 320 x 180 cameras), one trajectory
turned fisheye so perspective and fisheye cameras mix, exported under OO / optimized with
`--mixed-models per-frame` and `--downscale 2`: what nerfacto reads at PIVOT v1's resolution scale 0.5.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from pivot_testbed.bench.methods.nerfstudio import NerfstudioError, nerfstudio_env
from pivot_testbed.export import ExportCondition, ExportFormat, ExportOptions, MixedModels, export_scene
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.model import Scene
from tests.export.scenes import with_fisheye, write_scene

SKIP_VARIABLE = "PIVOT_SKIP_NERFSTUDIO"
FISHEYE_TRAJECTORY = "traversal_forward_low"
SHRINK = 4
"""The example scene's cameras divided by this: 80 x 45 pixels."""
DOWNSCALE = 2


@pytest.fixture(scope="session")
def ns_env() -> Path:
    """The nerfstudio environment; a missing one fails the test unless PIVOT_SKIP_NERFSTUDIO=1 skips it."""
    if os.environ.get(SKIP_VARIABLE) == "1":
        pytest.skip(f"{SKIP_VARIABLE}=1: the nerfstudio tests are skipped (build the env with `make nerfstudio-env`)")
    try:
        return nerfstudio_env()
    except NerfstudioError as error:
        pytest.fail(f"{error} (or set {SKIP_VARIABLE}=1 to skip the nerfstudio tests)")


def small_scene(scene: Scene, factor: int) -> Scene:
    """`scene` with every camera's size, focal lengths and principal point divided by `factor`."""
    trajectories = []
    for trajectory in scene.trajectories:
        intrinsics = {}
        for source, i in trajectory.intrinsics.items():
            params = [
                p / factor if name in ("f", "fx", "fy", "cx", "cy") else p
                for name, p in zip(i.model.param_names, i.params, strict=True)
            ]
            intrinsics[source] = i.model_copy(
                update={"width": i.width // factor, "height": i.height // factor, "params": params}
            )
        trajectories.append(trajectory.model_copy(update={"intrinsics": intrinsics}))
    return scene.model_copy(update={"trajectories": trajectories})


@pytest.fixture(scope="session")
def tiny_export(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A nerfstudio-format export with per-frame camera models (OPENCV and OPENCV_FISHEYE) and images_2/."""
    root = tmp_path_factory.mktemp("nerfstudio")
    scene = with_fisheye(small_scene(example_scene(frames_per_trajectory=6), SHRINK), FISHEYE_TRAJECTORY)
    scene_dir = write_scene(root / "scene", scene)
    options = ExportOptions(
        format=ExportFormat.NERFSTUDIO,
        condition=ExportCondition.parse("OO", "optimized"),
        mixed_models=MixedModels.PER_FRAME,
        downscales=(DOWNSCALE,),
    )
    return export_scene(scene_dir, root / "export", options).out
