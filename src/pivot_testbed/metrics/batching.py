"""How many frames one metric call processes at once.

On CPU, batching helps only up to a point. LPIPS convolutions keep the cores busier with a few frames
per call than with one (at 960x540 on 2 cores, 2 frames per call took about 20% less CPU time per frame
than 1), and small images gain more, as per-call overhead is shared. But glibc's malloc serves blocks
above its dynamic mmap threshold (at most 32 MiB on 64-bit Linux) with fresh ``mmap`` calls, which the
kernel page-faults and zeroes again on every call, while smaller blocks are reused: whole batches of 8
frames at 960x540 faulted in about 200 MB per frame and spent 50-90 ms of system time per frame on it,
more than batching saved. SSIM and PSNR are memory-bound and gain nothing from large batches.

So on CPU each call takes as many frames as keep its largest temporary within
:data:`CPU_TEMPORARY_BUDGET`; on accelerators (caching allocators, launch overhead) a batch goes whole.
"""

from __future__ import annotations

from typing import Final

import torch

CPU_TEMPORARY_BUDGET: Final = 32 * 2**20
"""Bytes a metric's largest temporary may take on CPU: glibc's maximum dynamic mmap threshold."""


def sub_batches(n: int, bytes_per_frame: int, device: torch.device) -> list[slice]:
    """Consecutive slices covering ``range(n)``, each as long as the budget allows (at least 1 frame).

    ``bytes_per_frame`` is the size of the call's largest temporary for one frame. Off the CPU the
    whole range is one slice.
    """
    step = max(1, CPU_TEMPORARY_BUDGET // max(1, bytes_per_frame)) if device.type == "cpu" else max(1, n)
    return [slice(start, min(start + step, n)) for start in range(0, n, step)]
