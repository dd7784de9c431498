"""`pivot process RAW SCENE`: a raw capture folder -> a processed scene."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeElapsedColumn

from pivot_testbed.cli.scene_commands import info
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.pipeline import Stage, process_capture
from pivot_testbed.scene.enums import YawSource
from pivot_testbed.scene.io import load_scene, save_scene
from pivot_testbed.sfm.matching import MatchingPlan

console = Console(stderr=True)


def _calibrations(values: list[str]) -> dict[str, Path]:
    out = {}
    for value in values:
        name, sep, path = value.partition("=")
        if not sep or not name or not path:
            raise ValueError(f"--calibration {value!r}: expected TRAJECTORY=FILE")
        out[name] = Path(path)
    return out


def process(
    raw: Annotated[
        Path, typer.Argument(help="Raw capture folder: trajectories_metadata.json, a folder per trajectory.")
    ],
    scene: Annotated[Path, typer.Argument(help="Scene folder to write (created; resumed if it holds a cut-off run).")],
    from_stage: Annotated[
        Stage | None, typer.Option("--from", help="Redo from this stage on (frames, measured, sfm, stats, write).")
    ] = None,
    yaw: Annotated[YawSource, typer.Option(help="Which DJI yaw orients the measured camera.")] = YawSource.GIMBAL,
    min_distance_m: Annotated[float, typer.Option(help="Keep a video frame after this much motion (m).")] = 0.3,
    min_rotation_deg: Annotated[float, typer.Option(help="...or this much rotation (geodesic, degrees).")] = 10.0,
    blur_threshold: Annotated[
        float | None, typer.Option(help="Reject video frames whose Laplacian variance is below this.")
    ] = None,
    max_frames: Annotated[int | None, typer.Option(help="Cap on kept video frames per trajectory.")] = None,
    max_image_size: Annotated[int, typer.Option(help="Longest side for COLMAP's feature extraction (px).")] = 1600,
    matching: Annotated[MatchingPlan, typer.Option(help="Matching plan.")] = MatchingPlan.SEQUENTIAL_SPATIAL,
    calibration: Annotated[
        list[str] | None, typer.Option(help="Explicit calibration per trajectory: TRAJECTORY=FILE (repeatable).")
    ] = None,
    utc_offset_hours: Annotated[float, typer.Option(help="The device clock's offset from UTC (hours).")] = 0.0,
    name: Annotated[str | None, typer.Option(help="Scene name (default: the raw folder's name).")] = None,
    attach_ground_truth: Annotated[
        bool,
        typer.Option(
            help="Synthetic captures: after processing, add the true poses and intrinsics of RAW/ground_truth.json "
            "as the `true` sources (no stage ever reads it)."
        ),
    ] = False,
) -> None:
    """Turn a raw capture into a processed scene: frames, measured poses, SfM, statistics, scene.json."""
    config = ProcessConfig(
        yaw_source=yaw,
        min_distance_m=min_distance_m,
        min_rotation_deg=min_rotation_deg,
        blur_threshold=blur_threshold,
        max_frames_per_trajectory=max_frames,
        max_image_size=max_image_size,
        matching=matching,
        calibration_files=_calibrations(calibration or []),
        utc_offset_hours=utc_offset_hours,
    )
    with Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=console
    ) as bar:
        stage_task = bar.add_task("stages", total=len(Stage))
        image_tasks: dict[str, TaskID] = {}

        def on_stage(stage: Stage) -> None:
            bar.update(stage_task, description=f"stage {stage.value}", completed=list(Stage).index(stage))

        def on_image(trajectory: str, done: int, total: int) -> None:
            if trajectory not in image_tasks:
                image_tasks[trajectory] = bar.add_task(f"  images {trajectory}", total=total)
            bar.update(image_tasks[trajectory], completed=done)

        report = process_capture(raw, scene, config, from_stage, name, on_image, on_stage)
        bar.update(stage_task, completed=len(Stage))
    if attach_ground_truth:
        from pivot_testbed.synth.ground_truth import read_ground_truth
        from pivot_testbed.synth.truth_in_scene import attach_ground_truth as attach

        save_scene(attach(load_scene(scene), read_ground_truth(raw)), scene)
        console.print("attached the ground truth: `true` poses and intrinsics")
    for warning in report.warnings:
        console.print(f"[yellow]warning:[/] {warning}", highlight=False)
    if report.skipped:
        console.print(f"resumed: stages already done: {', '.join(s.value for s in report.skipped)}")
    timing = ", ".join(f"{k} {v:.1f} s" for k, v in report.seconds.items())
    console.print(f"timings: {timing}")
    info(scene)
