"""The gsplat method's GPU check (issue 18), driven by benchmarks/device_gsplat.sh; also makes its data here.

    python benchmarks/gsplat_device_check.py make-export OUT     # here: the tiny scene's BM2 OO export
    python benchmarks/gsplat_device_check.py check --export DIR  # there: kernels, CPU vs CUDA, training

`check` does, in order, and prints one line per result:
1. gsplat's CUDA kernels: loads or compiles them (the first use builds them with nvcc and ninja, minutes);
   without a toolkit, or when the build fails, it says so and exits with status 3.
2. The CPU rasteriser against gsplat's CUDA one on the same Gaussians (seeded, a scene-like spread, SH
   degree 2, one 160 x 90 camera): largest and mean differences of the images and alphas, and of the
   gradients of a fixed random loss with respect to means, quats, scales, opacities and SH coefficients
   (relative to the largest CUDA gradient), against tolerances; a failing comparison exits with status 4.
3. One BM2 condition (OO, optimized intrinsics) of the tiny scene trained on CUDA with the method's code
   (`GsplatMethod`, device cuda), its evaluation cameras rendered and scored (PSNR per role), and the
   training's iterations per second; then the same settings for a few iterations on CPU, for the ratio.

The package runs from src/ with the kit's wheels (gsplat, pycolmap, pydantic, pymap3d, trimesh). embreex,
the oracle's ray tracer (a 15 MB wheel the 64 MiB carry has no room for), is imported by the method
registry but never called here: where it is missing, an empty placeholder module stands in for it.

With `--device cpu` (a dry run on a machine without a GPU) step 1 is skipped, step 2 compares the CPU
rasteriser with itself (a check of the script, not of the kernels), and step 3 trains on CPU.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
import types
from pathlib import Path
from typing import Any

import numpy as np
import torch

IMAGE_TOLERANCE = 2e-3
"""Largest absolute difference allowed between the CPU and CUDA images (colours in [0, 1]): float32 sums in
another order, and exp / division implemented differently."""
GRADIENT_TOLERANCE = 2e-2
"""Largest difference allowed between the CPU and CUDA gradients, relative to the largest CUDA gradient."""


def _placeholder_embreex() -> None:
    """Empty `embreex` modules, so `pivot_testbed.synth.render` (imported by the registry) imports."""
    if importlib.util.find_spec("embreex") is not None:
        return
    for name in ("embreex", "embreex.rtcore_scene", "embreex.mesh_construction"):
        sys.modules[name] = types.ModuleType(name)
    sys.modules["embreex"].rtcore_scene = sys.modules["embreex.rtcore_scene"]  # type: ignore[attr-defined]
    sys.modules["embreex.mesh_construction"].TriangleMesh = None  # type: ignore[attr-defined]
    print("embreex missing: a placeholder stands in (the oracle's ray tracer; this check never calls it)")


def make_export(out: Path) -> None:
    """The tiny synthetic scene (seed 0) captured, processed and exported as BM2 OO, COLMAP format, into `out`."""
    import tempfile

    from pivot_testbed.export import ExportCondition, ExportFormat, ExportOptions, Holdout, Roles, export_scene
    from pivot_testbed.process.pipeline import process_capture
    from pivot_testbed.scene.io import save_scene
    from pivot_testbed.synth.capture import write_capture
    from pivot_testbed.synth.presets import SynthConfig, get_preset
    from pivot_testbed.synth.truth_in_scene import attach_ground_truth

    with tempfile.TemporaryDirectory() as scratch:
        capture = write_capture(SynthConfig(get_preset("tiny"), seed=0), Path(scratch) / "capture")
        report = process_capture(capture.out_dir, Path(scratch) / "scene")
        assert report.scene is not None, "processing the tiny capture failed"
        from pivot_testbed.synth.ground_truth import read_ground_truth

        save_scene(attach_ground_truth(report.scene, read_ground_truth(capture.out_dir)), Path(scratch) / "scene")
        options = ExportOptions(
            format=ExportFormat.COLMAP,
            condition=ExportCondition.parse("OO", "optimized"),
            roles=Roles(train=("orbit_inward_high", "orbit_inward_mid"), holdout=Holdout(fraction=0.15), seed=0),
        )
        export_scene(Path(scratch) / "scene", out, options)
    print(f"wrote {out}")


def _gaussians(n: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
    """N Gaussians in a 4 x 4 x 1 box, 1 to 6 units in front of the camera, sizes around 2-3 px."""
    means = torch.rand(n, 3, generator=generator) * torch.tensor([4.0, 2.4, 1.0]) - torch.tensor([2.0, 1.2, -2.0])
    return {
        "means": means,
        "quats": torch.randn(n, 4, generator=generator),
        "scales": torch.exp(torch.randn(n, 3, generator=generator) * 0.4 - 3.5),
        "opacities": torch.sigmoid(torch.randn(n, generator=generator)),
        "colors": torch.randn(n, 9, 3, generator=generator) * 0.3,
    }


def _render(params: dict[str, torch.Tensor], device: torch.device, weights: torch.Tensor) -> dict[str, torch.Tensor]:
    from pivot_testbed.bench.methods.gsplat.rasterize import rasterize

    leaves = {k: v.to(device).requires_grad_(True) for k, v in params.items()}
    viewmat = torch.eye(4, device=device).unsqueeze(0)
    K = torch.tensor([[120.0, 0.0, 80.0], [0.0, 120.0, 45.0], [0.0, 0.0, 1.0]], device=device).unsqueeze(0)
    colours, alphas, _ = rasterize(
        leaves["means"],
        leaves["quats"],
        leaves["scales"],
        leaves["opacities"],
        leaves["colors"],
        viewmat,
        K,
        160,
        90,
        sh_degree=2,
    )
    ((colours * weights.to(device)).sum() + alphas.sum()).backward()
    out = {"image": colours.detach().cpu(), "alpha": alphas.detach().cpu()}
    out.update({f"grad_{k}": v.grad.detach().cpu() for k, v in leaves.items() if v.grad is not None})
    return out


def compare_rasterisers(device: torch.device) -> bool:
    generator = torch.Generator().manual_seed(0)
    params = _gaussians(3000, generator)
    weights = torch.rand(1, 90, 160, 3, generator=generator)
    cpu = _render(params, torch.device("cpu"), weights)
    other = _render(params, device, weights)
    ok = True
    for key in cpu:
        difference = (cpu[key] - other[key]).abs()
        if key.startswith("grad_"):
            scale = float(other[key].abs().max()) or 1.0
            largest, tolerance = float(difference.max()) / scale, GRADIENT_TOLERANCE
            label = "relative"
        else:
            largest, tolerance, label = float(difference.max()), IMAGE_TOLERANCE, "absolute"
        passed = largest <= tolerance
        ok &= passed
        print(
            f"cpu vs {device.type} {key:16s} max {label} difference {largest:.2e} "
            f"(mean abs {float(difference.mean()):.2e}) {'ok' if passed else 'FAIL'} (tolerance {tolerance:g})"
        )
    return ok


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)) / 255.0**2
    return float(10 * np.log10(1.0 / max(mse, 1e-12)))


def train_condition(export: Path, work: Path, options: dict[str, Any]) -> dict[str, Any]:
    from PIL import Image

    from pivot_testbed.bench.methods.gsplat.method import TRAIN_SUMMARY, GsplatMethod
    from pivot_testbed.bench.methods.protocol import read_eval_cameras

    method = GsplatMethod.from_options(**options)
    start = time.perf_counter()
    method.train(export, work, seed=0)
    train_s = time.perf_counter() - start
    cameras = read_eval_cameras(export)
    start = time.perf_counter()
    method.render(export, work, cameras, work / "renders")
    render_s = time.perf_counter() - start
    scores: dict[str, list[float]] = {}
    for camera in cameras:
        with Image.open(work / "renders" / f"{camera.id}.png") as rendered, Image.open(export / camera.image) as truth:
            score = _psnr(np.asarray(rendered.convert("RGB")), np.asarray(truth.convert("RGB")))
        scores.setdefault(camera.role, []).append(score)
    summary = json.loads((work / TRAIN_SUMMARY).read_text())
    return {
        "train_s": train_s,
        "render_s": render_s,
        "render_frames": len(cameras),
        "iterations_per_s": summary["iterations_per_s"],
        "gaussians": summary["gaussians"],
        "psnr": {role: float(np.mean(values)) for role, values in scores.items()},
    }


def check(export: Path, work: Path, device: torch.device, iterations: int, cpu_iterations: int) -> int:
    print(f"torch {torch.__version__}, cuda {torch.version.cuda}, available {torch.cuda.is_available()}")
    if device.type == "cuda":
        from pivot_testbed.bench.methods.gsplat.rasterize import GsplatUnavailableError, cuda_rasterization

        start = time.perf_counter()
        try:
            cuda_rasterization()
        except GsplatUnavailableError as error:
            print(f"gsplat CUDA kernels: UNAVAILABLE: {error}")
            return 3
        print(f"gsplat CUDA kernels: loaded in {time.perf_counter() - start:.1f} s (a first build included)")
    if not compare_rasterisers(device):
        print("CPU and CUDA rasterisers DISAGREE (above)")
        return 4
    options = {"device": device.type, "iterations": iterations, "downscale": 1, "max_gaussians": 200_000}
    result = train_condition(export, work / device.type, options)
    print(f"BM2 OO tiny on {device.type}: {json.dumps(result)}")
    if device.type == "cuda" and cpu_iterations > 0:
        baseline = train_condition(export, work / "cpu", {**options, "device": "cpu", "iterations": cpu_iterations})
        ratio = result["iterations_per_s"] / baseline["iterations_per_s"]
        print(f"same settings on cpu ({cpu_iterations} iterations): {json.dumps(baseline)}; cuda/cpu it/s {ratio:.1f}x")
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    make = commands.add_parser("make-export")
    make.add_argument("out", type=Path)
    run = commands.add_parser("check")
    run.add_argument("--export", type=Path, required=True)
    run.add_argument("--work", type=Path, default=Path("/tmp/gsplat-device-check"))
    run.add_argument("--device", default="cuda", choices=["cuda", "cpu"])
    run.add_argument("--iterations", type=int, default=3000)
    run.add_argument("--cpu-iterations", type=int, default=30)
    arguments = parser.parse_args()
    _placeholder_embreex()
    if arguments.command == "make-export":
        make_export(arguments.out)
        return 0
    return check(
        arguments.export, arguments.work, torch.device(arguments.device), arguments.iterations, arguments.cpu_iterations
    )


if __name__ == "__main__":
    sys.exit(main())
