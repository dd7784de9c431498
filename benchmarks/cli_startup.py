"""How fast `pivot` answers: each command against `python -c pass` in the same run (issue 16).

Runs every command as a fresh process, `--repeat` times, the commands taking turns so that a change in
the machine's load falls on all of them alike, and prints a Markdown table: min and median wall time, the
median's ratio to the bare interpreter's, the median CPU time (user + system: steadier on a busy machine)
and the target (`pivot --version` and `--help` under 0.5 s; `pivot schema`, `info` and `distance` on a
demo-sized scene under 1.5 s, on an idle 2-core machine). The load average is printed before and after:
numbers from a busy machine are not the targets' numbers.

The scene is built in a temporary folder: the example scene (measured, optimized and true poses) with as
many frames as the demo's capture (248), or `--scene` names a processed one (e.g. demo_out/scene).

    .venv/bin/python benchmarks/cli_startup.py [--repeat 7] [--scene SCENE]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene
from pivot_testbed.synth.presets import get_preset

EXAMPLE_TRAJECTORIES = 4


@dataclass(frozen=True)
class Case:
    label: str
    argv: list[str]
    target_s: float | None


def cases(pivot: Path, scene: Path) -> list[Case]:
    return [
        Case("python -c pass", [sys.executable, "-c", "pass"], None),
        Case("pivot --version", [str(pivot), "--version"], 0.5),
        Case("pivot --help", [str(pivot), "--help"], 0.5),
        Case("pivot schema", [str(pivot), "schema"], 1.5),
        Case("pivot info SCENE", [str(pivot), "info", str(scene)], 1.5),
        Case("pivot distance SCENE", [str(pivot), "distance", str(scene)], 1.5),
    ]


@dataclass(frozen=True)
class Timing:
    wall_s: float
    cpu_s: float
    """User + system CPU time of the process: what the command costs, less sensitive to a busy machine."""


def time_once(case: Case) -> Timing:
    env = {**os.environ, "COLUMNS": "120"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(case.argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, check=False)
    wall_s = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{case.label} failed ({done.returncode}): {done.stderr.decode()[-2000:]}")
    return Timing(wall_s, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)


def table(times: dict[str, list[Timing]], all_cases: list[Case]) -> str:
    baseline = statistics.median(t.wall_s for t in times[all_cases[0].label])
    lines = [
        "| command | wall min (s) | wall median (s) | median / `python -c pass` | CPU median (s) | target (s) | "
        "median within |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for case in all_cases:
        wall = [t.wall_s for t in times[case.label]]
        median = statistics.median(wall)
        cpu = statistics.median(t.cpu_s for t in times[case.label])
        target = "-" if case.target_s is None else f"{case.target_s:.1f}"
        within = "-" if case.target_s is None else ("yes" if median < case.target_s else "**no**")
        lines.append(
            f"| `{case.label}` | {min(wall):.3f} | {median:.3f} | {median / baseline:.1f}x | {cpu:.3f} | {target} "
            f"| {within} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="runs of each command (default 7)")
    parser.add_argument("--scene", type=Path, help="a processed scene (default: a demo-sized example scene)")
    args = parser.parse_args()
    pivot = Path(sys.executable).parent / "pivot"
    if not pivot.is_file():
        raise SystemExit(f"{pivot}: the pivot console script is missing (install the package: make venv)")
    with tempfile.TemporaryDirectory(prefix="cli-startup-") as temp:
        scene = args.scene
        if scene is None:
            frames = get_preset("demo").frame_count
            scene = Path(temp) / "scene"
            save_scene(example_scene(frames_per_trajectory=frames // EXAMPLE_TRAJECTORIES), scene)
        all_cases = cases(pivot, scene)
        for case in all_cases:  # warm the file cache: every case's first run is not counted
            time_once(case)
        load_before = os.getloadavg()
        times: dict[str, list[Timing]] = {case.label: [] for case in all_cases}
        for _ in range(args.repeat):
            for case in all_cases:
                times[case.label].append(time_once(case))
        load_after = os.getloadavg()
    shown = args.scene or "example (demo-sized)"
    print(f"{os.cpu_count()} CPUs, Python {sys.version.split()[0]}, {args.repeat} runs each, scene {shown}")
    print(f"load average (1 min) {load_before[0]:.2f} before, {load_after[0]:.2f} after\n")
    print(table(times, all_cases))


if __name__ == "__main__":
    main()
