"""gsplat's `rasterization` for CPU tensors, in PyTorch: the same mathematics, arguments and return values.

    colors, alphas, meta = rasterization(means, quats, scales, opacities, sh_coeffs, viewmats, Ks, width, height,
                                         sh_degree=3, backgrounds=background)

It follows gsplat 1.5.3 in unpacked mode (`packed=False`): the EWA projection with the clamped
perspective Jacobian, `eps2d` blur and (antialiased) compensation, gsplat's opacity-aware box and culling,
SH colours along the direction from the camera centre to the Gaussian plus 0.5 clamped at 0, and front-to-
back compositing with alpha = min(0.999, opacity exp(-sigma)), the 1/255 skip and the 1e-4 transmittance
cut-off. Gradients reach means, quats, scales, opacities, colours / SH coefficients, backgrounds, viewmats
and Ks; `meta["means2d"]` is the tensor whose `.grad` (after `retain_grad()`) or `.absgrad` (with
`absgrad=True`) gsplat's `DefaultStrategy` reads. What gsplat offers beyond this (packed mode, batch
dimensions, other camera models, distortion, distributed rendering) is refused with an error.
"""

from __future__ import annotations

from typing import Any

import torch

from pivot_testbed.bench.methods.gsplat._composite import BACKENDS, DEFAULT_FRAGMENT_BUDGET, composite, make_plan
from pivot_testbed.bench.methods.gsplat._projection import check_finite_cameras, project
from pivot_testbed.bench.methods.gsplat._sh import MAX_SH_DEGREE, sh_colors

RENDER_MODES = ("RGB", "D", "ED", "RGB+D", "RGB+ED")
RASTERIZE_MODES = ("classic", "antialiased")


def rasterization(
    means: torch.Tensor,
    quats: torch.Tensor,
    scales: torch.Tensor,
    opacities: torch.Tensor,
    colors: torch.Tensor,
    viewmats: torch.Tensor,
    Ks: torch.Tensor,
    width: int,
    height: int,
    near_plane: float = 0.01,
    far_plane: float = 1e10,
    radius_clip: float = 0.0,
    eps2d: float = 0.3,
    sh_degree: int | None = None,
    packed: bool = False,
    backgrounds: torch.Tensor | None = None,
    render_mode: str = "RGB",
    absgrad: bool = False,
    rasterize_mode: str = "classic",
    camera_model: str = "pinhole",
    fragment_budget: int = DEFAULT_FRAGMENT_BUDGET,
    backend: str = "compiled",
) -> tuple[torch.Tensor, torch.Tensor, dict[str, Any]]:
    """Render N Gaussians through C cameras -> (colours [C, H, W, D], alphas [C, H, W, 1], meta).

    Arguments as gsplat's: `means` [N, 3], `quats` [N, 4] (w, x, y, z; normalized here), `scales` [N, 3]
    (linear), `opacities` [N] in [0, 1], `colors` [N, D] or [C, N, D] post-activation, or SH coefficients
    [N, K, 3] or [C, N, K, 3] with `sh_degree`; `viewmats` [C, 4, 4] cam_from_world (OpenCV axes), `Ks`
    [C, 3, 3]; `backgrounds` [C, D]. This implementation's own: `backend` "compiled" (default: gsplat's
    tile loops compiled with Numba, memory O(Gaussians + pixels)) or "torch" (vectorized PyTorch fragment
    runs, several times slower, kept as the plain-PyTorch form and benchmark baseline), and, for "torch",
    `fragment_budget`, the (pixel, Gaussian) pairs held at once, i.e. the memory. Neither changes the result.

    `meta` holds gsplat's unpacked keys: `radii` [C, N, 2] int32, `means2d` [C, N, 2], `depths` [C, N],
    `conics` [C, N, 3], `opacities` [C, N] (times the compensation when antialiased), `gaussian_ids`,
    `camera_ids` and `batch_ids` (None), `width`, `height`, `n_cameras`, `n_batches`.
    """
    n_gaussians = _check_inputs(
        means, quats, scales, opacities, colors, viewmats, Ks, width, height, sh_degree, packed, backgrounds,
        render_mode, rasterize_mode, camera_model, fragment_budget, backend,
    )  # fmt: skip
    check_finite_cameras(viewmats, Ks)
    n_cameras = viewmats.shape[0]
    projection = project(
        means, quats, scales, opacities, viewmats, Ks, width, height,
        near_plane=near_plane, far_plane=far_plane, radius_clip=radius_clip, eps2d=eps2d,
        antialiased=rasterize_mode == "antialiased",
    )  # fmt: skip
    visible = projection.visible

    if sh_degree is None:
        pair_colors = colors if colors.dim() == 3 else colors[None].expand(n_cameras, -1, -1)
    else:
        # evaluated for the visible pairs only (the others are not drawn; gsplat masks them too)
        camera_centers = torch.linalg.inv(viewmats)[:, :3, 3]  # [C, 3] world
        pairs = torch.nonzero(visible.reshape(-1)).squeeze(1)
        camera, gaussian = pairs // n_gaussians, pairs % n_gaussians
        coeffs = colors[gaussian] if colors.dim() == 3 else colors[camera, gaussian]
        shaded = torch.clamp_min(sh_colors(sh_degree, means[gaussian] - camera_centers[camera], coeffs) + 0.5, 0.0)
        pair_colors = torch.zeros(n_cameras * n_gaussians, 3, dtype=shaded.dtype).index_put((pairs,), shaded)
        pair_colors = pair_colors.reshape(n_cameras, n_gaussians, 3)
    depth_channel = projection.depths[..., None]
    if render_mode in ("RGB+D", "RGB+ED"):
        pair_colors = torch.cat([pair_colors, depth_channel], dim=-1)
    elif render_mode in ("D", "ED"):
        pair_colors = depth_channel
    n_channels = pair_colors.shape[-1]

    plan = make_plan(visible, projection.depths, projection.means2d, projection.radii, width, height, fragment_budget)
    accumulated, alpha = composite(
        projection.means2d, projection.conics, projection.opacities, pair_colors, plan, absgrad, height, backend
    )
    render_colors = accumulated.reshape(n_cameras, height, width, n_channels)
    render_alphas = alpha.reshape(n_cameras, height, width, 1)
    if backgrounds is not None:
        if render_mode in ("D", "ED"):
            pass  # gsplat draws depth over a zero background
        else:
            if render_mode in ("RGB+D", "RGB+ED"):
                backgrounds = torch.cat([backgrounds, torch.zeros_like(backgrounds[:, :1])], dim=-1)
            render_colors = render_colors + backgrounds[:, None, None, :] * (1.0 - render_alphas)
    if render_mode in ("ED", "RGB+ED"):
        expected_depth = render_colors[..., -1:] / render_alphas.clamp(min=1e-10)
        render_colors = torch.cat([render_colors[..., :-1], expected_depth], dim=-1)

    meta: dict[str, Any] = {
        "batch_ids": None,
        "camera_ids": None,
        "gaussian_ids": None,
        "radii": projection.radii,
        "means2d": projection.means2d,
        "depths": projection.depths,
        "conics": projection.conics,
        "opacities": projection.opacities,
        "width": width,
        "height": height,
        "n_batches": 1,
        "n_cameras": n_cameras,
        "n_gaussians": n_gaussians,
    }
    return render_colors, render_alphas, meta


