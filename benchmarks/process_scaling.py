"""How `pivot process` grows with the scene: 250 to 2,000 frames of the same world (issue 22).

For each size N, the capture `benchmarks/scaling_captures.py` writes (the `full` preset's world and flights,
N frames, 640 pixels wide) is processed with the default matching plan and the settings `pivot demo` uses
for 640-pixel images (1500 SIFT features, global bundle adjustments after 1.7x growth), each run in its own
process (so that its peak memory is its own), and measured: wall and CPU seconds per step (the process
stage's own timings), peak resident memory, the share of frames registered, the optimized poses against
the truth (medians, no alignment: `pivot info --ground-truth`'s numbers) beside the noise floor (the TRUE
poses placed by the pipeline's estimator from the same measurements), and the matching plan's pairs per
frame (rows of COLMAP's database: pairs matched, and pairs verified with inliers).

`--mapper NAME` (repeatable) also maps every size with another variant on a copy of the incremental run's
database (the same features and matches: those steps' times are the incremental run's), then places its
models with the same geo-registration (`process.sfm_stage.place_models`): `global`, COLMAP's global mapper
(`sfm.mapping.map_global`); `hierarchical`, COLMAP's hierarchical mapper (`sfm.mapping.map_hierarchical`:
clusters of at most 500 images, each mapped incrementally with the priors, merged);
`incremental-colmap-schedule`, the incremental mapper without the large-scene schedule
(`sfm.mapping.LARGE_SCENE_SCHEDULE`: COLMAP's global bundle adjustment settings at every size), the "before"
of that schedule. `hierarchical-2-workers` is processed end to end from the capture instead (`pivot process
--mapper hierarchical --mapper-threads 2 --no-retry-registration`: every step its own, the wall time of a
2-core machine).

The table (`scaling.md`) gives each step's fitted growth exponent (the slope of log time against log N over
all sizes) and the total CPU time's exponent from the second size on (the issue's target: at most 1.3 from
500 to 2,000 frames); `scaling.png` plots CPU seconds per step and pairs per frame against N, log-log.
The timings are taken on a machine shared with other jobs: compare sizes and mappers by CPU seconds.

    .venv/bin/python benchmarks/process_scaling.py WORK 250 500 1000 2000 [--mapper global] \
        [--mapper incremental-colmap-schedule] [--mapper hierarchical-2-workers] [--report]
    # results resume: a size and variant already measured (WORK/results/<N>-<variant>.json) is not run
    # again; --report only tabulates what is there
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import sqlite3
import subprocess
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from pivot_testbed.demo import DEMO_FEATURES, DEMO_GLOBAL_BA_RATIO
from pivot_testbed.fsutil import atomic_write_text
from pivot_testbed.geometry.errors import pose_errors
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.pipeline import process_capture
from pivot_testbed.process.sfm_stage import georegister_poses, place_models
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.io import load_scene
from pivot_testbed.scene.model import Scene
from pivot_testbed.sfm.georegister import GeoRegistrationOptions
from pivot_testbed.sfm.mapping import Mapper, MappingOptions, run_mapper
from pivot_testbed.sfm.matching import MatchingOptions
from pivot_testbed.synth.capture import plan_capture
from pivot_testbed.synth.ground_truth import read_ground_truth
from pivot_testbed.synth.presets import SynthConfig
from pivot_testbed.synth.truth_in_scene import true_poses_in_scene

sys.path.insert(0, str(Path(__file__).parent))
from scaling_captures import ensure_capture, scaled_preset

STEPS = ("sfm.features", "sfm.matching", "sfm.mapping", "sfm.georegistration")
"""The process stage's COLMAP steps (its own timing keys)."""


def scaling_config(mapper: Mapper = Mapper.INCREMENTAL, **mapping: Any) -> ProcessConfig:
    """The default plan with `pivot demo`'s settings for 640-pixel images (`mapping`: other mapper settings)."""
    return ProcessConfig(
        max_num_features=DEMO_FEATURES,
        mapping=MappingOptions(**{"global_ba_ratio": DEMO_GLOBAL_BA_RATIO, **mapping}),
        mapper=mapper,
    )


