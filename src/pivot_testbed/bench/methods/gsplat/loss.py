"""The photometric loss of 3DGS and splatfacto: (1 - lambda) L1 + lambda (1 - SSIM), differentiable.

The SSIM is the metrics' (11-tap Gaussian window, sigma 1.5, K1 0.01, K2 0.03, "valid" filtering) written
without the in-place steps that make `metrics.ssim` fast but not differentiable.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from pivot_testbed.metrics.ssim import K1, K2, gaussian_kernel

_TAPS = gaussian_kernel(11, 1.5)


def ssim(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean SSIM of two (H, W, 3) images in [0, 1], as a differentiable scalar."""
    taps = _TAPS.to(dtype=pred.dtype, device=pred.device)
    window = taps.numel()
    x, y = pred.permute(2, 0, 1).unsqueeze(0), target.permute(2, 0, 1).unsqueeze(0)
    moments = torch.cat([x, y, x * x, y * y, x * y], dim=1)
    groups = moments.shape[1]
    moments = F.conv2d(moments, taps.view(1, 1, 1, window).expand(groups, 1, 1, window), groups=groups)
    moments = F.conv2d(moments, taps.view(1, 1, window, 1).expand(groups, 1, window, 1), groups=groups)
    mu_x, mu_y, e_xx, e_yy, e_xy = moments.split(3, dim=1)
    var_x, var_y, cov = e_xx - mu_x * mu_x, e_yy - mu_y * mu_y, e_xy - mu_x * mu_y
    c1, c2 = K1**2, K2**2
    ssim_map = ((2 * mu_x * mu_y + c1) * (2 * cov + c2)) / ((mu_x * mu_x + mu_y * mu_y + c1) * (var_x + var_y + c2))
    return ssim_map.mean()


def photometric_loss(pred: torch.Tensor, target: torch.Tensor, ssim_lambda: float) -> torch.Tensor:
    """(1 - ssim_lambda) mean |pred - target| + ssim_lambda (1 - SSIM(pred, target)), images (H, W, 3)."""
    l1 = (pred - target).abs().mean()
    if ssim_lambda == 0:
        return l1
    return (1.0 - ssim_lambda) * l1 + ssim_lambda * (1.0 - ssim(pred, target))
