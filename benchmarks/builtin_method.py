"""Speed and scores of the built-in method on a processed scene, under a few export conditions.

For each condition the scene is exported in COLMAP format (the built-in method's input, BM1-style default
roles: inward orbits and low traversals train, the rest evaluate unseen), trained and rendered. Printed
per condition: training images and their size, the time of each training step (SIFT, matching,
triangulation, plane-sweep stereo), the points, render seconds per frame, and the mean PSNR of seen and
unseen frames. The machine's load average is printed too: on a shared machine wall-clock times are longer.

    pivot synth /tmp/raw --preset demo && pivot process /tmp/raw /tmp/scene
    .venv/bin/python benchmarks/builtin_method.py /tmp/scene [--conditions TT/true,OO/optimized,MM/calibrated]
        [--max-frames 40] [--out /tmp/bench-builtin]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

from pivot_testbed.bench.methods import BuiltinMethod, read_eval_cameras
from pivot_testbed.export import ExportCondition, ExportFormat, ExportOptions, Roles, export_scene
from pivot_testbed.metrics import psnr


def _image(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"), dtype=np.float32) / 255.0


def run_condition(scene: Path, out: Path, code: str, max_frames: int | None) -> dict[str, object]:
    poses, intrinsics = code.split("/")
    options = ExportOptions(
        format=ExportFormat.COLMAP,
        condition=ExportCondition.parse(poses, intrinsics),
        roles=Roles(max_frames=max_frames),
    )
    folder = out / code.replace("/", "_")
    shutil.rmtree(folder, ignore_errors=True)
    export = export_scene(scene, folder / "export", options).out
    method = BuiltinMethod()
    start = time.perf_counter()
    method.train(export, folder / "work", seed=0)
    train_s = time.perf_counter() - start
    cameras = read_eval_cameras(export)
    start = time.perf_counter()
    method.render(export, folder / "work", cameras, folder / "renders")
    render_s = (time.perf_counter() - start) / max(len(cameras), 1)
    scores: dict[str, list[float]] = {"seen": [], "unseen": []}
    by_trajectory: dict[str, list[float]] = {}
    for camera in cameras:
        rendered = _image(folder / "renders" / f"{camera.id}.png")
        value = psnr(rendered, _image(export / camera.image))
        scores[camera.role].append(value)
        by_trajectory.setdefault(f"{camera.trajectory} ({camera.role})", []).append(value)
    summary = json.loads((folder / "work" / "train.json").read_text())
    sparse = summary["sparse"]
    return {
        "condition": code,
        "train_images": summary["training_images"],
        "eval_frames": {role: len(values) for role, values in scores.items()},
        "train_s": round(train_s, 1),
        "features_s": round(sparse["features_s"], 1),
        "matching_s": round(sparse["matching_s"], 1),
        "matching": sparse["matching"],
        "triangulation_s": round(sparse["triangulation_s"], 2),
        "dense_s": round(summary["dense"]["seconds"], 1),
        "sparse_points": sparse["points"],
        "dense_points": summary["dense"]["points"],
        "render_s_per_frame": round(render_s, 2),
        "psnr_seen": round(float(np.mean(scores["seen"])), 2) if scores["seen"] else None,
        "psnr_unseen": round(float(np.mean(scores["unseen"])), 2) if scores["unseen"] else None,
        "psnr_by_trajectory": {name: round(float(np.mean(values)), 2) for name, values in by_trajectory.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scene", type=Path, help="processed scene folder (or its scene.json)")
    parser.add_argument("--conditions", default="OO/optimized,MM/calibrated", help="comma-separated POSES/INTRINSICS")
    parser.add_argument("--max-frames", type=int, default=None, help="at most this many frames per trajectory")
    parser.add_argument("--out", type=Path, default=None, help="work folder (default: a temporary one, removed)")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-builtin-"))
    try:
        for code in args.conditions.split(","):
            result = run_condition(args.scene, out, code.strip(), args.max_frames)
            print(json.dumps(result), f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)", flush=True)
    finally:
        if args.out is None:
            shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
