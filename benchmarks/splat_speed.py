"""Speed of the built-in method's disc z-buffer: the compiled kernel against the numpy version it replaced.

Both draw the same discs of the same cloud from the same cameras (`splat` of `bench/methods/builtin/splat.py` and,
as the baseline measured in the same run, the vectorized numpy form that materialized every (point,
pixel) fragment, kept here verbatim from the previous release). The script checks that both give the
same colour and weight images and prints CPU seconds per frame of each and their ratio, plus the whole
`render_splats` (projection, discs, hole filling, background map) per frame.

The cloud is a trained one (`work/` of a bench run: `RUN_DIR/work/points.npz`, rendered from the run's
evaluation cameras) or, without `--run`, a synthetic one: 800,000 points of a wavy terrain with boxes,
seen from an orbit at 640x360.

    .venv/bin/python benchmarks/splat_speed.py [--run demo_out/runs/BM1/capture/builtin/OO-optimized/seed-0]
        [--frames 8] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.bench.methods.builtin.cloud import load_cloud
from pivot_testbed.bench.methods.builtin.splat import SplatCloud, SplatOptions, local_spacing, render_splats, splat
from pivot_testbed.bench.methods.protocol import read_eval_cameras
from pivot_testbed.geometry.camera import project
from pivot_testbed.geometry.frames import invert_pose, look_at
from pivot_testbed.scene.model import Intrinsics

Camera = tuple[Intrinsics, NDArray[np.float64]]


def _disc_offsets(radius_px: int) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    d = np.arange(-radius_px, radius_px + 1)
    dy, dx = np.meshgrid(d, d, indexing="ij")
    reach = np.hypot(dx, dy) <= radius_px + 0.71
    return dx[reach].astype(np.int32), dy[reach].astype(np.int32)


def numpy_splat(
    cloud: SplatCloud, intrinsics: Intrinsics, world_from_cam: NDArray[np.float64], options: SplatOptions
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """The previous release's `splat`: every fragment as array rows, `np.minimum.at` and `np.bincount`."""
    cam_from_world = invert_pose(world_from_cam)
    points_cam = cloud.xyz @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    pixels, valid = project(intrinsics, points_cam)
    visible = np.flatnonzero(valid)
    z = points_cam[visible, 2]
    column, row = np.floor(pixels[visible, 0]), np.floor(pixels[visible, 1])
    width, height = intrinsics.width, intrinsics.height
    own_pixel = row.astype(np.int64) * width + column.astype(np.int64)
    nearest_own = np.full(width * height, np.inf)
    np.minimum.at(nearest_own, own_pixel, z)
    front = np.flatnonzero(z <= nearest_own[own_pixel] + options.depth_band * cloud.radius[visible])
    visible, z, column, row, pixels = visible[front], z[front], column[front], row[front], pixels[visible[front]]
    focal_px = 0.5 * (intrinsics.fx + intrinsics.fy)
    radius_px = np.clip(focal_px * cloud.radius[visible] / z, 0.5, options.max_radius_px)
    off_u = (pixels[:, 0] - column - 0.5).astype(np.float32)
    off_v = (pixels[:, 1] - row - 0.5).astype(np.float32)
    column_i, row_i = column.astype(np.int64), row.astype(np.int64)
    depth = z.astype(np.float32)
    parts = []
    bucket = np.ceil(radius_px).astype(np.int64)
    for r in np.unique(bucket):
        members = np.flatnonzero(bucket == r)
        dx, dy = _disc_offsets(int(r))
        ex = dx[None, :] - off_u[members, None]
        ey = dy[None, :] - off_v[members, None]
        d2 = ex * ex + ey * ey
        r2 = (radius_px[members] ** 2).astype(np.float32)
        covered = np.flatnonzero(d2 <= np.maximum(r2, 0.5)[:, None])
        which, offset = np.divmod(covered, len(dx))
        point = members[which]
        px = column_i[point] + dx[offset]
        py = row_i[point] + dy[offset]
        inside = np.flatnonzero((px >= 0) & (px < width) & (py >= 0) & (py < height))
        which, point, covered = which[inside], point[inside], covered[inside]
        sigma2 = np.maximum(0.25 * r2[which], 0.25)
        weight = np.exp(-0.5 * d2.ravel()[covered] / sigma2).astype(np.float32)
        parts.append((py[inside] * width + px[inside], depth[point], weight, visible[point]))
    pixel, frag_depth, frag_weight, frag_point = (np.concatenate(p) for p in zip(*parts, strict=True))
    n_pixels = width * height
    nearest = np.full(n_pixels, np.inf, dtype=np.float32)
    np.minimum.at(nearest, pixel, frag_depth)
    band = (options.depth_band * cloud.radius[frag_point]).astype(np.float32)
    shown = frag_depth <= nearest[pixel] + band
    pixel, weight = pixel[shown], frag_weight[shown]
    rgb = cloud.rgb[frag_point[shown]].astype(np.float32) / np.float32(255.0)
    total = np.bincount(pixel, weights=weight, minlength=n_pixels).astype(np.float64)
    colour = np.stack([np.bincount(pixel, weights=weight * rgb[:, c], minlength=n_pixels) for c in range(3)], axis=1)
    covered_px = total > 0
    colour[covered_px] /= total[covered_px, None]
    return colour.reshape(height, width, 3).astype(np.float32), total.reshape(height, width).astype(np.float32)


