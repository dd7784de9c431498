"""`pivot demo`: the main job on the embedded default, end to end (`pivot_testbed.demo.run_demo`).

Each step prints what its own command prints (`pivot synth`, `pivot process`, `pivot bench run`, `pivot bench
report`), under a rule naming it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pivot_testbed.demo import DEMO_UNSEEN_FRAMES


def demo(
    out: Annotated[Path, typer.Argument(help="Folder for the demo's capture, scene, runs and report.")] = Path(
        "demo_out"
    ),
    preset: Annotated[str, typer.Option(help="Synthetic preset: demo (default) or tiny (a quick look).")] = "demo",
    seed: Annotated[int, typer.Option(help="Seed of the synthetic world, trajectories and noise.")] = 0,
    jobs: Annotated[int, typer.Option(help="Benchmark runs in parallel (2: one per core here).", min=1)] = 2,
    max_unseen_frames: Annotated[
        int, typer.Option(help="Frames evaluated per unseen trajectory, evenly spaced (the demo's budget).", min=1)
    ] = DEMO_UNSEEN_FRAMES,
    gsplat: Annotated[
        bool,
        typer.Option(
            "--gsplat/--no-gsplat",
            help="Also run the gsplat method (3D Gaussian splatting trained on CPU; see docs/gsplat.md for its time).",
        ),
    ] = False,
) -> None:
    """Capture a synthetic scene, process it, run BM1-BM3 with the built-in method, and write the report."""
    from pivot_testbed.cli.demo_hooks import ConsoleHooks, console
    from pivot_testbed.demo import run_demo

    result = run_demo(
        out,
        preset=preset,
        seed=seed,
        jobs=jobs,
        max_unseen_frames=max_unseen_frames,
        gsplat=gsplat,
        hooks=ConsoleHooks(),
    )
    console.print(f"[bold]report:[/] {result.report}")