@dataclass(frozen=True)
class Variant:
    config: ProcessConfig
    end_to_end: bool = False
    """Processed from the capture in a scene of its own (every step timed); otherwise its mapper maps a copy of
    the incremental run's database."""


INCREMENTAL = "incremental"
"""The reference variant, processed from the capture; the others (but the end-to-end ones) map a copy of its
database."""
HIERARCHICAL_TWO_WORKERS = "hierarchical-2-workers"
"""The hierarchical mapper with two clusters mapped at once (a thread each), processed end to end without the
per-trajectory retry (`pivot process --mapper hierarchical --mapper-threads 2 --no-retry-registration`): the
wall time of a 2-core machine. The retry is off because at this size it is a second SfM from the features on
(1,963 frames: one panorama station at 75% started one, which would have doubled the run); the registration
check still reports such a trajectory (`stats.registration_health`)."""
VARIANTS: dict[str, Variant] = {
    INCREMENTAL: Variant(scaling_config(), end_to_end=True),
    "incremental-colmap-schedule": Variant(scaling_config(large_scene_images=None)),
    "global": Variant(scaling_config(Mapper.GLOBAL)),
    "hierarchical": Variant(scaling_config(Mapper.HIERARCHICAL)),
    HIERARCHICAL_TWO_WORKERS: Variant(
        replace(scaling_config(Mapper.HIERARCHICAL, num_threads=2), retry_registration=False), end_to_end=True
    ),
}
"""The mapper settings measured (`--mapper NAME`)."""


def pair_counts(database: Path) -> dict[str, int]:
    """Image pairs the matching plan compared (`matches` rows) and verified (two-view geometries with inliers)."""
    with sqlite3.connect(f"file:{database}?mode=ro", uri=True) as connection:
        matched = connection.execute("SELECT COUNT(*) FROM matches").fetchone()[0]
        verified = connection.execute("SELECT COUNT(*) FROM two_view_geometries WHERE rows > 0").fetchone()[0]
    return {"pairs_matched": int(matched), "pairs_verified": int(verified)}


def pose_accuracy(scene: Scene, capture: Path, world_from_cam_by_frame: dict[str, np.ndarray]) -> dict[str, float]:
    """Median centre (m) and orientation (deg) errors of placed poses against the truth, no alignment; and the
    floor: the true poses placed by the pipeline's estimator from the same measurements."""
    truth = true_poses_in_scene(scene, read_ground_truth(capture))
    ids = sorted(world_from_cam_by_frame)
    errors = pose_errors(np.array([world_from_cam_by_frame[i] for i in ids]), np.array([truth[i] for i in ids]))
    recorded = scene.provenance.get("process", {}).get("georegistration")
    options = GeoRegistrationOptions(**recorded) if recorded else GeoRegistrationOptions()
    all_ids = [f.id for f in scene.frames()]
    all_truth = np.array([truth[i] for i in all_ids])
    placed_truth = georegister_poses(scene, truth, options).transform.apply_poses(all_truth)
    floor = pose_errors(placed_truth, all_truth)
    return {
        "translation_median_m": float(np.median(errors.translation_m)),
        "rotation_median_deg": float(np.median(errors.rotation_deg)),
        "floor_translation_median_m": float(np.median(floor.translation_m)),
        "floor_rotation_median_deg": float(np.median(floor.rotation_deg)),
    }


