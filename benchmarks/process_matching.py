"""`pivot process` on a synthetic capture: the default matching plan against exhaustive, and where time goes.

1. Processes the capture with the default settings and prints the stage breakdown, with the share of
   the total spent outside COLMAP (target: < 10%).
2. On copies of that scene's database (features only, matches cleared), matches again with the default
   plan and with `exhaustive`, in the same run, timing both (wall and CPU seconds: CPU time is the
   steadier measure on a shared machine), then maps and geo-registers the exhaustive matches as the
   pipeline does.
3. Compares: matching time of the default plan as a share of exhaustive's (target <= 35%),
   registration (target: within 1 frame), and accuracy against the ground truth (target: no worse than
   1.2x exhaustive's), placed and after a Sim3 to the truth (the shape alone).

    .venv/bin/python benchmarks/process_matching.py [CAPTURE [WORK]]
    # default: a fresh `demo` capture in a temporary folder
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pycolmap

from pivot_testbed.geometry.alignment import umeyama
from pivot_testbed.geometry.errors import pose_errors
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.frames_stage import IMAGES_DIR
from pivot_testbed.process.pipeline import process_capture, timing_summary
from pivot_testbed.process.sfm_stage import SFM_DIR, georegister_model
from pivot_testbed.scene.model import Scene
from pivot_testbed.sfm.mapping import map_incremental
from pivot_testbed.sfm.matching import MatchingPlan, match
from pivot_testbed.sfm.results import SfmResult, read_model, transform_model
from pivot_testbed.synth.capture import write_capture
from pivot_testbed.synth.ground_truth import read_ground_truth
from pivot_testbed.synth.presets import SynthConfig, get_preset
from pivot_testbed.synth.truth_in_scene import true_poses_in_scene


def _features_only(database: Path, out: Path) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(database, out)
    db = pycolmap.Database.open(str(out))
    try:
        db.clear_matches()
        db.clear_two_view_geometries()
    finally:
        db.close()
    return out


def _timed_match(database: Path, plan: MatchingPlan, config: ProcessConfig) -> tuple[float, float, int, int]:
    """Wall seconds, CPU seconds, matched image pairs, and pairs with a verified two-view geometry."""
    cpu = time.process_time()
    wall = match(database, plan, config.matching_options)
    cpu = time.process_time() - cpu
    db = pycolmap.Database.open(str(database))
    try:
        verified = sum(1 for n in db.read_two_view_geometry_num_inliers()[1] if n > 0)
        return wall, cpu, int(db.num_matched_image_pairs()), verified
    finally:
        db.close()


def _accuracy(scene: Scene, result: SfmResult, truth: dict[str, np.ndarray]) -> dict[str, float]:
    by_name = {f.image.removeprefix(f"{IMAGES_DIR}/"): f.id for f in scene.frames()}
    names = [n for n in result.world_from_cam if n in by_name]
    poses = np.array([result.world_from_cam[n] for n in names])
    true = np.array([truth[by_name[n]] for n in names])
    placed = pose_errors(poses, true)
    shape = pose_errors(umeyama(poses[:, :3, 3], true[:, :3, 3], with_scale=True).apply_poses(poses), true)
    return {
        "registered": float(len(names)),
        "t_m": float(np.median(placed.translation_m)),
        "r_deg": float(np.median(placed.rotation_deg)),
        "shape_t_m": float(np.median(shape.translation_m)),
        "shape_r_deg": float(np.median(shape.rotation_deg)),
    }


def _print_accuracy(name: str, scores: dict[str, float], total: int) -> None:
    print(
        f"  {name:20s} registered {scores['registered']:.0f}/{total}; vs truth t {scores['t_m']:.3f} m, "
        f"R {scores['r_deg']:.3f} deg; shape (after Sim3) t {scores['shape_t_m']:.3f} m, "
        f"R {scores['shape_r_deg']:.3f} deg"
    )


def main() -> None:
    work = Path(sys.argv[2]) if len(sys.argv) > 2 else Path(tempfile.mkdtemp(prefix="pivot-process-bench-"))
    capture = (
        Path(sys.argv[1])
        if len(sys.argv) > 1
        else write_capture(SynthConfig(get_preset("demo"), seed=0), work / "capture").out_dir
    )
    config = ProcessConfig()
    scene_dir = work / "default"
    report = process_capture(capture, scene_dir, config)
    assert report.scene is not None
    scene = report.scene
    truth = true_poses_in_scene(scene, read_ground_truth(capture))
    total = len(list(scene.frames()))
    print("== 1. `pivot process`, default settings")
    if report.skipped:
        print(f"  resumed: {scene_dir} was already processed with these settings (timings: process.log there)")
    else:
        print(f"  wall: {timing_summary(report.seconds)}")
        print(f"  CPU:  {timing_summary(report.cpu_seconds)}")

    print("== 2. matching plans on the same features, same run")
    database = scene_dir / SFM_DIR / "database.db"
    timings = {}
    for plan in (MatchingPlan.SEQUENTIAL_SPATIAL, MatchingPlan.EXHAUSTIVE):
        copy = _features_only(database, work / plan.value.replace("+", "_") / "database.db")
        timings[plan] = _timed_match(copy, plan, config)
        wall, cpu, pairs, verified = timings[plan]
        print(f"  {plan.value:20s} {wall:7.1f} s wall, {cpu:7.1f} s CPU, {pairs} pairs matched, {verified} verified")
    exhaustive_dir = work / "exhaustive"
    start = time.perf_counter()
    mapping = map_incremental(
        exhaustive_dir / "database.db", scene_dir / IMAGES_DIR, exhaustive_dir / "models", options=config.mapping
    )
    if config.georegistration is not None:
        transform_model(
            mapping.best_dir,
            georegister_model(scene, read_model(mapping.best_dir), config.georegistration).transform,
        )
    print(f"  exhaustive: mapping + geo-registration {time.perf_counter() - start:.1f} s")

    print("== 3. default plan vs exhaustive")
    default_scores = _accuracy(scene, read_model(scene_dir / str(scene.sfm_model)), truth)
    full_scores = _accuracy(scene, read_model(mapping.best_dir), truth)
    _print_accuracy(MatchingPlan.SEQUENTIAL_SPATIAL.value, default_scores, total)
    _print_accuracy(MatchingPlan.EXHAUSTIVE.value, full_scores, total)
    (default_wall, default_cpu, *_), (full_wall, full_cpu, *_) = timings.values()
    print(
        f"  matching time: {default_wall / full_wall:.0%} of exhaustive's wall time, "
        f"{default_cpu / full_cpu:.0%} of its CPU time (target <= 35%)"
    )
    print(f"  registration: {default_scores['registered'] - full_scores['registered']:+.0f} frames (target within 1)")
    ratios = {k: default_scores[k] / full_scores[k] for k in ("t_m", "r_deg", "shape_t_m")}
    print(
        f"  accuracy: translation {ratios['t_m']:.2f}x exhaustive's, rotation {ratios['r_deg']:.2f}x; "
        f"shape {ratios['shape_t_m']:.2f}x (target <= 1.2x)"
    )


if __name__ == "__main__":
    main()
