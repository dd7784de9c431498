"""Training the Gaussians for real on the tiny scene: it learns, it is reproducible, it stops on a NaN loss."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from pivot_testbed.bench.methods.builtin.training_views import TrainingView, read_model
from pivot_testbed.bench.methods.gsplat.method import TRAIN_SUMMARY, GsplatMethod
from pivot_testbed.bench.methods.gsplat.model import MODEL_FILE, TrainedGaussians, initial_parameters, initial_points
from pivot_testbed.bench.methods.gsplat.settings import GsplatSettings
from pivot_testbed.bench.methods.gsplat.train import (
    TrainingDivergedError,
    downscale_image,
    render_image,
    torch_threads,
    train_gaussians,
)
from pivot_testbed.export.images import downscaled_intrinsics
from pivot_testbed.metrics import psnr
from tests.bench.methods.gsplat.conftest import FAST

MIN_GAIN_DB = 1.5
"""How far the trained model must beat its own initialisation on the training views (measured: 16.6 -> 18.8 dB)."""


def _points(export: Path) -> tuple[np.ndarray, np.ndarray]:
    points = list(read_model(export).points3D.values())
    return np.array([p.xyz for p in points]), np.array([p.color for p in points], dtype=np.uint8)


def _mean_psnr(gaussians: TrainedGaussians, views: list[TrainingView], downscale: int) -> float:
    """At the training resolution (the captured images box-averaged as training sees them)."""
    scores = []
    for view in views:
        intrinsics = downscaled_intrinsics(view.intrinsics, downscale)
        image = render_image(gaussians, intrinsics, view.world_from_cam, torch.device("cpu"))
        target = downscale_image(view.image, downscale)
        scores.append(psnr(image.astype(np.float32) / 255, target.astype(np.float32) / 255))
    return float(np.mean(scores))


def test_training_beats_the_initial_model_on_the_training_views(
    gsplat_export: Path, gsplat_views: list[TrainingView]
) -> None:
    xyz, rgb = _points(gsplat_export)
    settings = GsplatSettings(**{**FAST, "iterations": 80, "refine_every": 20})
    torch.manual_seed(0)
    start_xyz, colours = initial_points(xyz, rgb, np.array([v.world_from_cam[:3, 3] for v in gsplat_views]), 1500, 0)
    initial = TrainedGaussians.from_parameters(
        initial_parameters(start_xyz, colours, settings.sh_degree, settings.initial_opacity),
        torch.full((3,), 0.5),
        settings.sh_degree,
    )
    trained = train_gaussians(gsplat_views, xyz, rgb, settings, seed=0)
    sample = gsplat_views[::6]  # both orbits and the fisheye traversal
    before, after = (_mean_psnr(g, sample, settings.downscale) for g in (initial, trained.gaussians))
    print(f"training views: initial {before:.2f} dB, trained {after:.2f} dB")
    assert after > before + MIN_GAIN_DB


def _parameters(work: Path) -> dict[str, torch.Tensor]:
    return torch.load(work / MODEL_FILE, weights_only=True)


def test_the_same_seed_gives_the_same_model_and_another_seed_another(gsplat_export: Path, tmp_path: Path) -> None:
    method = GsplatMethod.from_options(**FAST)
    for name, seed in (("a", 0), ("b", 0), ("c", 1)):
        method.train(gsplat_export, tmp_path / name, seed=seed)
    first, second, other = (_parameters(tmp_path / name) for name in "abc")
    summary = json.loads((tmp_path / "a" / TRAIN_SUMMARY).read_text())
    assert summary["densification"]["refine_start_iter"] < FAST["iterations"]  # densification took part
    for key in first:
        assert torch.equal(first[key], second[key]), key
    assert not torch.equal(first["means"], other["means"]) or len(first["means"]) != len(other["means"])


def test_the_budget_caps_the_gaussians(gsplat_export: Path, gsplat_views: list[TrainingView]) -> None:
    xyz, rgb = _points(gsplat_export)
    settings = GsplatSettings(**{**FAST, "max_gaussians": 400, "grow_grad2d": 1e-6})  # everything wants to grow
    result = train_gaussians(gsplat_views, xyz, rgb, settings, seed=0)
    assert result.summary["initial_gaussians"] == 400 < len(xyz)
    assert len(result.gaussians) <= 400


def test_refined_cameras_are_recorded(gsplat_export: Path, gsplat_views: list[TrainingView]) -> None:
    xyz, rgb = _points(gsplat_export)
    settings = GsplatSettings(**{**FAST, "refine_cameras": True, "densify": False, "iterations": 10})
    refinement = train_gaussians(gsplat_views, xyz, rgb, settings, seed=0).summary["camera_refinement"]
    assert len(refinement["rotation_deg"]) == len(gsplat_views) and len(refinement["focal_scale"]) == 3
    moved = [name for name, degrees in refinement["rotation_deg"].items() if degrees > 0]
    assert moved and all(np.isfinite(list(refinement["translation"].values())))
    assert any(scale != 1.0 for scale in refinement["focal_scale"])


def test_a_diverging_loss_stops_with_the_iteration_and_leaves_no_model(gsplat_export: Path, tmp_path: Path) -> None:
    method = GsplatMethod.from_options(**FAST, sh0_lr=1e30)  # colours of 1e30: SSIM's squares overflow
    with pytest.raises(TrainingDivergedError, match=r"at iteration (\d+).*last finite loss: [0-9.]+ at iteration"):
        method.train(gsplat_export, tmp_path / "work", seed=0)
    assert not (tmp_path / "work" / MODEL_FILE).exists() and not (tmp_path / "work" / TRAIN_SUMMARY).exists()


def test_cuda_without_a_gpu_is_an_error_naming_the_option(gsplat_export: Path, tmp_path: Path) -> None:
    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    method = GsplatMethod.from_options(device="cuda")
    with pytest.raises(ValueError, match=r"gsplat option 'device'.*no CUDA"):
        method.train(gsplat_export, tmp_path / "work", seed=0)
    assert not (tmp_path / "work").exists()


def test_training_uses_the_threads_option_and_restores_torchs_own(
    gsplat_export: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The optimizer steps run with `torch_threads` threads; torch's own setting is back afterwards, also after
    an error inside the block."""
    outside = torch.get_num_threads()
    torch.set_num_threads(3)  # anything but the option's value, so that restoring it is seen
    before = torch.get_num_threads()
    seen: list[int] = []
    original = torch.optim.Adam.step

    def recording_step(self: torch.optim.Adam, *args: Any, **kwargs: Any) -> Any:
        seen.append(torch.get_num_threads())
        return original(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", recording_step)
    GsplatMethod.from_options(**{**FAST, "iterations": 2, "torch_threads": 1}).train(gsplat_export, tmp_path, 0)
    assert seen and set(seen) == {1}
    assert torch.get_num_threads() == before
    with pytest.raises(RuntimeError), torch_threads(1):
        raise RuntimeError
    assert torch.get_num_threads() == before
    torch.set_num_threads(outside)