def plan_pairs(positions_m: np.ndarray, options: MatchingOptions) -> int:
    """Image pairs the `sequential+spatial` plan compares, from the measured positions of the images in
    COLMAP's order (their names): each image with the next `sequential_overlap` (COLMAP's sequential pairing,
    not quadratic), and with its `spatial_neighbors` nearest within `spatial_max_distance` (COLMAP's spatial
    pairing, height included); both directions counted once. On the 269-frame capture this gives the
    database's 3,645 pairs exactly."""
    count = len(positions_m)
    pairs = {(i, j) for i in range(count) for j in range(i + 1, min(count, i + options.sequential_overlap + 1))}
    if options.spatial_neighbors:
        distances, neighbours = cKDTree(positions_m).query(positions_m, k=min(count, options.spatial_neighbors + 1))
        for i in range(count):
            for distance, j in zip(distances[i], neighbours[i], strict=True):
                if j != i and distance <= options.spatial_max_distance:
                    pairs.add((min(i, int(j)), max(i, int(j))))
    return len(pairs)


def planned_pairs_per_frame(frames: int) -> tuple[int, float]:
    """The capture of `frames` planned (nothing rendered): its frame count and the default plan's pairs per
    frame, from the true camera centres (the measured ones differ by the GPS noise, metres against the 60 m
    neighbourhood)."""
    plan = plan_capture(SynthConfig(preset=scaled_preset(frames)))
    flights = sorted(plan.flights, key=lambda flight: flight.trajectory.name)
    positions = np.concatenate([flight.trajectory.shots.position_enu_m for flight in flights])
    return len(positions), plan_pairs(positions, MatchingOptions()) / len(positions)


def _peak_memory_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kilobytes


def measure_processed(capture: Path, scene_dir: Path, config: ProcessConfig) -> dict[str, Any]:
    """Process `capture` into `scene_dir` from scratch with `config` and measure it."""
    if scene_dir.exists():
        shutil.rmtree(scene_dir)
    report = process_capture(capture, scene_dir, config)
    scene = report.scene
    assert scene is not None and scene.stats is not None
    optimized = {f.id: f.poses[PoseSource.OPTIMIZED].matrix for f in scene.frames() if f.registered}
    return {
        "frames": scene.stats.frames,
        "registered": scene.stats.registered,
        "trajectories_below": health.trajectories_below if (health := scene.stats.registration_health) else {},
        "wall_s": report.seconds,
        "cpu_s": report.cpu_seconds,
        "peak_memory_mib": _peak_memory_mib(),
        **pair_counts(scene_dir / "sfm" / "database.db"),
        **pose_accuracy(scene, capture, optimized),
    }


def measure_remap(
    capture: Path, incremental_scene: Path, incremental: dict[str, Any], work: Path, config: ProcessConfig
) -> dict[str, Any]:
    """Map the incremental run's database with `config`'s mapper and settings and place its models; the other
    steps' times are the incremental run's."""
    scene = load_scene(incremental_scene)
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    database = work / "database.db"
    shutil.copyfile(incremental_scene / "sfm" / "database.db", database)
    wall_s = dict(incremental["wall_s"])
    cpu_s = dict(incremental["cpu_s"])
    wall, cpu = time.perf_counter(), time.process_time()
    options = config.mapping.for_images(incremental["frames"])  # as the process stage does
    mapping = run_mapper(config.mapper, database, incremental_scene / "images", work / "models", config.seed,
                         options)  # fmt: skip
    wall_s["sfm.mapping"], cpu_s["sfm.mapping"] = time.perf_counter() - wall, time.process_time() - cpu
    wall, cpu = time.perf_counter(), time.process_time()
    models, _ = place_models(scene, mapping, config)
    wall_s["sfm.georegistration"], cpu_s["sfm.georegistration"] = time.perf_counter() - wall, time.process_time() - cpu
    for timings in (wall_s, cpu_s):
        timings["sfm"] = sum(timings[step] for step in STEPS)
    by_name = {f.image.removeprefix("images/"): f.id for f in scene.frames()}
    placed: dict[str, np.ndarray] = {}
    for model in models:  # largest first: a frame in several models takes the largest's pose, as in the stage
        for name, pose in model.result.world_from_cam.items():
            placed.setdefault(by_name[name], pose)
    return {
        "frames": incremental["frames"],
        "registered": len(placed),
        "wall_s": wall_s,
        "cpu_s": cpu_s,
        "peak_memory_mib": _peak_memory_mib(),
        "pairs_matched": incremental["pairs_matched"],
        "pairs_verified": incremental["pairs_verified"],
        **pose_accuracy(scene, capture, placed),
    }


