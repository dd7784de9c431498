"""`pivot synth`: write a synthetic DJI capture folder (photos, videos, SRT, flight logs) and its ground truth."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console

from pivot_testbed.progress import show_progress
from pivot_testbed.synth.configure import synth_config
from pivot_testbed.synth.presets import PresetName, SynthConfig, default_workers

if TYPE_CHECKING:
    from pivot_testbed.synth.capture import CaptureResult, ProgressCallback

console = Console(stderr=True)


def synth(
    out: Annotated[Path, typer.Argument(help="Capture folder to write (it must not exist, or be empty).")],
    preset: Annotated[PresetName, typer.Option(help="What to capture: tiny (tests), demo, full (v1 catalogue).")] = (
        PresetName.DEMO
    ),
    seed: Annotated[int, typer.Option(help="Seed of the world, the flights and the noise.", min=0)] = 0,
    overwrite: Annotated[bool, typer.Option(help="Replace OUT if it exists and is not empty.")] = False,
    width: Annotated[int | None, typer.Option(help="Image width in pixels (even); heights keep each aspect.")] = None,
    size_m: Annotated[float | None, typer.Option(help="Diameter of the world's scene, metres (20-200).")] = None,
    fps: Annotated[float | None, typer.Option(help="Video frame rate, frames per second.")] = None,
    gps_sigma_m: Annotated[
        float | None, typer.Option(help="Horizontal GPS drift, standard deviation per axis, metres.")
    ] = None,
    gps_vertical_sigma_m: Annotated[
        float | None, typer.Option(help="Vertical GPS drift, standard deviation, metres.")
    ] = None,
    yaw_sigma_deg: Annotated[
        float | None, typer.Option(help="Compass yaw bias per flight, standard deviation, degrees.")
    ] = None,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="Write the true values (no measurement noise).")] = False,
    jpeg_quality: Annotated[int, typer.Option(help="JPEG quality of the photos (1-95).")] = 92,
    workers: Annotated[int, typer.Option(help="Render processes.", min=1)] = default_workers(),
) -> None:
    """Simulate a DJI Mini 4 Pro capture of a procedural world: the drone's raw files, plus ground truth."""
    from pivot_testbed.synth.capture import write_capture

    config = synth_config(
        preset,
        seed,
        width=width,
        size_m=size_m,
        fps=fps,
        gps_sigma_m=gps_sigma_m,
        gps_vertical_sigma_m=gps_vertical_sigma_m,
        yaw_sigma_deg=yaw_sigma_deg,
        noise=not no_noise,
        jpeg_quality=jpeg_quality,
        workers=workers,
    )
    with synth_progress(config) as progress:
        result = write_capture(config, out, overwrite=overwrite, progress=progress)
    print_capture(result, config)


@contextmanager
def synth_progress(config: SynthConfig) -> Iterator[ProgressCallback]:
    """The rendering bars (a line per trajectory in a log) while `write_capture` runs; yields its callback."""
    with show_progress(console, transient=True, remaining=True) as shown:
        shown.update("frames", 0, config.preset.frame_count, "planning")

        def progress(trajectory: str, done: int, total: int) -> None:
            shown.update("frames", done, total, f"rendering {trajectory}")

        yield progress


def print_capture(result: CaptureResult, config: SynthConfig) -> None:
    t = result.timings
    console.print(
        f"wrote {result.out_dir}: {len(result.trajectories)} trajectories, {result.frame_count} frames "
        f"(preset {config.preset.name}, seed {config.seed}) in {t.total_s:.1f} s "
        f"(render {t.render_s:.1f} s, encode {t.encode_s:.1f} s, write {t.write_s:.1f} s)"
    )
