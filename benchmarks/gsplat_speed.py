"""Speed of the gsplat method's CPU rasteriser: forward + backward iterations per second, memory, growth.

One training step's rasterisation (`rasterization` of `bench/methods/gsplat/rasterize_cpu.py` with SH
degree 3, then `backward` of an L1-like loss) of N Gaussians spread like a scene's: a 40 x 40 x 8 m box
seen obliquely from 45 m by a camera with the demo drone's lens (focal 0.69 x width), Gaussian sizes
log-normal around 2 px at 640x360 (1 px at 320x180, the demo's downscale-2 training size), opacities
sigmoid-normal. Each case runs in a subprocess of its own so that its peak resident memory (max RSS, which
includes the ~0.4 GB of torch and Numba themselves) is its own. Cases: N = 10k / 50k / 200k at 320x180
and 640x360 with the default compiled backend; as the baseline measured in the same run, the vectorized
PyTorch backend (`backend="torch"`, plain PyTorch ops with a hand-written backward) at 320x180 for 10k
and 50k. Both backends draw the same images (checked here on a small case). Times: the fastest iteration (the
least disturbed on a shared machine; the load average is printed), the median, and CPU seconds per
iteration. Growth: exponents of a power law fitted to the fastest seconds per iteration against N (at
each size) and against pixels (at each N).

Threads: the compiled loops run in one thread (see `_tiles_kernel.py`); the projection and SH are many
small torch ops, for which torch's own (OpenMP) threads cost more than they give on a 2-core machine that
anything else uses (50k at 320x180 under a load average of 10: 0.34 CPU-s per iteration with 1 torch
thread, 1.0-1.2 with 2), so the cases run with `torch.set_num_threads(1)` unless `--torch-threads` says
otherwise.

    .venv/bin/python benchmarks/gsplat_speed.py [--seconds 2] [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time
from dataclasses import dataclass

import numpy as np
import torch

from pivot_testbed.bench.methods.gsplat.rasterize_cpu import rasterization
from pivot_testbed.geometry.frames import look_at

FOCAL_PER_WIDTH = 0.69
SIZES = ((320, 180), (640, 360))
COUNTS = (10_000, 50_000, 200_000)
BASELINE_CASES = ((10_000, 320, 180), (50_000, 320, 180))


def scene(n: int, width: int, height: int, seed: int = 0) -> dict[str, torch.Tensor]:
    """N Gaussians in a 40 x 40 x 8 m box and one camera 45 m from its centre, 39 deg down (see the docstring)."""
    g = torch.Generator().manual_seed(seed)
    means = (torch.rand(n, 3, generator=g) - 0.5) * torch.tensor([40.0, 40.0, 8.0])
    size_m = 2.0 * 45.0 / (FOCAL_PER_WIDTH * 640)  # 2 px at 640 wide, 45 m away
    cam_from_world = np.linalg.inv(look_at(np.array([0.0, -35.0, 28.0]), np.zeros(3)))
    focal = FOCAL_PER_WIDTH * width
    return {
        "means": means,
        "quats": torch.randn(n, 4, generator=g),
        "scales": size_m * torch.exp(0.4 * torch.randn(n, 3, generator=g)),
        "opacities": torch.sigmoid(torch.randn(n, generator=g)),
        "colors": 0.2 * torch.randn(n, 16, 3, generator=g),
        "viewmats": torch.from_numpy(cam_from_world).float()[None],
        "Ks": torch.tensor([[focal, 0.0, width / 2], [0.0, focal, height / 2], [0.0, 0.0, 1.0]])[None],
    }


def step(inputs: dict[str, torch.Tensor], width: int, height: int, backend: str) -> tuple[torch.Tensor, int]:
    """One forward + backward; returns the image and the number of visible Gaussians."""
    for name in ("means", "quats", "scales", "opacities", "colors"):
        inputs[name].grad = None
    image, _, meta = rasterization(
        **inputs, width=width, height=height, sh_degree=3, backgrounds=torch.ones(1, 3), backend=backend
    )
    (image - 0.5).abs().mean().backward()
    return image.detach(), int((meta["radii"] > 0).all(dim=-1).sum())


@dataclass(frozen=True)
class Result:
    backend: str
    n: int
    width: int
    height: int
    seconds_per_iteration: float  # the fastest iteration: the least disturbed by other processes
    median_seconds_per_iteration: float
    cpu_seconds_per_iteration: float
    peak_rss_mib: float
    visible: int


def run_case(backend: str, n: int, width: int, height: int, seconds: float, torch_threads: int) -> Result:
    torch.set_num_threads(torch_threads)
    inputs = scene(n, width, height)
    for name in ("means", "quats", "scales", "opacities", "colors"):
        inputs[name].requires_grad_(True)
    _, visible = step(inputs, width, height, backend)  # warm-up: loads the compiled kernels
    walls: list[float] = []
    start_wall, start_cpu = time.perf_counter(), time.process_time()
    while len(walls) < 2 or time.perf_counter() - start_wall < seconds:
        before = time.perf_counter()
        step(inputs, width, height, backend)
        walls.append(time.perf_counter() - before)
    cpu = (time.process_time() - start_cpu) / len(walls)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return Result(backend, n, width, height, min(walls), float(np.median(walls)), cpu, peak, visible)


def in_subprocess(backend: str, n: int, width: int, height: int, seconds: float, torch_threads: int) -> Result:
    command = [sys.executable, __file__, "--case", json.dumps([backend, n, width, height, seconds, torch_threads])]
    output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    return Result(**json.loads(output.strip().splitlines()[-1]))


def growth_exponent(x: list[float], y: list[float]) -> float:
    """Slope of log y against log x (least squares): y ~ x^slope."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def check_backends_agree() -> float:
    """Largest difference between the two backends' images and mean-gradient on a small case."""
    inputs = scene(2_000, 160, 90)
    for name in ("means", "opacities", "colors"):
        inputs[name].requires_grad_(True)
    images, grads = [], []
    for backend in ("compiled", "torch"):
        image, _ = step(inputs, 160, 90, backend)
        images.append(image)
        grads.append(torch.cat([inputs[k].grad.reshape(-1) for k in ("means", "opacities", "colors")]))
    scale = float(grads[0].abs().max())
    return max(float((images[0] - images[1]).abs().max()), float((grads[0] - grads[1]).abs().max()) / scale)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=2.0, help="time each case for about this long")
    parser.add_argument("--quick", action="store_true", help="10k and 50k only, no baseline (a smoke run)")
    parser.add_argument(
        "--torch-threads", type=int, default=1, help="torch.set_num_threads for the projection and SH (see above)"
    )
    parser.add_argument("--case", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:
        print(json.dumps(run_case(*json.loads(args.case)).__dict__))
        return

    counts = COUNTS[:2] if args.quick else COUNTS
    start = time.perf_counter()
    threads = args.torch_threads
    results = {(n, w, h): in_subprocess("compiled", n, w, h, args.seconds, threads) for w, h in SIZES for n in counts}
    baseline = {} if args.quick else {c: in_subprocess("torch", *c, args.seconds, threads) for c in BASELINE_CASES}
    agreement = check_backends_agree()

    print(f"CPU rasteriser, forward + backward, SH degree 3; {os.cpu_count()} cores, torch threads {threads}; "
          f"load average {os.getloadavg()[0]:.1f} at the end; {time.perf_counter() - start:.0f} s in all")  # fmt: skip
    print()
    print("| Gaussians | image | visible | it/s | s/it best | s/it median | CPU-s/it | peak RSS MiB "
          "| torch backend s/it | ratio |")  # fmt: skip
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for (n, w, h), r in results.items():
        base = baseline.get((n, w, h))
        base_cells = "- | -"
        if base is not None:
            ratio = base.seconds_per_iteration / r.seconds_per_iteration
            base_cells = f"{base.seconds_per_iteration:.2f} | {ratio:.1f}x"
        print(
            f"| {n:,} | {w}x{h} | {r.visible:,} | {1 / r.seconds_per_iteration:.1f} | {r.seconds_per_iteration:.3f} "
            f"| {r.median_seconds_per_iteration:.3f} | {r.cpu_seconds_per_iteration:.3f} | {r.peak_rss_mib:.0f} "
            f"| {base_cells} |"
        )
    print()
    for w, h in SIZES:
        seconds = [results[(n, w, h)].seconds_per_iteration for n in counts]
        print(f"{w}x{h}: time ~ N^{growth_exponent(list(counts), seconds):.2f} (N = {', '.join(map(str, counts))})")
    for n in counts:
        seconds = [results[(n, w, h)].seconds_per_iteration for w, h in SIZES]
        pixels = [float(w * h) for w, h in SIZES]
        print(f"N = {n:,}: time ~ pixels^{growth_exponent(pixels, seconds):.2f} (320x180 -> 640x360)")
    print(f"compiled vs torch backend, largest difference (image; gradient / its largest): {agreement:.1e}")
    if not math.isfinite(agreement) or agreement > 1e-3:
        raise SystemExit("the two backends disagree")


if __name__ == "__main__":
    main()
