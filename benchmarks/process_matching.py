"""`pivot process` on a synthetic capture: the default matching plan against exhaustive, and where time goes.

Processes the same capture twice in the same run (sequential+spatial, then exhaustive) and prints, for
each: matching time, registration, accuracy against the ground truth, and the stage breakdown with the
share spent outside COLMAP. Targets (issue 4): the default plan takes at most 35% of exhaustive's matching
time, registers within 1 point of it, with accuracy no worse than 1.2x; outside COLMAP < 10% of the total.

    .venv/bin/python benchmarks/process_matching.py [CAPTURE]    # default: a fresh `demo` capture
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.pipeline import process_capture
from pivot_testbed.sfm.matching import MatchingPlan
from pivot_testbed.synth.capture import write_capture
from pivot_testbed.synth.ground_truth import read_ground_truth
from pivot_testbed.synth.presets import SynthConfig, get_preset
from pivot_testbed.synth.truth_in_scene import accuracy

COLMAP_STAGES = ("sfm.features", "sfm.matching", "sfm.mapping")


def main() -> None:
    work = Path(tempfile.mkdtemp(prefix="pivot-process-bench-"))
    capture = Path(sys.argv[1]) if len(sys.argv) > 1 else write_capture(
        SynthConfig(get_preset("demo"), seed=0), work / "capture"
    ).out_dir
    truth = read_ground_truth(capture)
    results = {}
    for plan in (MatchingPlan.SEQUENTIAL_SPATIAL, MatchingPlan.EXHAUSTIVE):
        report = process_capture(capture, work / plan.value.replace("+", "_"), ProcessConfig(matching=plan))
        assert report.scene is not None and report.scene.stats is not None
        seconds = report.seconds
        total = sum(v for k, v in seconds.items() if "." not in k)
        colmap = sum(seconds[k] for k in COLMAP_STAGES)
        scores = accuracy(report.scene, truth)["optimized"]
        results[plan] = (seconds["sfm.matching"], report.scene.stats.registration_rate, scores)
        print(f"== {plan.value}")
        print("  stages: " + ", ".join(f"{k} {v:.1f} s" for k, v in seconds.items()))
        print(f"  total {total:.1f} s; outside COLMAP {total - colmap:.1f} s = {(total - colmap) / total:.1%}")
        print(f"  registered {report.scene.stats.registration_rate:.1%}")
        print(
            f"  optimized vs truth: t median {scores['translation_median_m']:.3f} m, R median "
            f"{scores['rotation_median_deg']:.3f} deg; after Sim3 {scores['after_sim3']['translation_median_m']:.3f} m"
        )
    (default_s, default_rate, default_acc), (full_s, full_rate, full_acc) = results.values()
    print("== default plan vs exhaustive, same run")
    print(f"  matching time: {default_s / full_s:.0%} of exhaustive (target <= 35%)")
    print(f"  registration: {100 * (default_rate - full_rate):+.1f} points (target within 1)")
    ratio = default_acc["translation_median_m"] / full_acc["translation_median_m"]
    print(f"  translation accuracy: {ratio:.2f}x exhaustive's (target <= 1.2x)")


if __name__ == "__main__":
    main()
