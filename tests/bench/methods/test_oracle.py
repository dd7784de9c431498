"""The oracle on the tiny synthetic scene: the true world through the condition's cameras."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pivot_testbed.bench.methods import method_by_name, read_eval_cameras
from pivot_testbed.bench.methods.oracle import PLACEMENT_FILE, OracleMethod
from pivot_testbed.export import ExportCondition, ExportFormat, ExportOptions, Holdout, Roles, export_scene
from pivot_testbed.metrics.psnr import psnr
from pivot_testbed.scene.io import load_scene, save_scene
from tests.miscalibrated import miscalibrated_copy

MISCALIBRATION = 1.03
"""Calibrated focal lengths 3% off, as in the end-to-end benchmark test."""


@pytest.fixture(scope="module")
def scene_dir(tiny_scene: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny scene (images linked) with its calibrated focal lengths `MISCALIBRATION` off."""
    return miscalibrated_copy(tiny_scene, tmp_path_factory.mktemp("oracle-scene") / "tiny", MISCALIBRATION)


def _export(scene_dir: Path, out: Path, poses: str, intrinsics: str) -> Path:
    train = tuple(t.name for t in load_scene(scene_dir).trajectories if t.name.startswith("orbit_inward"))
    options = ExportOptions(
        format=ExportFormat.COLMAP,
        condition=ExportCondition.parse(poses, intrinsics),
        roles=Roles(train=train, holdout=Holdout(fraction=0.2), max_unseen_frames=3),
    )
    return export_scene(scene_dir, out, options).out


def _oracle_psnr(export: Path, work: Path) -> float:
    method = OracleMethod()
    method.train(export, work, seed=0)
    cameras = read_eval_cameras(export)
    method.render(export, work, cameras, work / "renders")
    scores = []
    for camera in cameras:
        rendered = np.asarray(Image.open(work / "renders" / f"{camera.id}.png"))
        assert rendered.shape == (camera.intrinsics.height, camera.intrinsics.width, 3)
        captured = np.asarray(Image.open(export / camera.image).convert("RGB"))
        scores.append(psnr(rendered / 255.0, captured / 255.0))
    return float(np.mean(scores))


@pytest.fixture(scope="module")
def scores(scene_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, float]:
    root = tmp_path_factory.mktemp("oracle-runs")
    out = {}
    for poses, intrinsics in [("TT", "true"), ("OO", "optimized"), ("OO", "calibrated"), ("MM", "optimized")]:
        code = f"{poses}-{intrinsics}"
        out[code] = _oracle_psnr(_export(scene_dir, root / code / "export", poses, intrinsics), root / code / "work")
        out[f"{code}-rmse"] = json.loads((root / code / "work" / PLACEMENT_FILE).read_text())["placement_rmse_m"]
    print(out)
    return out


@pytest.mark.slow
def test_true_poses_and_intrinsics_reproduce_the_capture(scores: dict[str, float]) -> None:
    """What is left is the capture's own video compression: the oracle is the true world, placed exactly."""
    assert scores["TT-true-rmse"] < 1e-6
    assert scores["TT-true"] > 30.0


@pytest.mark.slow
def test_each_condition_costs_what_its_cameras_are_off(scores: dict[str, float]) -> None:
    assert scores["OO-optimized"] < scores["TT-true"]
    assert scores["OO-calibrated"] < scores["OO-optimized"] - 1.0  # 3% focal error: pixels off by several
    assert scores["MM-optimized"] < scores["OO-optimized"] - 3.0  # GPS and gimbal errors: far worse
    assert scores["MM-optimized-rmse"] > 10 * scores["OO-optimized-rmse"]


def test_the_oracle_is_registered_and_checks_its_options() -> None:
    assert isinstance(method_by_name("oracle", ground_truth="/somewhere"), OracleMethod)
    with pytest.raises(ValueError, match=r"unknown oracle options \['width'\]"):
        method_by_name("oracle", width=3)
    with pytest.raises(ValueError, match="expected a path"):
        method_by_name("oracle", ground_truth=3)


def test_a_real_scene_is_refused(example_export: Path, tmp_path: Path) -> None:
    """The example scene has no capture folder (and no ground truth): the oracle says what it needs."""
    with pytest.raises(ValueError, match="names no capture folder"):
        OracleMethod().train(example_export, tmp_path / "work", seed=0)
    with pytest.raises(ValueError, match=r"missing\.json: no ground truth; the oracle needs a synthetic scene"):
        OracleMethod(str(tmp_path / "missing.json")).train(example_export, tmp_path / "work", seed=0)
    assert not (tmp_path / "work").exists()


@pytest.mark.slow
def test_a_scene_changed_since_the_export_is_refused(scene_dir: Path, tmp_path: Path) -> None:
    folder = tmp_path / "tiny"
    shutil.copytree(scene_dir, folder, copy_function=os.link)
    export = _export(folder, tmp_path / "export", "OO", "optimized")
    scene = load_scene(folder)
    (folder / "scene.json").unlink()
    save_scene(scene.model_copy(update={"name": "renamed"}), folder)
    with pytest.raises(ValueError, match=r"changed since .* was exported from it"):
        OracleMethod().train(export, tmp_path / "work", seed=0)
    with pytest.raises(FileNotFoundError, match="train the oracle first"):
        OracleMethod().render(export, tmp_path / "work", read_eval_cameras(export), tmp_path / "renders")
    (folder / "scene.json").unlink()
    with pytest.raises(FileNotFoundError, match=r"scene\.json: the scene .*manifest\.json names is not there"):
        OracleMethod().train(export, tmp_path / "work", seed=0)
