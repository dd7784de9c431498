"""Image-quality metrics of renders against targets: PSNR, SSIM and LPIPS, per frame and batched.

Images are float RGB in [0, 1] (``MetricSettings.data_range``), shaped ``(H, W, 3)`` or
``(N, H, W, 3)``, numpy or torch. The conventions are those nerfstudio and gsplat report: PSNR over all
pixels, SSIM with an 11-tap Gaussian window (sigma 1.5) averaged over the valid (uncropped) map and the
channels, LPIPS v0.1 AlexNet with inputs mapped to [-1, 1]. ``MetricSettings.as_dict()`` records which.

Typical use::

    metrics = ImageMetrics(MetricSettings(lpips_net="alex"))
    rows = metrics.compute(renders, targets)  # list[FrameMetrics], one per frame
"""

from pivot_testbed.metrics.image_metrics import FrameMetrics, ImageMetrics
from pivot_testbed.metrics.inputs import ImageArray, MaskArray
from pivot_testbed.metrics.lpips import Lpips
from pivot_testbed.metrics.psnr import psnr, psnr_per_frame
from pivot_testbed.metrics.settings import MetricSettings
from pivot_testbed.metrics.ssim import gaussian_kernel, ssim, ssim_per_frame
from pivot_testbed.metrics.weights import LpipsNet, LpipsWeights, LpipsWeightsError, load_weights

__all__ = [
    "FrameMetrics",
    "ImageArray",
    "ImageMetrics",
    "Lpips",
    "LpipsNet",
    "LpipsWeights",
    "LpipsWeightsError",
    "MaskArray",
    "MetricSettings",
    "gaussian_kernel",
    "load_weights",
    "psnr",
    "psnr_per_frame",
    "ssim",
    "ssim_per_frame",
]
