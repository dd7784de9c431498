"""Throughput of PSNR + SSIM + LPIPS: batched ``ImageMetrics.compute`` vs one frame per call.

Both paths use the same public API on the same seeded, structured 960x540 frames: the batched path
passes all N frames to one ``compute`` call (which works through them in chunks), the loop calls
``compute`` once per ``(H, W, 3)`` frame. Both run in the same process, interleaved, after a warm-up of
each. Reported per path: the best wall-clock rate of ``--repeats`` runs, and the process CPU time per
frame (user + system, all threads), which other processes on the same cores disturb much less; the
share of the cores that other processes used meanwhile is printed too.

    .venv/bin/python benchmarks/metrics_throughput.py [--frames 16] [--chunk-size 8] [--net alex] [--device cpu]

On a CPU the two paths are close (the convolutions keep both cores busy even one frame at a time); on a
GPU, where a frame-sized call leaves most of the device idle, batching is what the rate depends on
(``benchmarks/gpu_check.sh`` runs this script with ``--device cuda``). Each result's ``tolist()`` waits
for the device, so the GPU timings are of finished work.
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from collections.abc import Callable
from pathlib import Path
from statistics import median

import numpy as np
import torch

from pivot_testbed.metrics import FrameMetrics, ImageMetrics, MetricSettings

Run = Callable[[], list[FrameMetrics]]


def make_frames(n: int, height: int, width: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` float32 (H, W, 3) targets in [0, 1] (gradients, waves, discs) and noisy, shifted renders."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width].astype(np.float32) / np.float32(max(height, width))
    targets = np.empty((n, height, width, 3), dtype=np.float32)
    for i in range(n):
        freq = rng.uniform(4, 40, size=3).astype(np.float32)
        phase = rng.uniform(0, 2 * np.pi, size=3).astype(np.float32)
        for c in range(3):
            targets[i, ..., c] = 0.5 + 0.25 * np.sin(freq[c] * x + phase[c]) * np.cos(freq[c] * y) + 0.2 * (x - y)
        for cx, cy, r in rng.uniform(0, 1, size=(12, 3)):
            disc = (x - cx) ** 2 + (y - cy * height / width) ** 2 < (0.08 * r) ** 2
            targets[i][disc] = rng.uniform(0, 1, size=3)
    np.clip(targets, 0, 1, out=targets)
    renders = np.roll(targets, shift=2, axis=2) + rng.normal(0, 0.03, targets.shape).astype(np.float32)
    return np.clip(renders, 0, 1, out=renders), targets


def _own_cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _machine_busy_seconds() -> float:
    """CPU seconds all processes on the machine have been busy (Linux ``/proc/stat``; 0 elsewhere)."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    except OSError:
        return 0.0
    return (sum(fields) - fields[3] - fields[4]) / os.sysconf("SC_CLK_TCK")  # minus idle and iowait


def _timed(repeats: int, runs: list[Run]) -> list[list[tuple[float, float]]]:
    """(wall seconds, own CPU seconds) of each run, ``repeats`` times, interleaved so that all runs see
    the same machine load."""
    times: list[list[tuple[float, float]]] = [[] for _ in runs]
    for _ in range(repeats):
        for run, record in zip(runs, times, strict=True):
            cpu, start = _own_cpu_seconds(), time.perf_counter()
            run()
            record.append((time.perf_counter() - start, _own_cpu_seconds() - cpu))
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=16)
    parser.add_argument("--height", type=int, default=540)
    parser.add_argument("--width", type=int, default=960)
    parser.add_argument("--chunk-size", type=int, default=8)
    parser.add_argument("--net", choices=["alex", "vgg"], default="alex")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--device", default="cpu", help="torch device: cpu, cuda, cuda:1, ...")
    args = parser.parse_args()

    pred, target = make_frames(args.frames, args.height, args.width)
    metrics = ImageMetrics(MetricSettings(lpips_net=args.net, device=args.device), chunk_size=args.chunk_size)

    def batched() -> list[FrameMetrics]:
        return metrics.compute(pred, target)

    def loop() -> list[FrameMetrics]:
        return [metrics.compute(p, t)[0] for p, t in zip(pred, target, strict=True)]

    warm = (batched(), loop())  # first calls build the network and oneDNN kernels for both batch sizes
    keys = ("psnr", "ssim", "lpips")
    worst = max(abs(getattr(a, key) - getattr(b, key)) for a, b in zip(*warm, strict=True) for key in keys)

    busy, own, start = _machine_busy_seconds(), _own_cpu_seconds(), time.perf_counter()
    timings = _timed(args.repeats, [batched, loop])
    elapsed = time.perf_counter() - start
    others = max(0.0, (_machine_busy_seconds() - busy) - (_own_cpu_seconds() - own)) / elapsed

    threads = torch.get_num_threads()
    print(
        f"{args.frames} frames {args.width}x{args.height}, PSNR+SSIM+LPIPS-{args.net}, torch {torch.__version__}, "
        f"{args.device} ({threads} CPU threads); other processes kept {others:.2f} of {os.cpu_count()} cores "
        "busy meanwhile"
    )
    rates = []
    for name, times in zip((f"batched (chunks of {args.chunk_size})", "frame-at-a-time loop"), timings, strict=True):
        walls = [wall for wall, _ in times]
        cpu_ms = 1000 * min(cpu for _, cpu in times) / args.frames
        rates.append(args.frames / min(walls))
        print(
            f"{name:27s} {rates[-1]:6.2f} frames/s (best of {len(walls)}; median {median(walls):.2f} s), "
            f"{cpu_ms:4.0f} CPU-ms/frame = {1000 * threads / cpu_ms:5.2f} frames/s on {threads} idle cores"
        )
    print(f"batched / loop: {rates[0] / rates[1]:.2f}x; largest batched-vs-loop difference {worst:.1e}")
    print("means:", ", ".join(f"{key} {np.mean([getattr(f, key) for f in warm[0]]):.4f}" for key in keys))


if __name__ == "__main__":
    main()
