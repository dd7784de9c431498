"""The Gaussians: gsplat's parameterisation, their initialisation from the export's points, and the saved model.

Parameters as gsplat's `simple_trainer` and `DefaultStrategy` expect them: `means` [N, 3] (export world),
`scales` [N, 3] (log of the standard deviations), `quats` [N, 4] (wxyz, unnormalized), `opacities` [N]
(logits), `sh0` [N, 1, 3] and `shN` [N, K - 1, 3] (spherical-harmonics coefficients of the colour, K =
(degree + 1)^2; gsplat adds 0.5 to the evaluated colour). Initialisation as `simple_trainer`'s from SfM
points: each Gaussian isotropic with the mean distance to its 3 nearest neighbours, a random rotation, the
initial opacity, and the point's colour in the degree-0 coefficient.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from pivot_testbed.fsutil import atomic_write_bytes

SH_C0 = 0.28209479177387814
"""The degree-0 spherical harmonic, 1 / (2 sqrt(pi))."""
PARAMETER_NAMES = ("means", "scales", "quats", "opacities", "sh0", "shN")
MODEL_FILE = "gaussians.pt"
RANDOM_POINTS = 10_000
"""Points drawn in the cameras' box when the export has fewer than `MIN_POINTS` (gsplat's random init)."""
MIN_POINTS = 10


def rgb_to_sh(rgb: torch.Tensor) -> torch.Tensor:
    return (rgb - 0.5) / SH_C0


def sh_bases(degree: int) -> int:
    return (degree + 1) ** 2


def initial_points(
    xyz: NDArray[np.float64], rgb: NDArray[np.uint8], camera_centres: NDArray[np.float64], budget: int, seed: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The points to start from, (M, 3) and colours (M, 3) in [0, 1], at most `budget` of them.

    The export's points, subsampled at random (seeded) to the budget; too few of them and random points in
    the box of the training cameras grown 1.5x (gsplat's `init_type="random"`), grey.
    """
    rng = np.random.default_rng(seed)
    colours = np.asarray(rgb, dtype=np.float64) / 255.0
    if len(xyz) < MIN_POINTS:
        low, high = camera_centres.min(axis=0), camera_centres.max(axis=0)
        centre, half = (low + high) / 2, np.maximum((high - low) / 2, 1e-3) * 1.5
        xyz = centre + rng.uniform(-1.0, 1.0, (min(RANDOM_POINTS, budget), 3)) * half
        colours = np.full((len(xyz), 3), 0.5)
    if len(xyz) > budget:
        keep = np.sort(rng.choice(len(xyz), budget, replace=False))
        xyz, colours = xyz[keep], colours[keep]
    return np.asarray(xyz, dtype=np.float64), colours


def initial_parameters(
    xyz: NDArray[np.float64], colours: NDArray[np.float64], sh_degree: int, initial_opacity: float
) -> dict[str, torch.Tensor]:
    """gsplat's parameters (module docstring) for points `xyz` with `colours` in [0, 1]; uses torch's RNG."""
    points = torch.as_tensor(xyz, dtype=torch.float32)
    if len(xyz) >= 4:
        distances, _ = cKDTree(xyz).query(xyz, k=4)
        spacing = np.maximum(distances[:, 1:].mean(axis=1), 1e-7)
    else:
        spacing = np.full(len(xyz), 0.01)
    n = len(xyz)
    scales = torch.log(torch.as_tensor(spacing, dtype=torch.float32)).unsqueeze(-1).repeat(1, 3)
    sh = torch.zeros(n, sh_bases(sh_degree), 3)
    sh[:, 0, :] = rgb_to_sh(torch.as_tensor(colours, dtype=torch.float32))
    return {
        "means": points,
        "scales": scales,
        "quats": torch.rand(n, 4),
        "opacities": torch.full((n,), math.log(initial_opacity / (1.0 - initial_opacity))),
        "sh0": sh[:, :1, :].contiguous(),
        "shN": sh[:, 1:, :].contiguous(),
    }


@dataclass(frozen=True)
class TrainedGaussians:
    """What `render` needs: the Gaussians (activated), the background, the SH degree."""

    means: torch.Tensor
    quats: torch.Tensor
    scales: torch.Tensor
    """Linear standard deviations."""
    opacities: torch.Tensor
    """In [0, 1]."""
    sh: torch.Tensor
    """[N, K, 3]."""
    background_rgb: torch.Tensor
    """(3,) in [0, 1]."""
    sh_degree: int

    def __len__(self) -> int:
        return int(self.means.shape[0])

    @classmethod
    def from_parameters(
        cls, params: Mapping[str, torch.Tensor], background_rgb: torch.Tensor, sh_degree: int
    ) -> TrainedGaussians:
        with torch.no_grad():
            return cls(
                means=params["means"].detach().cpu().clone(),
                quats=torch.nn.functional.normalize(params["quats"].detach(), dim=-1).cpu(),
                scales=torch.exp(params["scales"].detach()).cpu(),
                opacities=torch.sigmoid(params["opacities"].detach()).cpu(),
                sh=torch.cat([params["sh0"], params["shN"]], dim=1).detach().cpu(),
                background_rgb=background_rgb.detach().cpu().clamp(0.0, 1.0),
                sh_degree=sh_degree,
            )

    def to(self, device: torch.device) -> TrainedGaussians:
        return TrainedGaussians(
            self.means.to(device),
            self.quats.to(device),
            self.scales.to(device),
            self.opacities.to(device),
            self.sh.to(device),
            self.background_rgb.to(device),
            self.sh_degree,
        )

    def save(self, work_dir: Path) -> Path:
        """Write `work_dir/gaussians.pt` atomically (tensors only: it loads with `weights_only=True`)."""
        document = {
            "means": self.means,
            "quats": self.quats,
            "scales": self.scales,
            "opacities": self.opacities,
            "sh": self.sh,
            "background_rgb": self.background_rgb,
            "sh_degree": torch.tensor(self.sh_degree),
        }
        buffer = io.BytesIO()
        torch.save(document, buffer)
        target = Path(work_dir) / MODEL_FILE
        atomic_write_bytes(target, buffer.getvalue())
        return target

    @classmethod
    def load(cls, work_dir: Path) -> TrainedGaussians:
        path = Path(work_dir) / MODEL_FILE
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no trained Gaussians (train the gsplat method first)")
        document = torch.load(path, map_location="cpu", weights_only=True)
        return cls(
            means=document["means"],
            quats=document["quats"],
            scales=document["scales"],
            opacities=document["opacities"],
            sh=document["sh"],
            background_rgb=document["background_rgb"],
            sh_degree=int(document["sh_degree"]),
        )
