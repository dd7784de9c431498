"""Presets of the simulator (`tiny`, `demo`, `full`) and the configuration of one synthetic capture.

Image sizes follow the v1 catalogue scaled to the preset's width, aspect ratio kept (16:9 video and
scattered photos, 4:3 panoramas): `tiny` 320x180 / 320x240, `demo` 640x360 / 640x480, `full`
960x540 / 960x720.

Video frame rate. The processing stage keeps a video frame when the camera moved >= 0.3 m or turned
>= 10 degrees since the last kept one, so a preset's frame rate is chosen low enough that every frame
passes and the frame counts below are the counts that survive: `tiny` and `demo` film at 1 frame per
second (each frame 1.5-15 m or >= 10 degrees from the last), `full` at 2 frames per second (each frame
>= 0.5 m from the last). The drone's speed follows from the path length and the frame count.

- `tiny` (tests): a 40 m world, 4 trajectories, 60 frames: inward orbits mid and high, a forward
  low traversal (wide lens) and mid scattered photos. (At 320x180 a low orbit of 15-20 degree steps
  registers only in part in COLMAP: grazing, band-limited ground and occlusions; mid and high do.)
- `demo` (`make demo`): a 60 m world, 9 trajectories, 248 frames: the inward orbits and low
  traversals a BM1 split trains on, and unseen types: an outward orbit, the traverse loop, the
  bird's-eye orbit, scattered photos and a panorama station.
- `full`: a 60 m world, the whole v1 catalogue (25 trajectories, about 2,350 frames).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from datetime import datetime
from enum import StrEnum
from types import MappingProxyType

from pivot_testbed.scene.model import GeodeticOrigin
from pivot_testbed.synth.render import RenderOptions
from pivot_testbed.synth.sensors import CalibrationErrorModel, NoiseModel
from pivot_testbed.synth.trajectories import CATALOGUE, Timing


class PresetName(StrEnum):
    TINY = "tiny"
    DEMO = "demo"
    FULL = "full"


@dataclass(frozen=True)
class TrajectoryRequest:
    """One trajectory of a preset: a catalogue name and its number of shots (video frames or photos)."""

    name: str
    frames: int

    def __post_init__(self) -> None:
        if self.name not in CATALOGUE:
            raise ValueError(f"unknown trajectory {self.name!r}; the v1 catalogue has: {', '.join(CATALOGUE)}")
        if self.frames < 2:
            raise ValueError(f"{self.name}: at least 2 frames are needed, got {self.frames}")


@dataclass(frozen=True)
class Preset:
    """What a synthetic capture contains: the world size, image width, timing and trajectories."""

    name: str
    size_m: float
    """Diameter of the world's scene of interest (metres)."""
    width: int
    """Width of every image (pixels); heights follow each trajectory's aspect ratio."""
    video_fps: float
    """Video frame rate (frames per second)."""
    trajectories: tuple[TrajectoryRequest, ...]
    photo_interval_s: float = 3.0
    """Time between two still photos of a trajectory (seconds)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.size_m) and 20.0 <= self.size_m <= 200.0):
            raise ValueError(f"size_m must be between 20 and 200 m, got {self.size_m}")
        if self.width < 64 or self.width > 3840 or self.width % 2:
            raise ValueError(f"width must be an even number of pixels in [64, 3840], got {self.width}")
        Timing(self.video_fps, self.photo_interval_s)
        names = [t.name for t in self.trajectories]
        if not names or len(set(names)) != len(names):
            raise ValueError(f"a preset needs at least one trajectory and no name twice, got {names}")

    @property
    def timing(self) -> Timing:
        return Timing(self.video_fps, self.photo_interval_s)

    @property
    def frame_count(self) -> int:
        return sum(t.frames for t in self.trajectories)


def _requests(*pairs: tuple[str, int]) -> tuple[TrajectoryRequest, ...]:
    return tuple(TrajectoryRequest(name, frames) for name, frames in pairs)


def _full_frames(name: str) -> int:
    motion = CATALOGUE[name].motion_type.value
    if motion == "panorama_360":
        return 24
    if motion == "scattered":
        return 40
    return 60 if motion.startswith("vertical") else 120


PRESETS = MappingProxyType(
    {
        PresetName.TINY: Preset(
            name="tiny",
            size_m=40.0,
            width=320,
            video_fps=1.0,
            trajectories=_requests(
                ("orbit_inward_mid", 18),
                ("orbit_inward_high", 14),
                ("traversal_forward_low", 14),
                ("scattered_mid", 14),
            ),
        ),
        PresetName.DEMO: Preset(
            name="demo",
            size_m=60.0,
            width=640,
            video_fps=1.0,
            trajectories=_requests(
                ("orbit_inward_low", 40),
                ("orbit_inward_mid", 32),
                ("traversal_forward_low", 28),
                ("traversal_backward_low", 24),
                ("orbit_outward_low", 28),
                ("traverse_loop_low", 32),
                ("bev_orbit_area", 24),
                ("scattered_low", 24),
                ("panorama_360_station_a", 16),
            ),
        ),
        PresetName.FULL: Preset(
            name="full",
            size_m=60.0,
            width=960,
            video_fps=2.0,
            trajectories=tuple(TrajectoryRequest(name, _full_frames(name)) for name in CATALOGUE),
        ),
    }
)


def get_preset(name: str) -> Preset:
    """The preset called `name` (`tiny`, `demo` or `full`)."""
    try:
        return PRESETS[PresetName(name)]
    except ValueError:
        raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(p.value for p in PresetName)}") from None


def default_workers() -> int:
    """Render processes: one per core, at most 2 (the machines this runs on have 2)."""
    return max(1, min(2, os.cpu_count() or 1))


@dataclass(frozen=True)
class SynthConfig:
    """Everything that decides a synthetic capture's bytes (all but `workers`, which only sets the speed)."""

    preset: Preset
    seed: int = 0
    """Seed of the world, the trajectory placements, the calibration errors and the noise."""
    noise: NoiseModel = field(default_factory=NoiseModel)
    calibration_error: CalibrationErrorModel = field(default_factory=CalibrationErrorModel)
    origin: GeodeticOrigin = field(
        default_factory=lambda: GeodeticOrigin(latitude_deg=46.5197, longitude_deg=6.5668, height_m=425.0)
    )
    """Geodetic point of the world's ENU origin (the scene centre on the ground), WGS84, ellipsoidal height."""
    start_time: datetime = datetime(2026, 6, 15, 10, 0, 0)
    """Local (naive) time the first flight's log starts."""
    utc_offset_minutes: int = 0
    """Local time minus UTC; MP4 `creation_time` is UTC, SRT / EXIF / flight-log times are local."""
    jpeg_quality: int = 92
    """Quality of the still photos (Pillow's 1-95 scale)."""
    video_crf: int = 18
    """H.264 constant rate factor of the videos (0 = lossless, 51 = worst)."""
    render: RenderOptions = field(default_factory=RenderOptions)
    workers: int = field(default_factory=default_workers, compare=False)
    """Render processes (1 = render in this process)."""

    def __post_init__(self) -> None:
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        if not 1 <= self.jpeg_quality <= 95:
            raise ValueError(f"jpeg_quality must be in 1..95, got {self.jpeg_quality}")
        if not 0 <= self.video_crf <= 51:
            raise ValueError(f"video_crf must be in 0..51, got {self.video_crf}")
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.start_time.tzinfo is not None:
            raise ValueError("start_time must be naive local time (the offset goes in utc_offset_minutes)")
