"""Synthetic captures of N frames from the `full` preset's world, for the scaling benchmarks (issue 22).

Every trajectory of the v1 catalogue (the `full` preset: 25 trajectories, 2,350 frames) is kept, each with
its share of N frames (at least 2; a panorama whole rows of 8), and the frame rate and photo interval are
scaled by the same factor, so the flights take as long as the full preset's (the GPS drift, correlated in
time, is the same) and only the frame spacing changes. Images are 640 pixels wide (the `demo` preset's
width) to fit two shared cores; the world (its 60 m size and seed) is the full preset's.

    .venv/bin/python benchmarks/scaling_captures.py WORK 250 500 1000   # writes WORK/capture-<N>, skips done ones
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

from pivot_testbed.synth.presets import Preset, SynthConfig, TrajectoryRequest, get_preset
from pivot_testbed.synth.trajectories import CATALOGUE, PANORAMA_YAW_STEPS

WIDTH_PX = 640
"""Image width of the scaling captures (the demo preset's)."""


def _scaled_frames(name: str, frames: int, factor: float) -> int:
    """A trajectory's share: at least 2 frames; a panorama's whole rows of `PANORAMA_YAW_STEPS` photos."""
    if CATALOGUE[name].motion_type.value == "panorama_360":
        return max(1, round(frames * factor / PANORAMA_YAW_STEPS)) * PANORAMA_YAW_STEPS
    return max(2, round(frames * factor))


def scaled_preset(frames: int) -> Preset:
    """The `full` preset with about `frames` frames in all, flights as long as the full preset's."""
    full = get_preset("full")
    if frames < 2 * len(full.trajectories):
        raise ValueError(f"frames must be >= {2 * len(full.trajectories)} (2 per trajectory), got {frames}")
    factor = frames / full.frame_count
    requests = tuple(TrajectoryRequest(t.name, _scaled_frames(t.name, t.frames, factor)) for t in full.trajectories)
    return replace(
        full,
        name=f"full-{frames}",
        width=WIDTH_PX,
        video_fps=full.video_fps * factor,
        photo_interval_s=full.photo_interval_s / factor,
        trajectories=requests,
    )


def capture_dir(work: Path, frames: int) -> Path:
    return work / f"capture-{frames}"


def ensure_capture(work: Path, frames: int) -> Path:
    """WORK/capture-<frames>, rendered unless its ground truth is already there."""
    from pivot_testbed.synth.capture import write_capture

    out = capture_dir(work, frames)
    if not (out / "ground_truth.json").is_file():
        write_capture(SynthConfig(preset=scaled_preset(frames)), out, overwrite=True)
    return out


def main() -> None:
    work = Path(sys.argv[1])
    for frames in sorted(int(n) for n in sys.argv[2:]):
        out = ensure_capture(work, frames)
        print(f"{out}: {scaled_preset(frames).frame_count} frames", flush=True)


if __name__ == "__main__":
    main()
