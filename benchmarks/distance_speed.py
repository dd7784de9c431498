"""Speed of the trajectory Chamfer matrices at the PIVOT v1 scale: 26 trajectories, 2,000 frames in all.

Times the full t / r / tr matrices (`chamfer_matrices`) against a plain double loop over the same
poses in the same run, checks the values are identical, and prints the ratio.
Target: under 1 s for all three matrices, at least 50x faster than the loop.

    .venv/bin/python benchmarks/distance_speed.py [--frames 2000] [--trajectories 26]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.spatial.transform import Rotation

from pivot_testbed.distance import ChamferParams, PoseSet, Variant, chamfer_matrices
from pivot_testbed.geometry.rotations import geodesic_angle_deg


def random_groups(n_trajectories: int, n_frames: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    sizes = np.full(n_trajectories, n_frames // n_trajectories)
    sizes[: n_frames % n_trajectories] += 1
    groups = []
    for size in sizes:
        poses = np.tile(np.eye(4), (size, 1, 1))
        poses[:, :3, :3] = Rotation.random(size, random_state=rng).as_matrix()
        poses[:, :3, 3] = rng.normal(scale=30.0, size=(size, 3)) + rng.normal(scale=50.0, size=3)
        groups.append(poses)
    return groups


def loop_matrices(groups: list[np.ndarray], params: ChamferParams) -> dict[Variant, np.ndarray]:
    """The definition, literally: for every pose of A, every pose of B, one distance at a time (k = 1)."""
    n = len(groups)
    out = {v: np.zeros((n, n)) for v in Variant}
    for i, group_a in enumerate(groups):
        for j, group_b in enumerate(groups):
            sums = dict.fromkeys(Variant, 0.0)
            for a in group_a:
                best = dict.fromkeys(Variant, math.inf)
                for b in group_b:
                    d_t = math.dist(a[:3, 3], b[:3, 3]) / params.scale_t_m
                    d_r = float(geodesic_angle_deg(a[:3, :3], b[:3, :3])) / params.scale_r_deg
                    d_tr = params.weight_t * d_t + params.weight_r * d_r
                    for v, d in ((Variant.T, d_t), (Variant.R, d_r), (Variant.TR, d_tr)):
                        best[v] = min(best[v], d)
                for v in Variant:
                    sums[v] += best[v]
            for v in Variant:
                out[v][i, j] = sums[v] / len(group_a)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2000)
    parser.add_argument("--trajectories", type=int, default=26)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    groups = random_groups(args.trajectories, args.frames, args.seed)
    params = ChamferParams(scale_t_m=120.0)
    sets = [PoseSet.from_poses(g) for g in groups]

    start = time.perf_counter()
    fast = chamfer_matrices(sets, params)
    fast_s = time.perf_counter() - start

    start = time.perf_counter()
    slow = loop_matrices(groups, params)
    loop_s = time.perf_counter() - start

    worst = max(float(np.abs(fast[v] - slow[v]).max()) for v in Variant)
    print(f"{args.trajectories} trajectories, {args.frames} frames, t/r/tr matrices (k=1)")
    print(f"vectorized: {fast_s:.3f} s   (target < 1 s: {'ok' if fast_s < 1.0 else 'MISSED'})")
    print(f"double loop: {loop_s:.1f} s")
    print(f"speed-up: {loop_s / fast_s:.0f}x   (target >= 50x: {'ok' if loop_s / fast_s >= 50 else 'MISSED'})")
    print(f"largest difference between the two: {worst:.1e}   (identical to float rounding: {worst < 1e-12})")


if __name__ == "__main__":
    main()