def total(timings: dict[str, float]) -> float:
    """The stages' total (the step keys, `sfm.*`, are inside `sfm`)."""
    return sum(v for k, v in timings.items() if "." not in k)


def growth_exponent(frames: list[int], seconds: list[float]) -> float:
    """Slope of log(seconds) against log(frames), least squares."""
    return float(np.polyfit(np.log(frames), np.log(seconds), 1)[0])


def _row(mapper: str, r: dict[str, Any]) -> str:
    cpu, wall = r["cpu_s"], r["wall_s"]
    steps = " | ".join(f"{cpu[s]:.0f}" for s in STEPS)
    return (
        f"| {mapper} | {r['frames']} | {r['registered'] / r['frames']:.1%} | {steps} | {total(cpu):.0f} | "
        f"{total(wall):.0f} | {r['peak_memory_mib']:.0f} | {r['pairs_matched'] / r['frames']:.1f} | "
        f"{r['pairs_verified'] / r['frames']:.1f} | {r['translation_median_m']:.3f} / {r['rotation_median_deg']:.3f} | "
        f"{r['floor_translation_median_m']:.3f} |"
    )


def report(results: dict[str, list[dict[str, Any]]], planned: list[tuple[int, float]], out: Path) -> str:
    """The markdown table with growth exponents, the planned pairs per frame, and the log-log plot, written to
    `out`."""
    lines = [
        "| mapper | frames | registered | features CPU-s | matching CPU-s | mapping CPU-s | georegistration CPU-s "
        "| total CPU-s | total wall-s | peak memory MiB | pairs matched / frame | pairs verified / frame "
        "| optimized vs truth m / deg (median) | floor m |",
        "|---" * 14 + "|",
    ]
    for mapper, runs in results.items():
        lines += [_row(mapper, r) for r in runs]
    lines.append("")
    for mapper, runs in results.items():
        if len(runs) < 2:
            continue
        frames = [r["frames"] for r in runs]
        exponents = ", ".join(
            f"{s.removeprefix('sfm.')} {growth_exponent(frames, [r['cpu_s'][s] for r in runs]):.2f}" for s in STEPS
        )
        line = f"- {mapper}: CPU-time growth exponents over {frames[0]}-{frames[-1]} frames: {exponents}, total " + (
            f"{growth_exponent(frames, [total(r['cpu_s']) for r in runs]):.2f}"
        )
        if len(runs) > 2:
            tail = runs[1:]
            line += (
                f"; total from {tail[0]['frames']} to {tail[-1]['frames']} frames "
                f"{growth_exponent([r['frames'] for r in tail], [total(r['cpu_s']) for r in tail]):.2f}"
            )
        lines.append(line)
    if planned:
        lines.append(
            "- the default plan's pairs per frame, planned captures (nothing rendered): "
            + ", ".join(f"{frames} frames {per_frame:.1f}" for frames, per_frame in planned)
        )
    table = "\n".join(lines) + "\n"
    atomic_write_text(out / "scaling.md", table)
    _plot(results, planned, out / "scaling.png")
    return table