def synthetic_scene(frames: int, seed: int = 0) -> tuple[SplatCloud, list[Camera]]:
    """800,000 points of a wavy 100 m terrain with boxes, and an orbit of 640x360 cameras around it."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-50.0, 50.0, size=(800_000, 2))
    height = 2.0 * np.sin(xy[:, 0] / 7.0) * np.cos(xy[:, 1] / 9.0)
    for cx, cy, size, tall in rng.uniform([-40, -40, 3, 3], [40, 40, 10, 15], size=(25, 4)):
        inside = (np.abs(xy[:, 0] - cx) < size / 2) & (np.abs(xy[:, 1] - cy) < size / 2)
        height[inside] += tall
    xyz = np.column_stack([xy, height])
    rgb = rng.integers(0, 256, size=(len(xyz), 3), dtype=np.uint8)
    cloud = SplatCloud(xyz, rgb, local_spacing(xyz))
    camera = Intrinsics(model="PINHOLE", width=640, height=360, params=[440.0, 440.0, 320.0, 180.0], source="true")
    angles = np.linspace(0.0, 2.0 * np.pi, frames, endpoint=False)
    poses = [look_at(np.array([60 * np.cos(a), 60 * np.sin(a), 35.0]), np.zeros(3)) for a in angles]
    return cloud, [(camera, pose) for pose in poses]


def trained_scene(run: Path, frames: int) -> tuple[SplatCloud, list[Camera]]:
    trained = load_cloud(run / "work")
    cameras = read_eval_cameras(run / "export")[:frames]
    return SplatCloud(trained.xyz, trained.rgb, trained.radius), [(c.intrinsics, c.world_from_cam) for c in cameras]


def cpu_per_frame(draw: Callable[[Intrinsics, NDArray[np.float64]], object], cameras: list[Camera]) -> float:
    """Process CPU seconds per frame of `draw` over `cameras`."""
    start = time.process_time()
    for intrinsics, pose in cameras:
        draw(intrinsics, pose)
    return (time.process_time() - start) / len(cameras)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", type=Path, help="a bench run folder of the built-in method (export/ and work/)")
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3, help="best of this many interleaved runs")
    args = parser.parse_args()
    cloud, cameras = trained_scene(args.run, args.frames) if args.run else synthetic_scene(args.frames)
    options = SplatOptions()
    grey = np.full(3, 0.5, np.float32)
    splat(cloud, *cameras[0], options)  # compiles the kernel (or loads it from numba's cache)

    worst = 0.0
    for intrinsics, pose in cameras:
        new_colour, new_weight = splat(cloud, intrinsics, pose, options)
        old_colour, old_weight = numpy_splat(cloud, intrinsics, pose, options)
        worst = max(worst, float(np.abs(new_colour - old_colour).max()), float(np.abs(new_weight - old_weight).max()))
    runs: dict[str, list[float]] = {"compiled": [], "baseline": [], "whole": []}
    for _ in range(args.repeats):  # interleaved, so that all three see the same machine
        runs["compiled"].append(cpu_per_frame(lambda i, p: splat(cloud, i, p, options), cameras))
        runs["baseline"].append(cpu_per_frame(lambda i, p: numpy_splat(cloud, i, p, options), cameras))
        runs["whole"].append(cpu_per_frame(lambda i, p: render_splats(cloud, i, p, grey, options), cameras))
    compiled, baseline, whole = (min(runs[name]) for name in ("compiled", "baseline", "whole"))
    print(
        f"{len(cloud):,} points, {len(cameras)} frames of {cameras[0][0].width}x{cameras[0][0].height}; "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    print(f"discs, numpy fragments (baseline) {baseline:6.3f} CPU-s/frame (best of {args.repeats})")
    print(f"discs, compiled kernel            {compiled:6.3f} CPU-s/frame  ({baseline / compiled:.1f}x faster)")
    print(f"render_splats, whole frame        {whole:6.3f} CPU-s/frame")
    print(f"largest difference between the two (colour, weight): {worst:.1e}")


if __name__ == "__main__":
    main()
