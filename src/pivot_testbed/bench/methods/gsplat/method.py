"""The `gsplat` benchmark method: 3D Gaussian splatting trained by gradient descent (the model Splatfacto uses).

It reads the COLMAP export (training images with the condition's poses and intrinsics, the scene's sparse
points), trains the Gaussians (`train`), and renders every evaluation camera at its pose, intrinsics and
size through `protocol.write_render`. On CPU it rasterises with the PyTorch rasteriser, on CUDA with gsplat's
kernels (`rasterize`). `train` writes `gaussians.pt` and `train.json` into the work folder when training has
finished, and nothing before: a run cut off or stopped by a diverging loss leaves no model behind, and the
benchmark runner redoes it. Torch and the trainer are imported when a method trains or renders, so the
registry (and `pivot --help`) stays light.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pivot_testbed import jsonio
from pivot_testbed.bench.methods.gsplat.settings import IMPLEMENTATION_VERSION, GsplatSettings
from pivot_testbed.bench.methods.protocol import EvalCamera, write_render
from pivot_testbed.fsutil import atomic_write_text

TRAIN_SUMMARY = "train.json"


class GsplatMethod:
    """3D Gaussian splatting (see the module docstring); options are the fields of `GsplatSettings`."""

    name = "gsplat"

    def __init__(self, settings: GsplatSettings | None = None) -> None:
        self.config = settings or GsplatSettings()

    @classmethod
    def from_options(cls, **options: Any) -> GsplatMethod:
        """Build from keyword options (the `GsplatSettings` fields); ValueError naming a bad or unknown one."""
        return cls(GsplatSettings.from_options(**options))

    def settings(self) -> dict[str, Any]:
        return {"implementation_version": IMPLEMENTATION_VERSION, **self.config.as_dict()}

    def train(self, export_dir: Path, work_dir: Path, seed: int) -> None:
        """Train the Gaussians on the export's training images; write them and a summary into `work_dir`."""
        import numpy as np

        from pivot_testbed.bench.methods.builtin.training_views import read_model, read_training_views
        from pivot_testbed.bench.methods.gsplat.train import torch_threads, train_gaussians

        export_dir, work_dir = Path(export_dir), Path(work_dir)
        model = read_model(export_dir)
        views = read_training_views(export_dir, model)
        points = list(model.points3D.values())
        xyz = np.array([p.xyz for p in points], dtype=np.float64).reshape(-1, 3)
        rgb = np.array([p.color for p in points], dtype=np.uint8).reshape(-1, 3)
        with torch_threads(self.config.torch_threads):
            result = train_gaussians(views, xyz, rgb, self.config, seed)
        work_dir.mkdir(parents=True, exist_ok=True)
        result.gaussians.save(work_dir)
        summary = {**result.summary, "export_points": len(xyz), "settings": self.settings()}
        atomic_write_text(work_dir / TRAIN_SUMMARY, jsonio.dumps(summary, TRAIN_SUMMARY, indent=1, default=str) + "\n")

    def render(self, export_dir: Path, work_dir: Path, cameras: Sequence[EvalCamera], out_dir: Path) -> None:
        """Write `out_dir/<camera.id>.png` for every camera, at its intrinsics (distortion included) and size."""
        import torch

        from pivot_testbed.bench.methods.gsplat.model import TrainedGaussians
        from pivot_testbed.bench.methods.gsplat.train import render_image, torch_threads

        device = torch.device(self.config.device.value)
        gaussians = TrainedGaussians.load(Path(work_dir)).to(device)
        with torch_threads(self.config.torch_threads):
            for camera in cameras:
                image = render_image(gaussians, camera.intrinsics, camera.world_from_cam, device)
                write_render(out_dir, camera.id, image)