def _plot(results: dict[str, list[dict[str, Any]]], planned: list[tuple[int, float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (times, pairs) = plt.subplots(1, 2, figsize=(11, 4.2))
    styles = {"incremental": "-", "global": "--", "hierarchical": "-."}
    for rank, (mapper, runs) in enumerate(results.items()):
        frames = [r["frames"] for r in runs]
        for index, step in enumerate((*STEPS, "total")):
            if rank and step not in ("sfm.mapping", "total"):  # the variants share the first's other steps
                continue
            seconds = [total(r["cpu_s"]) if step == "total" else r["cpu_s"][step] for r in runs]
            times.plot(frames, seconds, styles.get(mapper, ":"), marker="o", color=f"C{index}",
                       label=f"{step.removeprefix('sfm.')} ({mapper})")  # fmt: skip
    first = next(iter(results.values()))
    sizes = np.array([r["frames"] for r in first])
    times.plot(sizes, first[0]["cpu_s"]["sfm.mapping"] * (sizes / sizes[0]) ** 2, ":", color="grey",
               label="N^2 (from the first mapping)")  # fmt: skip
    times.set(xscale="log", yscale="log", xlabel="frames N", ylabel="CPU seconds", title="CPU time per step")
    times.legend(fontsize=6, loc="center right")
    for key, label in (("pairs_matched", "matched"), ("pairs_verified", "verified")):
        pairs.plot(sizes, [r[key] / r["frames"] for r in first], "o", label=f"pairs {label} per frame (COLMAP)")
    planned_sizes = np.array([frames for frames, _ in planned] or sizes)
    if planned:
        pairs.plot(planned_sizes, [p for _, p in planned], "-x", label="planned pairs per frame")
    pairs.plot(planned_sizes, (planned_sizes - 1) / 2, ":", color="grey", label="exhaustive: (N-1)/2 per frame")
    pairs.set(xscale="log", yscale="log", xlabel="frames N", ylabel="pairs per frame", title="matching plan")
    pairs.legend(fontsize=7)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial.png")
    figure.savefig(partial, dpi=110)
    partial.replace(path)
    plt.close(figure)


def _measure_one(capture: Path, work: Path, frames: int, variant: str) -> None:
    """In this (child) process: measure one size with one variant into WORK/results/<frames>-<variant>.json."""
    config = VARIANTS[variant].config
    if VARIANTS[variant].end_to_end:
        result = measure_processed(capture, work / f"scene-{frames}-{variant}", config)
    else:
        incremental = json.loads((work / "results" / f"{frames}-{INCREMENTAL}.json").read_text())
        incremental_scene = work / f"scene-{frames}-{INCREMENTAL}"
        result = measure_remap(capture, incremental_scene, incremental, work / f"{variant}-{frames}", config)
    (work / "results").mkdir(parents=True, exist_ok=True)
    atomic_write_text(work / "results" / f"{frames}-{variant}.json", json.dumps(result, indent=1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("work", type=Path)
    parser.add_argument("frames", type=int, nargs="*")
    parser.add_argument("--mapper", choices=sorted(VARIANTS), action="append",
                        help="a variant to measure (repeatable; default incremental, which the variants that "
                        "remap its database bring with them)")  # fmt: skip
    parser.add_argument("--plan", type=int, nargs="*", default=[250, 500, 1000, 2000],
                        help="sizes whose planned pairs per frame are counted (nothing rendered)")  # fmt: skip
    parser.add_argument("--report", action="store_true", help="only tabulate the results already measured")
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    mappers = list(dict.fromkeys(args.mapper or [INCREMENTAL]))
    if not all(VARIANTS[mapper].end_to_end for mapper in mappers):
        mappers = list(dict.fromkeys([INCREMENTAL, *mappers]))
    if args.one is not None:
        _measure_one(ensure_capture(args.work, args.one), args.work, args.one, mappers[-1])
        return
    for frames in sorted(args.frames) if not args.report else ():
        for mapper in mappers:
            if not (args.work / "results" / f"{frames}-{mapper}.json").is_file():
                command = [sys.executable, __file__, str(args.work), "--one", str(frames), "--mapper", mapper]
                subprocess.run(command, check=True)
    results: dict[str, list[dict[str, Any]]] = {}
    for mapper in mappers:
        found = [args.work / "results" / f"{n}-{mapper}.json" for n in sorted(args.frames)]
        results[mapper] = [json.loads(p.read_text()) for p in found if p.is_file()]
    planned = [planned_pairs_per_frame(frames) for frames in sorted(args.plan)]
    print(report(results, planned, args.work), flush=True)


if __name__ == "__main__":
    main()
