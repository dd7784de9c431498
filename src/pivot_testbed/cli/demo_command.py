"""`pivot demo`: the main job on the embedded default, end to end.

A synthetic scene is captured (`pivot synth --preset demo`), processed (`pivot process`, with its
ground truth attached afterwards for the TT and true-intrinsics conditions), run through BM1-BM3 with
the built-in method and, beside it, the oracle (the true world through the same cameras: what each
condition's camera errors cost when nothing adapts to them) (`pivot bench run all --method builtin --method oracle
--max-unseen-frames 12 --holdout 0.45 --jobs 2`), and reported (`pivot bench report`). Every step resumes: a second run
reuses what the first one finished.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

console = Console()
DEMO_FEATURES = 1500
"""SIFT features per 640-pixel demo image (4K drone photos keep the default 8192)."""
DEMO_GLOBAL_BA_RATIO = 1.7
"""Global bundle adjustment after the model grew 1.7x (the default 1.4): the demo's images are small."""
DEMO_METHODS = ["builtin", "oracle"]
"""The oracle costs the demo about a minute and a half of CPU (ray-tracing 138 frames) and shows the size of
each condition's effect apart from the reconstruction's own errors."""
DEMO_UNSEEN_FRAMES = 12
"""BM1 renders 12 frames of each unseen trajectory, not all (60 of the demo's 124): the demo's time budget."""
DEMO_HOLDOUT = 0.45
"""Share of each training trajectory held out: the demo's trajectories are short (36 frames per inward orbit),
so PIVOT v1's 10% would leave 7 evaluation frames in BM2 / BM3; 45% gives 32, over `min_paired_frames` (30)."""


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
    from pivot_testbed.cli import bench_command, process_command, synth_command
    from pivot_testbed.synth.presets import PresetName

    capture, scene, runs = out / "capture", out / "scene", out / "runs"
    if not (capture / "ground_truth.json").is_file():
        console.rule(f"1/4 pivot synth --preset {preset}")
        synth_command.synth(capture, preset=PresetName(preset), seed=seed, overwrite=capture.exists())
    console.rule("2/4 pivot process (ground truth attached afterwards)")
    process_command.process(
        capture, scene, attach_ground_truth=True, max_num_features=DEMO_FEATURES, global_ba_ratio=DEMO_GLOBAL_BA_RATIO
    )
    methods = DEMO_METHODS + (["gsplat"] if gsplat else [])
    console.rule(f"3/4 pivot bench run all {' '.join(f'--method {m}' for m in methods)}")
    bench_command.run(
        "all",
        scene=[scene],
        out=runs,
        method=methods,
        jobs=jobs,
        max_unseen_frames=max_unseen_frames,
        holdout=DEMO_HOLDOUT,
    )
    console.rule("4/4 pivot bench report")
    bench_command.report(runs)
    console.print(f"[bold]report:[/] {runs / 'report.md'}")