def _check_inputs(
    means: torch.Tensor,
    quats: torch.Tensor,
    scales: torch.Tensor,
    opacities: torch.Tensor,
    colors: torch.Tensor,
    viewmats: torch.Tensor,
    Ks: torch.Tensor,
    width: int,
    height: int,
    sh_degree: int | None,
    packed: bool,
    backgrounds: torch.Tensor | None,
    render_mode: str,
    rasterize_mode: str,
    camera_model: str,
    fragment_budget: int,
    backend: str,
) -> int:
    """Clear errors naming the argument and what was expected; returns N."""
    if packed:
        raise ValueError("packed: the CPU rasteriser has gsplat's unpacked layout only; pass packed=False")
    if camera_model != "pinhole":
        raise ValueError(f"camera_model: only 'pinhole' is implemented on CPU, got {camera_model!r}")
    if render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode: expected one of {RENDER_MODES}, got {render_mode!r}")
    if rasterize_mode not in RASTERIZE_MODES:
        raise ValueError(f"rasterize_mode: expected one of {RASTERIZE_MODES}, got {rasterize_mode!r}")
    if width <= 0 or height <= 0:
        raise ValueError(f"width, height: expected positive image sizes, got {width} x {height}")
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {BACKENDS}, got {backend!r}")
    if fragment_budget <= 0:
        raise ValueError(f"fragment_budget: expected a positive count, got {fragment_budget}")
    if means.dim() != 2 or means.shape[1] != 3:
        raise ValueError(f"means: expected [N, 3], got {list(means.shape)} (batch dimensions are not supported)")
    n = means.shape[0]
    expected = {"quats": (quats, (n, 4)), "scales": (scales, (n, 3)), "opacities": (opacities, (n,))}
    for name, (tensor, shape) in expected.items():
        if tuple(tensor.shape) != shape:
            raise ValueError(f"{name}: expected {list(shape)}, got {list(tensor.shape)}")
    if viewmats.dim() != 3 or viewmats.shape[1:] != (4, 4):
        raise ValueError(f"viewmats: expected [C, 4, 4], got {list(viewmats.shape)}")
    c = viewmats.shape[0]
    if tuple(Ks.shape) != (c, 3, 3):
        raise ValueError(f"Ks: expected [{c}, 3, 3] (one per viewmat), got {list(Ks.shape)}")
    if sh_degree is None:
        if not (colors.dim() == 2 and colors.shape[0] == n) and not (colors.dim() == 3 and colors.shape[:2] == (c, n)):
            raise ValueError(f"colors: expected [N, D] or [C, N, D] without sh_degree, got {list(colors.shape)}")
    else:
        if not 0 <= sh_degree <= MAX_SH_DEGREE:
            raise ValueError(f"sh_degree: expected 0..{MAX_SH_DEGREE} on CPU, got {sh_degree}")
        layout_ok = (colors.dim() == 3 and colors.shape[0] == n) or (colors.dim() == 4 and colors.shape[:2] == (c, n))
        if not layout_ok or colors.shape[-1] != 3 or colors.shape[-2] < (sh_degree + 1) ** 2:
            raise ValueError(
                f"colors: expected SH coefficients [N, K, 3] or [C, N, K, 3] with K >= {(sh_degree + 1) ** 2} "
                f"for sh_degree {sh_degree}, got {list(colors.shape)}"
            )
    n_channels = 3 if sh_degree is not None else colors.shape[-1]
    if backgrounds is not None and tuple(backgrounds.shape) != (c, n_channels):
        raise ValueError(f"backgrounds: expected [{c}, {n_channels}], got {list(backgrounds.shape)}")
    tensors = (means, quats, scales, opacities, colors, viewmats, Ks)
    if any(t.device.type != "cpu" for t in tensors):
        raise ValueError("rasterization (CPU): every tensor must be on the CPU; use gsplat's for CUDA tensors")
    return n
