"""How BM3's calibrated-vs-optimized gap grows with the calibration error (issue 6).

On a processed synthetic scene (with true intrinsics), writes copies whose calibrated intrinsics are
``true + scale * (calibrated - true)``, every parameter of every trajectory (scale 0: the truth, 1: the
scene as captured), and runs BM3's OO-calibrated condition on each, plus OO-optimized once, with the
given methods. Prints, per method and scale, the mean PSNR / SSIM / LPIPS of the held-out frames, the PSNR
difference against optimized intrinsics over the paired frames with its 95% interval (Student t, the report's
`paired_delta`), and the largest pixel displacement the calibration error makes in the image (on the ellipse
through the edge midpoints, and halfway to it). The held-out share is the demo's (0.45: 32 paired frames on the
demo scene) unless `--holdout` says otherwise.

It separates two questions BM3 mixes: how far the calibration is off (the displacement), and how much of
that a method absorbs by fitting its scene to the wrong camera (the gap). The oracle absorbs nothing.

    .venv/bin/python benchmarks/bm3_sensitivity.py SCENE [--scales 0 1 3 10] [--method builtin --method oracle]
        [--method-option gsplat.iterations=300] [--holdout 0.45] [--out DIR] [--jobs 2]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from pivot_testbed.bench.plan import RunPlan, resolve
from pivot_testbed.bench.runner import claim_run_root, run_all
from pivot_testbed.bench.spec import parse_method_option, preset_spec
from pivot_testbed.bench.stats import paired_delta
from pivot_testbed.geometry.camera import project, unproject
from pivot_testbed.scene.enums import IntrinsicsSource
from pivot_testbed.scene.io import load_scene, save_scene
from pivot_testbed.scene.model import Intrinsics, Scene


def _scaled_error(calibrated: Intrinsics, true: Intrinsics, scale: float) -> Intrinsics:
    params = [t + scale * (c - t) for c, t in zip(calibrated.params, true.params, strict=True)]
    return calibrated.model_copy(update={"params": params})


def miscalibrated_scene(scene_dir: Path, folder: Path, scale: float) -> Path:
    """A copy of the scene at `folder` (its files hard-linked, scene.json rewritten) with the calibration error
    scaled. Hard links, not symlinks: a scene's files must lie inside its folder (symlinks out are refused)."""
    scene = load_scene(scene_dir)
    folder.mkdir(parents=True)
    for entry in scene_dir.iterdir():
        if entry.name == "scene.json":
            continue
        if entry.is_dir():
            shutil.copytree(entry, folder / entry.name, copy_function=os.link)
        else:
            os.link(entry, folder / entry.name)
    for trajectory in scene.trajectories:
        sources = trajectory.intrinsics
        sources[IntrinsicsSource.CALIBRATED] = _scaled_error(
            sources[IntrinsicsSource.CALIBRATED], sources[IntrinsicsSource.TRUE], scale
        )
    save_scene(scene.model_copy(update={"name": f"{scene.name}-cal-x{scale:g}"}), folder)
    return folder


