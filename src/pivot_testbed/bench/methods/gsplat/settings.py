"""The gsplat method's settings: what it trains at, for how long, with how many Gaussians, on which device.

Defaults are for the 2-core CPU machines, chosen by measurement on the demo scene's BM2 OO condition
(docs/gsplat.md): 500 steps at half the capture's resolution with at most 60,000 Gaussians score 25.1 dB PSNR
and 0.405 LPIPS against the built-in method's 18.5 dB and 0.441, in about 3.5 CPU-minutes for the whole run
(300 steps at a quarter: 22.5 dB, LPIPS 0.549; 1,000 at half: 26.4 dB, 0.330 in 6.3 CPU-minutes). A GPU run
raises `iterations` (simple_trainer: 30,000), lowers `downscale` and raises `max_gaussians`. Learning rates are gsplat's
`simple_trainer` defaults (splatfacto's): `means_lr` is per unit of scene scale (the training cameras'
spread), the others are absolute. Every field is validated when the settings are made, so a bad option is
an error naming it before anything trains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import StrEnum
from typing import Any

from pivot_testbed.bench.methods.options import settings_from_options

IMPLEMENTATION_VERSION = 1
"""Bump when a change alters results, so earlier runs are not mistaken for current ones."""
MAX_SH_DEGREE = 4
"""gsplat's spherical harmonics go up to degree 4."""


class Device(StrEnum):
    CPU = "cpu"
    """The PyTorch rasteriser (`rasterize_cpu`)."""
    CUDA = "cuda"
    """gsplat's CUDA kernels (the `gsplat` extra, compiled on first use)."""


_RANGES: dict[str, tuple[float, float]] = {
    "iterations": (1, 1_000_000),
    "downscale": (1, 16),
    "max_gaussians": (1, 20_000_000),
    "sh_degree": (0, MAX_SH_DEGREE),
    "sh_degree_interval": (1, 1_000_000),
    "refine_every": (1, 1_000_000),
    "ssim_lambda": (0.0, 1.0),
    "initial_opacity": (1e-4, 1.0 - 1e-4),
    "torch_threads": (1, 1024),
}
"""Closed ranges of the numeric options (learning rates: positive and finite)."""
_LEARNING_RATES = ("means_lr", "scales_lr", "quats_lr", "opacities_lr", "sh0_lr", "shn_lr", "background_lr")


@dataclass(frozen=True)
class GsplatSettings:
    """Everything that shapes the gsplat method's results (recorded with every run)."""

    iterations: int = 500
    """Optimizer steps, one training image each (gsplat's batch size 1)."""
    downscale: int = 2
    """Train on images reduced by this integer factor (box average, as `pivot export --downscale`)."""
    max_gaussians: int = 60_000
    """Budget: densification never grows the model past this many Gaussians; more initial points are subsampled."""
    sh_degree: int = 1
    """Largest spherical-harmonics degree of the colours (0: view-independent)."""
    sh_degree_interval: int = 100
    """One more SH degree every this many iterations (gsplat: 1000 of 30,000), up to `sh_degree`."""
    device: Device = Device.CPU
    torch_threads: int = 1
    """Torch's CPU threads while training and rendering (`torch.set_num_threads`). One by default: the
    projection is many small ops, and with two OpenMP threads on a 2-core machine that anything else uses,
    their spin-waiting made a 300-step training 5.5x slower in wall time and 7.7x in CPU time (docs/gsplat.md)."""
    refine_cameras: bool = False
    """Also optimize a per-image SE(3) correction of the training poses and a per-camera focal scale."""
    camera_lr: float = 1e-3
    """Adam learning rate of the camera corrections (radians, scene units, log focal)."""
    ssim_lambda: float = 0.2
    """Loss = (1 - lambda) L1 + lambda (1 - SSIM), as 3DGS and splatfacto."""
    means_lr: float = 1.6e-4
    scales_lr: float = 5e-3
    quats_lr: float = 1e-3
    opacities_lr: float = 5e-2
    sh0_lr: float = 2.5e-3
    shn_lr: float = 2.5e-3 / 20
    background_lr: float = 1e-2
    """The learned background colour (what no Gaussian covers: sky, the world's edge)."""
    initial_opacity: float = 0.1
    densify: bool = True
    """gsplat's `DefaultStrategy`: duplicate, split and prune (schedule scaled to `iterations`)."""
    refine_every: int = 25
    """Densify every this many iterations (gsplat: 100, with 30,000 iterations)."""
    grow_grad2d: float = 2e-4
    """Average screen-space gradient above which a Gaussian is duplicated or split (gsplat's default)."""

    def __post_init__(self) -> None:
        for name, (low, high) in _RANGES.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
                raise ValueError(f"gsplat option {name!r}: expected a number in [{low:g}, {high:g}], got {value!r}")
        integers = ("iterations", "downscale", "max_gaussians", "sh_degree", "sh_degree_interval", "refine_every")
        for name in (*integers, "torch_threads"):
            if not isinstance(getattr(self, name), int):
                raise ValueError(f"gsplat option {name!r}: expected an integer, got {getattr(self, name)!r}")
        for name in (*_LEARNING_RATES, "camera_lr", "grow_grad2d"):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not (math.isfinite(value) and value > 0)
            ):
                raise ValueError(f"gsplat option {name!r}: expected a positive finite number, got {value!r}")
        for name in ("refine_cameras", "densify"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"gsplat option {name!r}: expected true or false, got {getattr(self, name)!r}")
        try:
            object.__setattr__(self, "device", Device(self.device))
        except ValueError:
            known = ", ".join(d.value for d in Device)
            raise ValueError(f"gsplat option 'device': expected one of {known}, got {self.device!r}") from None

    @classmethod
    def from_options(cls, **options: Any) -> GsplatSettings:
        """Settings from keyword options (the field names); ValueError naming an unknown option."""
        return settings_from_options(cls, options, "gsplat")

    def as_dict(self) -> dict[str, Any]:
        return {
            f.name: (getattr(self, f.name).value if f.name == "device" else getattr(self, f.name)) for f in fields(self)
        }
