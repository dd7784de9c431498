"""Per-frame PSNR, SSIM and LPIPS of rendered images against their targets, batched in chunks."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from typing import Any

import torch

from pivot_testbed.metrics.inputs import ImageArray, MaskArray, check_mask, check_pair
from pivot_testbed.metrics.lpips import MIN_IMAGE_SIZE, Lpips
from pivot_testbed.metrics.psnr import psnr_per_frame
from pivot_testbed.metrics.settings import MetricSettings
from pivot_testbed.metrics.ssim import gaussian_kernel, ssim_per_frame
from pivot_testbed.metrics.weights import load_weights


@dataclass(frozen=True)
class FrameMetrics:
    """The metrics of one rendered frame against its target."""

    psnr: float
    """Peak signal-to-noise ratio in dB (higher is better; ``inf`` for identical images)."""
    ssim: float
    """Structural similarity in [-1, 1] (1 = identical)."""
    lpips: float
    """LPIPS v0.1 distance, >= 0 (0 = identical; lower is better)."""

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


class ImageMetrics:
    """PSNR, SSIM and LPIPS per frame, computed the same way for every result.

    ``compute`` takes one image ``(H, W, 3)`` or a batch ``(N, H, W, 3)`` (numpy or torch, float, in
    ``[0, data_range]``) and moves it to the device as float32 ``chunk_size`` frames at a time, so
    memory stays bounded. Each chunk is one batch on an accelerator; on CPU the metrics split it
    further by the size of their temporaries (see :mod:`pivot_testbed.metrics.batching`). The Gaussian
    window is built once and the LPIPS network on first use; both are reused by every call.
    ``lpips_weights`` overrides where the weights come from (see
    :func:`pivot_testbed.metrics.weights.load_weights`).
    """

    def __init__(
        self,
        settings: MetricSettings | None = None,
        *,
        chunk_size: int = 8,
        lpips_weights: str | os.PathLike[str] | None = None,
    ) -> None:
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be at least 1, got {chunk_size}")
        self.settings = settings if settings is not None else MetricSettings()
        self.chunk_size = chunk_size
        self._weights_path = lpips_weights
        self._device = torch.device(self.settings.device)
        self._kernel = gaussian_kernel(self.settings.ssim_window, self.settings.ssim_sigma, device=self._device)
        self._lpips: Lpips | None = None

    @property
    def lpips_model(self) -> Lpips:
        """The LPIPS network, loaded on first use (raises ``LpipsWeightsError`` if no weights exist)."""
        if self._lpips is None:
            self._lpips = Lpips(load_weights(self.settings.lpips_net, self._weights_path)).to(self._device)
        return self._lpips

    def as_dict(self) -> dict[str, Any]:
        """The settings, implementation strings and the SHA-256 of the LPIPS weights file, for results."""
        return {**self.settings.as_dict(), "lpips_weights_sha256": self.lpips_model.weights_sha256}

    def compute(self, pred: ImageArray, target: ImageArray, mask: MaskArray | None = None) -> list[FrameMetrics]:
        """Metrics of each frame of ``pred`` against the same frame of ``target``, in order.

        ``mask`` (bool, ``(H, W)`` for all frames or ``(N, H, W)``; True = the method rendered that
        pixel) is for analysis: PSNR then averages over valid pixels and SSIM over windows entirely on
        valid pixels, while LPIPS always sees the whole image (its deep features have no pixel-exact
        support to mask). Without a mask every pixel counts. Raises ``ValueError`` on a wrong shape,
        dtype, value range, or an image too small for the SSIM window or the LPIPS backbone.
        """
        data_range = self.settings.data_range
        pred_t, target_t = check_pair(pred, target, data_range)
        min_size = max(self.settings.ssim_window, MIN_IMAGE_SIZE[self.settings.lpips_net])
        if min(pred_t.shape[1], pred_t.shape[2]) < min_size:
            raise ValueError(
                f"images must be at least {min_size}x{min_size} pixels for SSIM and "
                f"LPIPS-{self.settings.lpips_net}, got {tuple(pred_t.shape[1:3])}"
            )
        mask_t = None if mask is None else check_mask(mask, pred_t.shape)
        model = self.lpips_model
        frames: list[FrameMetrics] = []
        with torch.inference_mode():
            for start in range(0, pred_t.shape[0], self.chunk_size):
                chunk = slice(start, start + self.chunk_size)
                p = pred_t[chunk].to(device=self._device, dtype=torch.float32)
                t = target_t[chunk].to(device=self._device, dtype=torch.float32)
                m = None if mask_t is None else mask_t[chunk].to(self._device)
                psnr_values = psnr_per_frame(p, t, data_range, m)
                ssim_values = ssim_per_frame(p, t, self._kernel, data_range, m)
                # Permuting NHWC to NCHW gives the channels-last layout the LPIPS convolutions want.
                lpips_values = model(p.permute(0, 3, 1, 2), t.permute(0, 3, 1, 2), data_range)
                frames += [
                    FrameMetrics(psnr=a, ssim=b, lpips=c)
                    for a, b, c in zip(psnr_values.tolist(), ssim_values.tolist(), lpips_values.tolist(), strict=True)
                ]
        return frames
