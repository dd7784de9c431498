"""A copy of a processed scene whose physical calibration is deliberately poor."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from pivot_testbed.scene.enums import IntrinsicsSource
from pivot_testbed.scene.io import load_scene, save_scene


def miscalibrated_copy(scene_dir: Path, folder: Path, focal_factor: float) -> Path:
    """`scene_dir` copied to `folder` (images hard-linked) with every calibrated focal length times `focal_factor`
    (1.03: a calibration made at another focus)."""
    shutil.copytree(scene_dir, folder, copy_function=os.link)
    scene = load_scene(folder)
    for trajectory in scene.trajectories:
        calibrated = trajectory.intrinsics[IntrinsicsSource.CALIBRATED]
        params = [p * focal_factor if i < 2 else p for i, p in enumerate(calibrated.params)]
        trajectory.intrinsics[IntrinsicsSource.CALIBRATED] = calibrated.model_copy(update={"params": params})
    (folder / "scene.json").unlink()  # a hard link to the source scene: replace, never write through it
    save_scene(scene, folder)
    return folder
