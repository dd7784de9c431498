"""Where `pivot process` spends its time, per stage, under named settings, in one run (issue 4).

For each named configuration the capture is processed from scratch into WORK/<name>, and the stage
breakdown is printed in wall-clock and CPU seconds (CPU time, of this process and all its threads, is the
steadier measure on a machine shared with other jobs), with the share spent outside COLMAP (target:
< 10%), the registration and, for a synthetic capture, the optimized poses against the truth.

- `before`: the settings before issue 4's speed work: COLMAP's global bundle adjustment schedule
  (ratio 1.1, every point in every global bundle adjustment) and COLMAP's pose-prior placement as is;
- `default`: `ProcessConfig()`;
- `demo`: what `pivot demo` passes for its small (640-pixel) synthetic images: at most 1500 SIFT
  features per image and global bundle adjustments after 1.7x growth.

    .venv/bin/python benchmarks/process_speed.py CAPTURE WORK [before] [default] [demo]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from pivot_testbed.geometry.errors import pose_errors
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.pipeline import process_capture, timing_summary
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.sfm.mapping import MappingOptions

CONFIGS = {
    "before": ProcessConfig(
        mapping=MappingOptions(global_ba_ratio=1.1, ignore_redundant_points=False), georegistration=None
    ),
    "default": ProcessConfig(),
    "demo": ProcessConfig(max_num_features=1500, mapping=MappingOptions(global_ba_ratio=1.7)),
}


def main() -> None:
    capture, work = Path(sys.argv[1]), Path(sys.argv[2])
    names = sys.argv[3:] or list(CONFIGS)
    truth = None
    if (capture / "ground_truth.json").is_file():
        from pivot_testbed.synth.ground_truth import read_ground_truth

        truth = read_ground_truth(capture)
    for name in names:
        report = process_capture(capture, work / name, CONFIGS[name])
        assert report.scene is not None and report.scene.stats is not None
        scene = report.scene
        print(f"== {name}")
        print(f"  wall: {timing_summary(report.seconds)}")
        print(f"  CPU:  {timing_summary(report.cpu_seconds)}")
        line = f"  registered {scene.stats.registered}/{scene.stats.frames}"
        if truth is not None:
            from pivot_testbed.synth.truth_in_scene import true_poses_in_scene

            true = true_poses_in_scene(scene, truth)
            frames = [f for f in scene.frames() if f.registered]
            errors = pose_errors(
                np.array([f.poses[PoseSource.OPTIMIZED].matrix for f in frames]), np.array([true[f.id] for f in frames])
            )
            line += (
                f"; optimized vs truth {np.median(errors.translation_m):.3f} m, "
                f"{np.median(errors.rotation_deg):.3f} deg (median)"
            )
        print(line, flush=True)


if __name__ == "__main__":
    main()
