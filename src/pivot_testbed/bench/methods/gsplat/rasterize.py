"""One rasterisation call for both devices: gsplat's CUDA kernels for CUDA tensors, the PyTorch one for CPU.

Both take gsplat's arguments (means [N, 3], quats [N, 4] wxyz, scales [N, 3] linear, opacities [N] in
[0, 1], SH coefficients [N, K, 3] with `sh_degree`, viewmats [C, 4, 4] cam_from_world OpenCV, Ks [C, 3, 3]
with the pixel centre convention of COLMAP) and return gsplat's `(colors [C, H, W, 3], alphas [C, H, W, 1],
meta)`, where `meta` holds what `DefaultStrategy` reads (`means2d`, `radii`, `width`, `height`,
`n_cameras`, `gaussian_ids`). CUDA runs unpacked (`packed=False`) so `radii` and `means2d` are [C, N, 2] on
both devices and the strategy is called the same way.
"""

from __future__ import annotations

import functools
from typing import Any

import torch


class GsplatUnavailableError(RuntimeError):
    """CUDA rasterisation was asked for but the gsplat package or its compiled kernels are missing."""


@functools.cache
def cuda_rasterization() -> Any:
    """gsplat's `rasterization`, its CUDA kernels loaded (compiled on first use, which takes minutes).

    Raises `GsplatUnavailableError` saying what is missing: the package, or the kernels (gsplat builds them
    with the CUDA toolkit's nvcc and ninja; without a toolkit it leaves them unset and says so).
    """
    try:
        from gsplat import rasterization
    except ImportError as error:
        raise GsplatUnavailableError(
            f"device 'cuda' needs the gsplat package ({error}); install the extra: pip install 'pivot-testbed[gsplat]'"
        ) from None
    try:
        from gsplat.cuda._backend import _C
    except Exception as error:  # a failed JIT build raises whatever the compiler step raised
        raise GsplatUnavailableError(
            f"gsplat could not build its CUDA kernels ({type(error).__name__}: {error}); "
            "they compile on first use with the CUDA toolkit (nvcc) and ninja"
        ) from error
    if _C is None:
        raise GsplatUnavailableError(
            "gsplat found no CUDA toolkit (nvcc) to build its kernels with; install one or a machine with one"
        )
    return rasterization


def rasterize(
    means: torch.Tensor,
    quats: torch.Tensor,
    scales: torch.Tensor,
    opacities: torch.Tensor,
    colors: torch.Tensor,
    viewmats: torch.Tensor,
    Ks: torch.Tensor,
    width: int,
    height: int,
    sh_degree: int,
    backgrounds: torch.Tensor | None = None,
    near_plane: float = 0.01,
    far_plane: float = 1e10,
    eps2d: float = 0.3,
    absgrad: bool = False,
) -> tuple[torch.Tensor, torch.Tensor, dict[str, Any]]:
    """Render the Gaussians through every camera on the tensors' device (see the module docstring)."""
    arguments: dict[str, Any] = {
        "means": means,
        "quats": quats,
        "scales": scales,
        "opacities": opacities,
        "colors": colors,
        "viewmats": viewmats,
        "Ks": Ks,
        "width": width,
        "height": height,
        "near_plane": near_plane,
        "far_plane": far_plane,
        "eps2d": eps2d,
        "sh_degree": sh_degree,
        "backgrounds": backgrounds,
        "rasterize_mode": "classic",
        "absgrad": absgrad,
    }
    if means.is_cuda:
        colors_out, alphas, meta = cuda_rasterization()(packed=False, **arguments)
        return colors_out, alphas, dict(meta)
    from pivot_testbed.bench.methods.gsplat.rasterize_cpu import rasterization as cpu_rasterization

    colors_out, alphas, meta = cpu_rasterization(**arguments)
    return colors_out, alphas, dict(meta)
