"""PSNR in decibels: ``10 log10(data_range^2 / MSE)``, MSE over pixels and the three channels.

By default every pixel counts, as nerfstudio, gsplat and the 3DGS code report it: a pixel a method did
not render holds whatever the method wrote there (typically black) and is scored like any other. For
analysis, a boolean valid mask restricts the MSE to the pixels marked True. Identical images give
``inf``; a mask with no valid pixel gives ``nan``.
"""

from __future__ import annotations

import torch

from pivot_testbed.metrics.batching import sub_batches
from pivot_testbed.metrics.inputs import ImageArray, MaskArray, check_mask, check_single


def psnr_per_frame(
    pred: torch.Tensor, target: torch.Tensor, data_range: float = 1.0, mask: torch.Tensor | None = None
) -> torch.Tensor:
    """PSNR (dB) of each frame of two ``(N, H, W, 3)`` float tensors, as an ``(N,)`` float64 tensor.

    ``mask`` is an ``(N, H, W)`` bool tensor (True = the pixel counts) or None for all pixels.
    Arithmetic is in float32, or float64 for float64 input; torch's cascade summation keeps the
    relative error of a float32 MSE near 1e-7 (below 1e-6 dB). Frames are taken in sub-batches
    (:func:`~pivot_testbed.metrics.batching.sub_batches`). No input checks: this is the tensor core
    behind :func:`psnr` and ``ImageMetrics``, which check their inputs.
    """
    n, h, w, c = pred.shape
    dtype = torch.promote_types(torch.promote_types(pred.dtype, target.dtype), torch.float32)
    mse = torch.empty(n, dtype=torch.float64, device=pred.device)
    for part in sub_batches(n, h * w * c * dtype.itemsize, pred.device):
        squared = torch.sub(pred[part].to(dtype), target[part].to(dtype)).square_()
        if mask is None:
            mse[part] = squared.mean(dim=(1, 2, 3))
        else:
            weight = mask[part].to(squared.dtype).unsqueeze(-1)
            count = weight.sum(dim=(1, 2, 3)).double() * c
            mse[part] = squared.mul_(weight).sum(dim=(1, 2, 3)).double() / count
    return 10.0 * torch.log10(data_range**2 / mse)


def psnr(pred: ImageArray, target: ImageArray, *, mask: MaskArray | None = None, data_range: float = 1.0) -> float:
    """PSNR (dB) of one ``(H, W, 3)`` float image against its target, values in ``[0, data_range]``.

    ``mask`` (``(H, W)`` bool, True = valid) restricts the error to valid pixels; see the module
    docstring for the default. Raises ``ValueError`` on a wrong shape, dtype or value range.
    """
    pred_t, target_t = check_single(pred, target, data_range)
    mask_t = None if mask is None else check_mask(mask, pred_t.shape).to(pred_t.device)
    with torch.inference_mode():
        value = psnr_per_frame(pred_t, target_t.to(pred_t.device), data_range, mask_t)
    return float(value[0])
