"""Global against incremental mapping on the demo capture, in one run (issue 22).

The `demo` capture (`pivot synth --preset demo`, seed 0: what `pivot demo` captures; written to
CAPTURE unless its ground truth is there) is processed with the incremental mapper and `pivot demo`'s
settings; then COLMAP's global mapper maps a copy of the same database (the same features and matches,
so those steps' times are shared) and its models are placed by the same geo-registration
(`benchmarks/process_scaling.py`'s measurements). Printed: each mapper's mapping and total CPU seconds,
registration and optimized poses against the truth, and the ratios global / incremental: mapping time,
total time, and median centre and orientation error. The machine is shared: the CPU seconds are the
steadier measure.

    .venv/bin/python benchmarks/mapper_compare.py CAPTURE WORK
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).parent))
from process_scaling import INCREMENTAL, VARIANTS, measure_processed, measure_remap, total


def _line(name: str, r: dict[str, Any]) -> str:
    return (
        f"  {name:11s} mapping {r['cpu_s']['sfm.mapping']:7.1f} CPU-s, total {total(r['cpu_s']):7.1f} CPU-s "
        f"({total(r['wall_s']):.0f} s wall); registered {r['registered']}/{r['frames']}; optimized vs truth "
        f"{r['translation_median_m']:.3f} m / {r['rotation_median_deg']:.3f} deg (median; floor "
        f"{r['floor_translation_median_m']:.3f} m)"
    )


def main() -> None:
    capture, work = Path(sys.argv[1]), Path(sys.argv[2])
    if not (capture / "ground_truth.json").is_file():
        from pivot_testbed.synth.capture import write_capture
        from pivot_testbed.synth.presets import SynthConfig, get_preset

        write_capture(SynthConfig(get_preset("demo"), seed=0), capture, overwrite=True)
    incremental = measure_processed(capture, work / "scene-incremental", VARIANTS[INCREMENTAL].config)
    placed = measure_remap(capture, work / "scene-incremental", incremental, work / "global", VARIANTS["global"].config)
    print(f"demo capture {capture}: {incremental['frames']} frames")
    print(_line("incremental", incremental))
    print(_line("global", placed))
    print(
        "global / incremental: mapping time "
        f"{placed['cpu_s']['sfm.mapping'] / incremental['cpu_s']['sfm.mapping']:.2f}x, total time "
        f"{total(placed['cpu_s']) / total(incremental['cpu_s']):.2f}x (CPU); centre error "
        f"{placed['translation_median_m'] / incremental['translation_median_m']:.2f}x, orientation error "
        f"{placed['rotation_median_deg'] / incremental['rotation_median_deg']:.2f}x; registered "
        f"{placed['registered']} against {incremental['registered']}",
        flush=True,
    )


if __name__ == "__main__":
    main()
