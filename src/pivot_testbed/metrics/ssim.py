"""SSIM with an 11-tap Gaussian window (sigma 1.5), K1 = 0.01, K2 = 0.03, per channel then averaged.

This is the SSIM that nerfstudio and gsplat report (torchmetrics' ``structural_similarity_index_measure``
with its defaults) and that ``skimage.metrics.structural_similarity(..., gaussian_weights=True,
sigma=1.5, use_sample_covariance=False, data_range=1)`` computes. Both evaluate the SSIM map only where
the whole window lies inside the image: skimage filters with reflect padding and then crops
``(window - 1) / 2`` pixels from every border before the mean, torchmetrics pads and crops the same
border. Here the filter is applied without padding ("valid" convolution), which gives exactly that
cropped map with no padding work: an ``(H, W)`` image yields an ``(H - 10, W - 10)`` map, whose mean
over pixels and channels is the score (range [-1, 1], 1 = identical). (The original 3DGS evaluation
code differs: it zero-pads and averages the full map, which lowers scores slightly near the borders.)

The Gaussian is separable, so the local moments are filtered with two depthwise 1-D convolutions.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from pivot_testbed.metrics.batching import sub_batches
from pivot_testbed.metrics.inputs import ImageArray, MaskArray, check_mask, check_single

K1 = 0.01
K2 = 0.03


def gaussian_kernel(
    window: int = 11, sigma: float = 1.5, *, dtype: torch.dtype = torch.float32, device: torch.device | None = None
) -> torch.Tensor:
    """The normalized 1-D Gaussian window, ``(window,)``: taps at integer offsets from the centre.

    With ``window=11, sigma=1.5`` this equals scipy's ``gaussian_filter`` kernel for ``truncate=3.5``
    (what skimage uses) and torchmetrics' SSIM kernel.
    """
    if window < 1 or window % 2 == 0:
        raise ValueError(f"SSIM window must be a positive odd number of pixels, got {window}")
    if sigma <= 0:
        raise ValueError(f"SSIM sigma must be positive, got {sigma}")
    offsets = torch.arange(window, dtype=torch.float64) - (window - 1) / 2
    taps = torch.exp(-0.5 * (offsets / sigma) ** 2)
    return (taps / taps.sum()).to(dtype=dtype, device=device)


def _windows_inside(mask: torch.Tensor, window: int) -> torch.Tensor:
    """``(N, 1, H - w + 1, W - w + 1)`` float: 1 where the window around that map pixel is all valid."""
    invalid = (~mask).unsqueeze(1).to(torch.float32)
    return (F.max_pool2d(invalid, window, stride=1) == 0).to(torch.float32)


def _ssim_map(x: torch.Tensor, y: torch.Tensor, taps: torch.Tensor, data_range: float) -> torch.Tensor:
    """The SSIM map ``(n, C, H - w + 1, W - w + 1)`` of two ``(n, C, H, W)`` batches.

    Each channel is first centred on its image mean (variances and covariances do not change; the
    local means get the offset back), which keeps float32 cancellation in ``E[x²] - E[x]²`` small on
    flat images. Four groups of moments are filtered: x, y, x² + y² and xy (the variances only appear
    summed, and filtering is linear). The inputs are NHWC images seen as NCHW, i.e. channels-last
    memory, which oneDNN's depthwise convolution handles several times faster than contiguous NCHW.
    """
    window = taps.numel()
    channels = x.shape[1]
    offset_x = x.mean(dim=(2, 3), keepdim=True)
    offset_y = y.mean(dim=(2, 3), keepdim=True)
    x = x - offset_x
    y = y - offset_y
    moments = torch.cat([x, y, torch.addcmul(x * x, y, y), x * y], dim=1)
    groups = moments.shape[1]
    moments = F.conv2d(moments, taps.view(1, 1, 1, window).expand(groups, 1, 1, window), groups=groups)
    moments = F.conv2d(moments, taps.view(1, 1, window, 1).expand(groups, 1, window, 1), groups=groups)
    centred_x, centred_y, e_sq, e_xy = moments.split(channels, dim=1)
    variances = e_sq.sub_(torch.addcmul(centred_x * centred_x, centred_y, centred_y))  # var_x + var_y
    covariance = e_xy.addcmul_(centred_x, centred_y, value=-1)
    mu_x = centred_x.add_(offset_x)
    mu_y = centred_y.add_(offset_y)
    c1 = (K1 * data_range) ** 2
    c2 = (K2 * data_range) ** 2
    # (2 mu_x mu_y + c1)(2 cov + c2) / ((mu_x² + mu_y² + c1)(var_x + var_y + c2)), in place.
    numerator = torch.mul(mu_x, mu_y).mul_(2).add_(c1).mul_(covariance.mul_(2).add_(c2))
    denominator = torch.addcmul(mu_x.square_(), mu_y, mu_y).add_(c1).mul_(variances.add_(c2))
    return numerator.div_(denominator)


def ssim_per_frame(
    pred: torch.Tensor,
    target: torch.Tensor,
    kernel: torch.Tensor,
    data_range: float = 1.0,
    mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """SSIM of each frame of two ``(N, H, W, 3)`` float tensors, as an ``(N,)`` float64 tensor.

    ``kernel`` is the 1-D window from :func:`gaussian_kernel` (built once by the caller and reused).
    ``mask`` (``(N, H, W)`` bool, True = valid) averages the SSIM map only over windows lying entirely
    on valid pixels (``nan`` if there are none); None averages the whole map. Arithmetic is in float32,
    or float64 for float64 input. No value checks: this is the tensor core behind :func:`ssim` and
    ``ImageMetrics``.

    Frames are filtered in sub-batches whose moments (about 25 MB per 960x540 frame) fit the budget
    of :func:`~pivot_testbed.metrics.batching.sub_batches`.
    """
    window = kernel.numel()
    if min(pred.shape[1], pred.shape[2]) < window:
        raise ValueError(f"SSIM needs images of at least {window}x{window} pixels, got {tuple(pred.shape[1:3])}")
    dtype = torch.promote_types(torch.promote_types(pred.dtype, target.dtype), torch.float32)
    taps = kernel.to(dtype=dtype, device=pred.device)
    n, h, w, c = pred.shape
    scores = torch.empty(n, dtype=torch.float64, device=pred.device)
    moment_bytes = 4 * c * h * w * taps.element_size()
    for part in sub_batches(n, moment_bytes, pred.device):
        x = pred[part].permute(0, 3, 1, 2).to(dtype)
        y = target[part].permute(0, 3, 1, 2).to(dtype)
        ssim_map = _ssim_map(x, y, taps, data_range)
        if mask is None:
            scores[part] = ssim_map.mean(dim=(1, 2, 3))
        else:
            inside = _windows_inside(mask[part], window).to(ssim_map.dtype)
            count = inside.sum(dim=(1, 2, 3)).double() * c
            scores[part] = ssim_map.mul_(inside).sum(dim=(1, 2, 3)).double() / count
    return scores


def ssim(
    pred: ImageArray,
    target: ImageArray,
    *,
    mask: MaskArray | None = None,
    window: int = 11,
    sigma: float = 1.5,
    data_range: float = 1.0,
) -> float:
    """SSIM of one ``(H, W, 3)`` float image against its target, values in ``[0, data_range]``.

    See the module docstring for the convention (matches skimage and torchmetrics). ``mask``
    (``(H, W)`` bool) keeps only windows entirely on valid pixels. Raises ``ValueError`` on a wrong
    shape, dtype or value range, or an image smaller than the window.
    """
    pred_t, target_t = check_single(pred, target, data_range)
    mask_t = None if mask is None else check_mask(mask, pred_t.shape).to(pred_t.device)
    kernel = gaussian_kernel(window, sigma, dtype=torch.float64, device=pred_t.device)  # cast to the input's
    with torch.inference_mode():
        value = ssim_per_frame(pred_t, target_t.to(pred_t.device), kernel, data_range, mask_t)
    return float(value[0])