def displacement_px(scene: Scene, trajectories: list[str]) -> tuple[float, float]:
    """Largest image distance (pixels) between where the true and the calibrated camera put the same ray,
    over pixels halfway to and on the ellipse through the image's edge midpoints (corners not sampled)."""
    worst = [0.0, 0.0]
    for trajectory in (t for t in scene.trajectories if t.name in trajectories):
        true = trajectory.intrinsics[IntrinsicsSource.TRUE]
        calibrated = trajectory.intrinsics[IntrinsicsSource.CALIBRATED]
        angle = np.linspace(0, 2 * np.pi, 72, endpoint=False)
        for i, fraction in enumerate((0.5, 1.0)):
            pixels = np.stack(
                [
                    true.width / 2 + fraction * true.width / 2 * np.cos(angle),
                    true.height / 2 + fraction * true.height / 2 * np.sin(angle),
                ],
                axis=1,
            )
            moved, _ = project(calibrated, unproject(true, pixels))
            worst[i] = max(worst[i], float(np.nanmax(np.linalg.norm(moved - pixels, axis=1))))
    return worst[0], worst[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scene", type=Path, help="a processed synthetic scene (true intrinsics)")
    parser.add_argument("--scales", type=float, nargs="+", default=[0.0, 1.0, 3.0, 10.0])
    parser.add_argument("--method", action="append", dest="methods", help="default: builtin and oracle")
    parser.add_argument("--out", type=Path, help="work folder (default: a temporary one)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--holdout", type=float, default=0.45, help="held-out share (default: the demo's)")
    parser.add_argument("--method-option", action="append", default=[], help="METHOD.KEY=VALUE, as bench run")
    args = parser.parse_args()
    methods = args.methods or ["builtin", "oracle"]

    out = args.out or Path(tempfile.mkdtemp(prefix="bm3-sensitivity-"))
    spec = preset_spec().only(["BM3"]).with_holdout(args.holdout)
    for text in args.method_option:
        spec = spec.with_method_options(parse_method_option(text))
    claim_run_root(out / "runs", spec)
    plans: list[RunPlan] = []
    scale_of: dict[str, float] = {}
    displacement: dict[str, tuple[float, float]] = {}
    for scale in args.scales:
        folder = out / "scenes" / f"x{scale:g}"
        if not folder.exists():
            miscalibrated_scene(args.scene, folder, scale)
        scene = load_scene(folder)
        runs = resolve(spec, scene, folder, methods).runs
        scale_of[scene.name] = scale
        displacement[scene.name] = displacement_px(scene, list(runs[0].train))
        wanted = {IntrinsicsSource.CALIBRATED} | ({IntrinsicsSource.OPTIMIZED} if not plans else set())
        plans.extend(run for run in runs if run.condition.intrinsics in wanted)
    outcomes = run_all(plans, out / "runs", jobs=args.jobs)

    rows, frames = [], {}
    for outcome in outcomes:
        table = pd.read_parquet(outcome.folder / "results.parquet")
        scale = scale_of[outcome.plan.scene_name]
        frames[(outcome.plan.method, scale, outcome.plan.condition.intrinsics.value)] = table.set_index("frame_id")
        rows.append({**outcome.plan.key, "scale": scale, **table[["psnr", "ssim", "lpips"]].mean().to_dict()})
    results = pd.DataFrame(rows).sort_values("scale")
    print(f"BM3 on {args.scene} (OO poses; held-out frames of {', '.join(plans[0].train)}); runs in {out}")
    for method, group in results.groupby("method"):
        base = group[group.intrinsics == IntrinsicsSource.OPTIMIZED.value].iloc[0]
        base_frames = frames[(method, base.scale, IntrinsicsSource.OPTIMIZED.value)]
        print(f"\n{method}: optimized intrinsics PSNR {base.psnr:.3f} SSIM {base.ssim:.4f} LPIPS {base.lpips:.4f}")
        print("  calibration error   shift at 0.5 / 1.0 to the edge   PSNR   vs optimized, 95% CI (n)   SSIM  LPIPS")
        for row in group[group.intrinsics == IntrinsicsSource.CALIBRATED.value].itertuples():
            inner, corner = displacement[row.scene]
            calibrated = frames[(method, row.scale, IntrinsicsSource.CALIBRATED.value)]
            shared = calibrated.index.intersection(base_frames.index)
            delta = paired_delta(calibrated.loc[shared, "psnr"] - base_frames.loc[shared, "psnr"])
            print(
                f"  x{row.scale:<17g} {inner:8.1f} px / {corner:5.1f} px   {row.psnr:7.3f}   "
                f"{delta.estimate:+6.3f} [{delta.low:+.3f}, {delta.high:+.3f}] ({delta.n})   "
                f"{row.ssim:.4f} {row.lpips:.4f}"
            )


if __name__ == "__main__":
    main()
