"""Speed of the synthetic renderer: seconds per frame at 320x180 and 640x360, and the demo projection.

Renders frames of an orbit and of low oblique views of `make_world(0)` (60 m), prints wall-clock and
CPU seconds per frame, and projects the demo (250 frames at 640x360) against its 2-minute target. The
renderer runs on one thread, so its CPU time is what an unloaded machine's wall clock would show; on a
shared machine (the load average is printed) the wall clock is longer, and the projection uses CPU time.

Baseline in the same run: the same rays cast by brute-force numpy ray/triangle tests (Möller-Trumbore
against every triangle, one thread, no acceleration structure; trimesh's own non-Embree intersector
needs `rtree`, which is not installed) on a random subset of one frame's rays, extrapolated to the
whole frame and added to the measured shading time. The script checks that both casts hit the same
triangles and prints the ratio.

    .venv/bin/python benchmarks/render_speed.py [--frames 12] [--baseline-rays 512]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

from pivot_testbed.geometry.camera import pixel_rays
from pivot_testbed.geometry.frames import look_at
from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.synth.render import RenderOptions, render
from pivot_testbed.synth.world import World, make_world

DEMO_FRAMES = 250
DEMO_TARGET_S = 120.0
FOCAL_PER_WIDTH = 0.69
"""Focal length over image width of the DJI Mini 4 Pro's 24 mm-equivalent lens (about 72 deg horizontal)."""


def intrinsics(width: int, height: int) -> Intrinsics:
    f = FOCAL_PER_WIDTH * width
    return Intrinsics(model="PINHOLE", width=width, height=height, params=[f, f, width / 2, height / 2], source="true")


def poses(count: int) -> list[np.ndarray]:
    """An orbit at 40 m radius and 40 m height looking at the centre, every other frame a low oblique view."""
    out = []
    for i in range(count):
        angle = 2.0 * np.pi * i / count
        if i % 2 == 0:
            eye, target = [40.0 * np.cos(angle), 40.0 * np.sin(angle), 40.0], [0.0, 0.0, 0.0]
        else:
            eye, target = [28.0 * np.cos(angle), 28.0 * np.sin(angle), 12.0], [0.0, 0.0, 4.0]
        out.append(look_at(np.array(eye), np.array(target)))
    return out


def time_frames(
    world: World, camera: Intrinsics, frames: list[np.ndarray], options: RenderOptions
) -> tuple[float, float]:
    """Mean wall-clock and CPU seconds per frame (after one warm-up frame)."""
    render(world, frames[0], camera, options)
    wall, cpu = time.perf_counter(), time.process_time()
    for pose in frames:
        render(world, pose, camera, options)
    return (time.perf_counter() - wall) / len(frames), (time.process_time() - cpu) / len(frames)


def brute_force_first_hits(triangles: np.ndarray, origin: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Index of the nearest triangle hit by each ray (-1 for none): Möller-Trumbore against all triangles."""
    v0, e1, e2 = triangles[:, 0], triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    s = origin - v0
    q = np.cross(s, e1)
    out = np.full(len(directions), -1)
    for i, d in enumerate(directions):
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            u = np.einsum("ij,ij->i", s, p) * inv
            v = (q @ d) * inv
            t = np.einsum("ij,ij->i", e2, q) * inv
        ok = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
        if ok.any():
            candidates = np.flatnonzero(ok)
            out[i] = candidates[np.argmin(t[candidates])]
    return out


def embree_first_hits(world: World, origin: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, float]:
    """First hits through a plain embreex scene, and the CPU seconds the cast itself took."""
    vertices = np.asarray(world.mesh.vertices)
    centre = vertices.mean(axis=0)
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(
        scene=scene, vertices=(vertices - centre).astype(np.float32), indices=world.mesh.faces.astype(np.int32)
    )
    origins = np.tile((origin - centre).astype(np.float32), (len(directions), 1))
    dirs = directions.astype(np.float32)
    scene.run(origins[:1], dirs[:1])
    start = time.process_time()
    hits = np.asarray(scene.run(origins, dirs))
    return hits, time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=12, help="frames timed per resolution")
    parser.add_argument("--baseline-rays", type=int, default=512, help="rays cast by the brute-force baseline")
    args = parser.parse_args()

    print(f"load average (1 min): {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    start = time.perf_counter()
    world = make_world(0)
    print(f"make_world(0): {time.perf_counter() - start:.2f} s, {len(world.mesh.faces)} triangles")
    frames = poses(args.frames)
    cpu_per_frame = {}
    for width, height in ((320, 180), (640, 360)):
        wall, cpu = time_frames(world, intrinsics(width, height), frames, RenderOptions())
        cpu_per_frame[width] = cpu
        print(f"{width}x{height}: {cpu:.3f} s/frame CPU, {wall:.3f} s/frame wall ({args.frames} frames)")
    wall, cpu = time_frames(world, intrinsics(640, 360), frames[:4], RenderOptions(supersampling=2))
    print(f"640x360 with 2x2 supersampling: {cpu:.3f} s/frame CPU, {wall:.3f} s/frame wall (4 frames)")
    wall, cpu = time_frames(world, intrinsics(640, 360), frames[:4], RenderOptions(shadows=False))
    print(f"640x360 without shadows: {cpu:.3f} s/frame CPU, {wall:.3f} s/frame wall (4 frames)")

    demo = DEMO_FRAMES * cpu_per_frame[640]
    verdict = "within" if demo <= DEMO_TARGET_S else "OVER"
    print(
        f"demo projection: {DEMO_FRAMES} frames at 640x360 = {demo:.0f} s on one core ({verdict} the "
        f"{DEMO_TARGET_S:.0f} s target; {demo / 2:.0f} s with one render process per core on 2 cores)"
    )

    camera = intrinsics(640, 360)
    pose = frames[0]
    directions = np.einsum("ij,kj->ik", pixel_rays(camera).reshape(-1, 3), pose[:3, :3])
    embree_hits, embree_s = embree_first_hits(world, pose[:3, 3], directions)
    sample = np.random.default_rng(0).choice(len(directions), size=args.baseline_rays, replace=False)
    triangles = np.asarray(world.mesh.triangles)
    start = time.process_time()
    brute_hits = brute_force_first_hits(triangles, pose[:3, 3], directions[sample])
    brute_s = (time.process_time() - start) * len(directions) / args.baseline_rays
    agreement = float(np.mean(brute_hits == embree_hits[sample]))
    shading_s = cpu_per_frame[640] - embree_s
    baseline = shading_s + brute_s
    print(
        f"640x360 ray cast alone (CPU): Embree {embree_s:.3f} s, brute-force numpy {brute_s:.1f} s "
        f"(extrapolated from {args.baseline_rays} rays; same triangle for {100 * agreement:.1f}% of them)"
    )
    print(
        f"naive baseline frame (brute-force cast + the same shading): {baseline:.1f} s/frame CPU; "
        f"renderer is {baseline / cpu_per_frame[640]:.0f}x faster"
    )


if __name__ == "__main__":
    main()
