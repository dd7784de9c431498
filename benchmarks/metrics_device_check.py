"""The metrics on an accelerator: correct there, and as fast as batching makes them (issue 6).

Runs on a bare GPU machine that has python3 with torch, numpy and Pillow (scikit-image for the SSIM check)
but neither this project's environment nor a package index: `benchmarks/device_metrics.sh` sets it up
from the folder `benchmarks/device_kit.sh` packs here. Checks, on ``--device``:

1. LPIPS (AlexNet) reproduces the published distances on the official example images (0.722, 0.138);
2. SSIM matches scikit-image's ``structural_similarity`` (Gaussian window 11, sigma 1.5) to 1e-4;
3. PSNR, SSIM and LPIPS agree with the CPU's on the throughput frames, to 1e-3 dB, 1e-4 and 1e-3: float32
   convolutions on another device sum in another order, and cuDNN may run them in TF32 (its default in
   torch, printed with the result; the metrics leave the user's setting alone);
4. batched and one-frame-at-a-time results agree on the device (to 1e-5).

Prints one line per check and exits 1 if any fails; the throughput itself is `metrics_throughput.py`.

    python3 benchmarks/metrics_device_check.py [--device cuda] [--lpips-images tests/data/lpips]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from metrics_throughput import make_frames
from pivot_testbed.metrics import FrameMetrics, ImageMetrics, MetricSettings

PUBLISHED_ALEX = (0.722, 0.138)
KEYS = ("psnr", "ssim", "lpips")


def _read(folder: Path, name: str) -> np.ndarray:
    with Image.open(folder / f"ex_{name}.png") as image:
        return np.asarray(image.convert("RGB"), dtype=np.float32) / 255.0


def _largest_difference(a: list[FrameMetrics], b: list[FrameMetrics]) -> dict[str, float]:
    return {key: max(abs(getattr(x, key) - getattr(y, key)) for x, y in zip(a, b, strict=True)) for key in KEYS}


def _report(name: str, ok: bool, detail: str) -> bool:
    print(f"{'PASS' if ok else 'FAIL'}  {name}: {detail}", flush=True)
    return ok


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cuda", help="torch device: cuda, cuda:1, cpu (a dry run) ...")
    default_images = Path(__file__).resolve().parents[1] / "tests" / "data" / "lpips"
    parser.add_argument("--lpips-images", type=Path, default=default_images, help="ex_ref/p0/p1.png")
    parser.add_argument("--frames", type=int, default=4)
    parser.add_argument("--height", type=int, default=540)
    parser.add_argument("--width", type=int, default=960)
    args = parser.parse_args()

    on_device = ImageMetrics(MetricSettings(device=args.device), chunk_size=args.frames)
    results = []

    ref, p0, p1 = (_read(args.lpips_images, name) for name in ("ref", "p0", "p1"))
    distances = tuple(round(f.lpips, 3) for f in on_device.compute(np.stack([p0, p1]), np.stack([ref, ref])))
    results.append(
        _report("LPIPS published distances", distances == PUBLISHED_ALEX, f"{distances} vs {PUBLISHED_ALEX}")
    )

    pred, target = make_frames(args.frames, args.height, args.width)
    device_frames = on_device.compute(pred, target)
    try:
        from skimage.metrics import structural_similarity
    except ImportError:
        print("SKIP  SSIM vs scikit-image: scikit-image is not installed", flush=True)
    else:
        expected = [
            structural_similarity(
                p, t, channel_axis=-1, data_range=1.0, gaussian_weights=True, sigma=1.5, use_sample_covariance=False
            )
            for p, t in zip(pred.astype(np.float64), target.astype(np.float64), strict=True)
        ]
        worst = max(abs(f.ssim - e) for f, e in zip(device_frames, expected, strict=True))
        results.append(_report("SSIM vs scikit-image", worst <= 1e-4, f"largest difference {worst:.1e}"))

    cpu_frames = ImageMetrics(MetricSettings(device="cpu"), chunk_size=args.frames).compute(pred, target)
    gap = _largest_difference(device_frames, cpu_frames)
    tolerance = {"psnr": 1e-3, "ssim": 1e-4, "lpips": 1e-3}
    detail = ", ".join(f"{key} {gap[key]:.1e}" for key in KEYS) + f" (cuDNN TF32 {torch.backends.cudnn.allow_tf32})"
    results.append(_report(f"{args.device} vs cpu", all(gap[k] <= tolerance[k] for k in KEYS), detail))

    loop = [on_device.compute(p, t)[0] for p, t in zip(pred, target, strict=True)]
    gap = _largest_difference(device_frames, loop)
    detail = ", ".join(f"{key} {gap[key]:.1e}" for key in KEYS)
    results.append(_report("batched vs one frame at a time", all(v <= 1e-5 for v in gap.values()), detail))
    sys.exit(0 if all(results) else 1)


if __name__ == "__main__":
    main()
