"""Time of the whole `demo` synthetic capture (9 trajectories, 248 frames at 640x360 / 640x480).

Writes the capture to a temporary folder (or `--out`) and prints the wall-clock breakdown of
`write_capture`: world, planning, render (time this process waited for rendered frames), encode (H.264
videos and JPEG photos) and write (SRT, flight logs, calibrations, metadata, ground truth, rename), with
the share of each, and the CPU seconds spent (render processes and this one: divided by the cores, the
time the capture takes on an idle machine). Target: under 2 minutes on 2 cores.

    .venv/bin/python benchmarks/synth_demo.py [--preset demo] [--seed 0] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from pivot_testbed.synth.capture import write_capture
from pivot_testbed.synth.presets import SynthConfig, default_workers, get_preset

TARGET_S = 120.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="demo")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=default_workers())
    parser.add_argument("--out", type=Path, default=None, help="keep the capture here (default: a temporary folder)")
    args = parser.parse_args()

    config = SynthConfig(get_preset(args.preset), seed=args.seed, workers=args.workers)
    with tempfile.TemporaryDirectory(prefix="pivot-synth-bench-") as scratch:
        out = args.out or Path(scratch) / "capture"
        started, started_cpu = time.perf_counter(), time.process_time()
        result = write_capture(config, out, overwrite=args.out is not None)
        elapsed, main_cpu_s = time.perf_counter() - started, time.process_time() - started_cpu
        size_mb = sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) / 1e6

    t = result.timings
    print(
        f"preset {args.preset}: {len(result.trajectories)} trajectories, {result.frame_count} frames, "
        f"{size_mb:.1f} MB, {t.workers} render process(es)"
    )
    stages = [("world", t.world_s), ("plan", t.plan_s), ("render", t.render_s), ("encode", t.encode_s),
              ("write", t.write_s)]  # fmt: skip
    for name, seconds in stages:
        print(f"  {name:<7} {seconds:7.2f} s  {seconds / t.total_s:6.1%}")
    print(f"  {'total':<7} {elapsed:7.2f} s  (target {TARGET_S:.0f} s: {'met' if elapsed <= TARGET_S else 'MISSED'})")
    print(
        f"  render CPU {t.render_cpu_s:.1f} s in the render processes, "
        f"{1000 * t.render_cpu_s / result.frame_count:.0f} ms per frame; this process {main_cpu_s:.1f} s CPU"
    )
    cores = os.cpu_count() or 1
    total_cpu_s = main_cpu_s + (t.render_cpu_s if t.workers > 1 else 0.0)  # one process: renders are in main_cpu_s
    print(
        f"  CPU in all {total_cpu_s:.1f} s: at least {total_cpu_s / min(cores, t.workers + 1):.0f} s on "
        f"{min(cores, t.workers + 1)} idle cores (load average now {os.getloadavg()[0]:.1f})"
    )


if __name__ == "__main__":
    main()
