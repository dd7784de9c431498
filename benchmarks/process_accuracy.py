"""How close `pivot process` places the cameras, against how close these measurements allow (issue 4).

On a synthetic capture (with `ground_truth.json`) and its processed scene, prints the camera centre and
orientation errors against the truth, medians, all in the scene's ENU frame, no alignment:

- measured: the device's poses (GPS, barometer-free absolute altitude, gimbal attitude);
- optimized, COLMAP placement: the model as COLMAP's pose-prior mapper left it (the pipeline's
  geo-registration undone, from the transform it records in the scene's provenance);
- optimized: the scene's poses (after the pipeline's geo-registration, `sfm.georegister`);
- floors: the TRUE poses placed by an estimator from the same measurements, as if the SfM had
  recovered the shape perfectly. No SfM can beat the floor of the estimator that places it:
  plain Sim3 (Umeyama), covariance-weighted Sim3 with independent fixes (what a pose-prior bundle
  adjustment assumes), and the pipeline's estimator (drift-correlated positions + attitudes);
- the mean GPS error over all frames: where the average of the fixes lies from the truth, the part of
  the error that no averaging removes.

Target (issue 4): optimized centres within 0.25 m (median) and 0.5 deg of the truth.

    .venv/bin/python benchmarks/process_accuracy.py CAPTURE [SCENE]
    # SCENE: CAPTURE processed with the default settings (processed into a temporary folder if omitted)
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from pivot_testbed.geometry.alignment import Similarity, umeyama
from pivot_testbed.geometry.errors import pose_errors
from pivot_testbed.process.pipeline import process_capture
from pivot_testbed.process.sfm_stage import georegister_poses
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.io import load_scene
from pivot_testbed.scene.model import Scene
from pivot_testbed.sfm.georegister import GeoRegistrationOptions
from pivot_testbed.synth.ground_truth import read_ground_truth
from pivot_testbed.synth.truth_in_scene import true_poses_in_scene

TARGET_M, TARGET_DEG = 0.25, 0.5


def _line(name: str, poses: np.ndarray, truth: np.ndarray) -> None:
    errors = pose_errors(poses, truth)
    t, r = float(np.median(errors.translation_m)), float(np.median(errors.rotation_deg))
    print(f"  {name:58s} {t:6.3f} m  {r:6.3f} deg")


def _options(scene: Scene) -> GeoRegistrationOptions:
    recorded = scene.provenance.get("process", {}).get("georegistration")
    return GeoRegistrationOptions(**recorded) if recorded else GeoRegistrationOptions()


def main() -> None:
    capture = Path(sys.argv[1])
    if len(sys.argv) > 2:
        scene_dir = Path(sys.argv[2])
    else:
        scene_dir = Path(tempfile.mkdtemp(prefix="pivot-accuracy-")) / "scene"
        process_capture(capture, scene_dir)
    scene = load_scene(scene_dir)
    truth_by_id = true_poses_in_scene(scene, read_ground_truth(capture))
    frames = [f for f in scene.frames() if f.registered]
    ids = [f.id for f in frames]
    truth = np.array([truth_by_id[i] for i in ids])
    measured = np.array([f.poses[PoseSource.MEASURED].matrix for f in frames])
    optimized = np.array([f.poses[PoseSource.OPTIMIZED].matrix for f in frames])
    all_frames = list(scene.frames())
    print(f"scene {scene_dir}: {len(frames)}/{len(all_frames)} frames registered")
    print("camera centre / orientation error against the truth (median, ENU, no alignment)")
    _line("measured", measured, truth)
    record = scene.provenance.get("sfm", {}).get("georegistration") or {}
    if "world_from_model" in record:
        world_from_model = np.asarray(record["world_from_model"])
        scale = float(np.cbrt(np.linalg.det(world_from_model[:3, :3])))
        placement = Similarity(world_from_model[:3, :3] / scale, world_from_model[:3, 3], scale)
        inverse = Similarity(placement.rotation.T, -placement.rotation.T @ placement.translation / scale, 1 / scale)
        _line("optimized, COLMAP's pose-prior placement", inverse.apply_poses(optimized), truth)
    placed_by = "after geo-registration" if "world_from_model" in record else "no geo-registration recorded"
    _line(f"optimized (the scene's poses: {placed_by})", optimized, truth)
    aligned = umeyama(optimized[:, :3, 3], truth[:, :3, 3], with_scale=True).apply_poses(optimized)
    _line("  shape only: optimized after a Sim3 to the truth", aligned, truth)

    print("floors: the TRUE poses placed from the same measurements by ...")
    all_truth = np.array([truth_by_id[f.id] for f in all_frames])
    all_measured = np.array([f.poses[PoseSource.MEASURED].matrix for f in all_frames])
    _line("plain Sim3 (Umeyama) to the measured centres", umeyama(all_truth[:, :3, 3], all_measured[:, :3, 3], True)
          .apply_poses(all_truth), all_truth)  # fmt: skip
    options = _options(scene)
    white = GeoRegistrationOptions(gps_correlation_time_s=0.0, use_attitude=False, outlier_sigmas=1e6)
    for name, estimator in (
        ("covariance-weighted Sim3, independent fixes", white),
        (
            f"drift-aware Sim3 (tau {options.gps_correlation_time_s:g} s), positions only",
            GeoRegistrationOptions(**{**options.as_dict(), "use_attitude": False}),
        ),
        (f"the pipeline's: drift-aware positions + attitudes (tau {options.gps_correlation_time_s:g} s)", options),
    ):
        oracle = georegister_poses(scene, truth_by_id, estimator)
        _line(name, oracle.transform.apply_poses(all_truth), all_truth)
    gps = all_measured[:, :3, 3] - all_truth[:, :3, 3]
    mean = gps.mean(axis=0)
    print(
        f"  mean GPS error over all {len(gps)} frames: {np.linalg.norm(mean):.3f} m "
        f"(east {mean[0]:+.3f}, north {mean[1]:+.3f}, up {mean[2]:+.3f}): what averaging the fixes leaves"
    )
    errors = pose_errors(optimized, truth)
    t, r = float(np.median(errors.translation_m)), float(np.median(errors.rotation_deg))
    print(
        f"target: {TARGET_M} m / {TARGET_DEG} deg -> translation {'met' if t <= TARGET_M else 'NOT met'} "
        f"({t:.3f} m), rotation {'met' if r <= TARGET_DEG else 'NOT met'} ({r:.3f} deg)"
    )


if __name__ == "__main__":
    main()
