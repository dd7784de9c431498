"""`pivot process RAW SCENE`: a raw capture folder -> a processed scene."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from pivot_testbed.cli.scene_commands import print_scene_summary
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.pipeline import (
    STAGES,
    ProcessCallbacks,
    ProcessReport,
    Stage,
    process_capture,
    timing_summary,
)
from pivot_testbed.progress import show_progress
from pivot_testbed.scene.enums import YawSource
from pivot_testbed.sfm.georegister import GeoRegistrationOptions
from pivot_testbed.sfm.mapping import Mapper, MappingOptions, RefineIntrinsics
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
    max_num_features: Annotated[
        int,
        typer.Option(
            help="SIFT features kept per image, counted before COLMAP adds a keypoint per further dominant "
            "orientation: an image can end up with more keypoints than this (up to twice as many).",
            min=1,
        ),
    ] = 8192,
    matching: Annotated[MatchingPlan, typer.Option(help="Matching plan.")] = MatchingPlan.SEQUENTIAL_SPATIAL,
    mapper: Annotated[
        Mapper,
        typer.Option(
            help="COLMAP mapper: incremental (pose-prior mapper), global (GLOMAP's approach, pycolmap 4; then "
            "placed on the measured positions and refined by a prior-aware bundle adjustment), or hierarchical "
            "(clusters of at most 500 images, each mapped incrementally with the priors, then merged: for scenes "
            "of thousands of frames). Each is followed by the same geo-registration."
        ),
    ] = Mapper.INCREMENTAL,
    global_ba_ratio: Annotated[
        float,
        typer.Option(help="Model growth (frames or points) between COLMAP's global bundle adjustments (COLMAP: 1.1)."),
    ] = MappingOptions.global_ba_ratio,
    mapper_threads: Annotated[
        int,
        typer.Option(
            help="Threads for COLMAP's mapper (-1: every core). One by default: with more, its large bundle "
            "adjustments are faster but not bit-reproducible (docs/scaling.md).",
        ),
    ] = MappingOptions.num_threads,
    refine_intrinsics: Annotated[
        RefineIntrinsics,
        typer.Option(
            help="Intrinsics COLMAP's bundle adjustments refine: all (focal, principal point, distortion), focal "
            "(focal only), none (held at the calibration), auto (COLMAP's focal + distortion, and a FULL_OPENCV "
            "calibration with k4-k6 = 0, e.g. k3 != 0, held whole)."
        ),
    ] = RefineIntrinsics.AUTO,
    georegister: Annotated[
        bool,
        typer.Option(
            help="Place the model by one similarity fitted to all measured positions (drift-aware) and attitudes "
            "after mapping; --no-georegister keeps COLMAP's pose-prior placement."
        ),
    ] = True,
    gps_correlation_time_s: Annotated[
        float,
        typer.Option(help="Correlation time of the GPS error, for --georegister (s; 0: independent fixes).", min=0),
    ] = GeoRegistrationOptions.gps_correlation_time_s,
    use_attitude: Annotated[
        bool, typer.Option(help="--georegister also orients the model by the measured attitudes.")
    ] = True,
    calibration: Annotated[
        list[str] | None,
        typer.Option(
            help="Explicit calibration per trajectory: TRAJECTORY=FILE (repeatable; keys in docs/calibration.md). "
            "Without one: the capture folder's v1-named file, else the photos' own tags (DJI DewarpData, EXIF)."
        ),
    ] = None,
    utc_offset_hours: Annotated[float, typer.Option(help="The device clock's offset from UTC (hours).")] = 0.0,
    takeoff_height_m: Annotated[
        float | None,
        typer.Option(
            help="Read every frame's height as its relative altitude plus this take-off height (ellipsoidal, m): "
            "for captures in which some trajectories carry no absolute altitude (refused otherwise).",
            show_default=False,
        ),
    ] = None,
    drop_outliers: Annotated[
        bool,
        typer.Option(
            "--drop-outliers",
            help="Leave frames whose measured position is a gross outlier (a speed beyond the device's, far from "
            "the trajectory's median, absolute altitude off take-off plus relative) without a measured pose and "
            "prior; without it they are kept and warned about.",
        ),
    ] = False,
    name: Annotated[
        str | None,
        typer.Option(
            help="Scene name (default: from the capture's metadata where it has one, a synthetic capture's "
            "preset and seed, else the SCENE folder's name)."
        ),
    ] = None,
    strict: Annotated[
        bool,
        typer.Option(
            help="Make the registration check an error (exit 2, no scene.json written): a trajectory under "
            "--min-trajectory-registration or a scene under --min-scene-registration registered."
        ),
    ] = False,
    min_trajectory_registration: Annotated[
        float,
        typer.Option(help="Share of a trajectory's frames that must register, else a warning.", min=0.0, max=1.0),
    ] = 0.8,
    min_scene_registration: Annotated[
        float, typer.Option(help="Share of the scene's frames that must register, else a warning.", min=0.0, max=1.0)
    ] = 0.9,
    retry_registration: Annotated[
        bool,
        typer.Option(
            help="A trajectory under --min-trajectory-registration makes SfM run once more with denser matching "
            "(2x sequential overlap, 3x spatial neighbours within 2x the distance) and twice the features; the "
            "attempt that registered more frames is kept and the retry recorded in the scene's provenance."
        ),
    ] = True,
    attach_ground_truth: Annotated[
        bool,
        typer.Option(
            help="Synthetic captures: after processing, add the true poses and intrinsics of RAW/ground_truth.json "
            "as the `true` sources (no stage ever reads it)."
        ),
    ] = False,
) -> None:
    """Turn a raw capture into a processed scene: frames, measured poses, SfM, statistics, scene.json."""
    if mapper_threads == 0 or mapper_threads < -1:
        raise ValueError(f"--mapper-threads must be -1 (every core) or at least 1, got {mapper_threads}")
    config = ProcessConfig(
        yaw_source=yaw,
        min_distance_m=min_distance_m,
        min_rotation_deg=min_rotation_deg,
        blur_threshold=blur_threshold,
        max_frames_per_trajectory=max_frames,
        max_image_size=max_image_size,
        max_num_features=max_num_features,
        matching=matching,
        mapper=mapper,
        mapping=MappingOptions(
            global_ba_ratio=global_ba_ratio, num_threads=mapper_threads, refine_intrinsics=refine_intrinsics
        ),
        georegistration=GeoRegistrationOptions(gps_correlation_time_s=gps_correlation_time_s, use_attitude=use_attitude)
        if georegister
        else None,
        calibration_files=_calibrations(calibration or []),
        utc_offset_hours=utc_offset_hours,
        takeoff_height_m=takeoff_height_m,
        drop_outliers=drop_outliers,
        min_trajectory_registration=min_trajectory_registration,
        min_scene_registration=min_scene_registration,
        retry_registration=retry_registration,
    )
    with process_progress() as callbacks:
        report = process_capture(
            raw,
            scene,
            config,
            from_stage,
            name,
            callbacks.on_image,
            callbacks.on_stage,
            callbacks.on_step,
            strict=strict,
            attach_ground_truth=attach_ground_truth,
        )
    print_process_report(report)


@contextmanager
def process_progress() -> Iterator[ProcessCallbacks]:
    """The stage and image bars (lines in a log) while `process_capture` runs; complete when it returns."""
    with show_progress(console) as shown:

        def on_stage(stage: Stage) -> None:
            shown.update("stages", STAGES.index(stage), len(STAGES), f"stage {stage.value}")

        def on_image(trajectory: str, done: int, total: int) -> None:
            shown.update(f"images {trajectory}", done, total, f"  images {trajectory}")

        def on_step(step: str) -> None:
            shown.update("stages", STAGES.index(Stage.SFM), len(STAGES), f"stage sfm ({step})")

        yield ProcessCallbacks(on_image, on_stage, on_step)
        shown.update("stages", len(STAGES), len(STAGES))


def print_process_report(report: ProcessReport) -> None:
    """What `pivot process` prints once done: the ground truth, warnings, resumed stages, timings, the scene."""
    if report.ground_truth_attached:
        console.print("attached the ground truth: `true` poses and intrinsics")
    for warning in report.warnings:
        console.print(f"[yellow]warning:[/] {warning}", highlight=False)
    if report.skipped:
        console.print(f"resumed: stages already done: {', '.join(s.value for s in report.skipped)}")
    console.print(f"timings: {timing_summary(report.seconds)}")
    console.print(f"CPU timings: {timing_summary(report.cpu_seconds)}")
    assert report.scene is not None  # every stage ran or was resumed
    print_scene_summary(report.scene)
