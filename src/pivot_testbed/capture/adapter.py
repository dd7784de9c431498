"""The device adapter interface: a trajectory's raw files -> frames with timestamps and raw readings.

A new device is one module that implements `DeviceAdapter` and registers itself under its
`capture_device` key (the value of that field in `trajectories_metadata.json`), or under a family prefix
(`register_adapter_family`: ``dji`` takes ``dji`` and every ``dji_<aircraft>``, so any DJI aircraft is
named as it is without a list to keep up).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Protocol

from pivot_testbed.capture.image_intrinsics import ImageCameraTags
from pivot_testbed.scene.enums import YawSource
from pivot_testbed.scene.model import GeodeticOrigin, RawReadings, TrajectoryMetadata


@dataclass(frozen=True)
class CapturedFrame:
    """One frame a device adapter found, before anything is sampled or written.

    For a photo, `source` is the image file and `video_frame_index` is None. For a video, there is
    one CapturedFrame per decoded video frame: `source` is the video file, `video_frame_index` the
    frame number (0-based, decode order = presentation order) and `video_time_s` its presentation
    time from the start of the video; the raw readings are the telemetry interpolated to that time.
    """

    source: Path
    raw: RawReadings
    timestamp: datetime | None = None
    video_frame_index: int | None = None
    video_time_s: float | None = None


@dataclass(frozen=True)
class AdapterOptions:
    yaw_source: YawSource = YawSource.GIMBAL
    """Which yaw orients the camera (recorded in the scene)."""
    max_clock_offset_s: float = 2.0
    """Largest accepted disagreement between the clocks of a video, its telemetry and a flight log."""
    utc_offset_hours: float = 0.0
    """Offset of the device's local clock from UTC (DJI writes local time without a zone)."""
    flight_logs: tuple[Path, ...] = field(default_factory=tuple)
    """Flight log CSVs that may cover the trajectory's videos (attitude for consumer SRTs)."""


@dataclass(frozen=True)
class TrajectoryFiles:
    """What an adapter read from a trajectory folder: its frames and the files it used or ignored."""

    frames: list[CapturedFrame]
    used: list[Path]
    """Files that contributed (images, videos, telemetry)."""
    recognised: list[Path]
    """Files the device writes that carry nothing needed here (e.g. DJI .LRF proxies, thumbnails)."""
    unrecognised: list[Path]
    """Files the adapter does not know; listed in one warning by the caller."""
    camera: ImageCameraTags | None = None
    """The camera tags of the trajectory's first image (EXIF make and model, focal lengths, DJI calibration),
    for the intrinsics when no calibration file is given; None where the files carry none (videos)."""
    origin: GeodeticOrigin | None = None
    """A scene origin the files state (the generic CSV's local ENU origin), kept as the scene's origin."""
    fallbacks: list[Fallback] = field(default_factory=list)
    """Readings taken from a later source than the first one tried (an SRT missing, so positions from the flight
    log; EXIF GPS for want of the XMP position); said once by the caller (`describe_fallbacks`), while each
    frame records its sources (`RawReadings.position_source`, `attitude_source`)."""


@dataclass(frozen=True)
class Fallback:
    """Some frames of one file took a group of readings from a later source than the first one tried."""

    readings: str
    """What was taken: `position`, `gimbal attitude`, `absolute altitude` ..."""
    source: str
    """Where from: `the flight log`, `the SRT`, `EXIF GPS` ..."""
    reason: str
    """Why not from the first source: `no SRT beside the video`, `the SRT has none` ..."""
    file: Path
    frames: int


def describe_fallbacks(fallbacks: Sequence[tuple[str, Fallback]], shown: int = 3) -> str | None:
    """One line for (trajectory, fallback) pairs, grouped by what, where from and why; None for none."""
    groups: dict[tuple[str, str, str], list[tuple[str, Fallback]]] = {}
    for trajectory, fallback in fallbacks:
        groups.setdefault((fallback.readings, fallback.source, fallback.reason), []).append((trajectory, fallback))
    if not groups:
        return None
    parts = []
    for (readings, source, reason), members in groups.items():
        files = ", ".join(f"{t}/{f.file.name}" for t, f in members[:shown]) + (" ..." if len(members) > shown else "")
        frames = sum(f.frames for _, f in members)
        parts.append(f"{readings} from {source} ({reason}) for {frames} frame(s) of {len(members)} file(s): {files}")
    return "readings from a fallback source (recorded per frame as position_source / attitude_source): " + "; ".join(
        parts
    )


class DeviceAdapter(Protocol):
    """Reads one trajectory's folder of raw files into frames."""

    name: str

    def read_trajectory(
        self, folder: Path, name: str, metadata: TrajectoryMetadata, options: AdapterOptions
    ) -> TrajectoryFiles: ...


_ADAPTERS: dict[str, Callable[[], DeviceAdapter]] = {}
_FAMILIES: dict[str, Callable[[str], DeviceAdapter]] = {}


def register_adapter(capture_device: str, factory: Callable[[], DeviceAdapter]) -> None:
    _ADAPTERS[capture_device] = factory


def register_adapter_family(prefix: str, factory: Callable[[str], DeviceAdapter]) -> None:
    """Register `factory(key)` for the key `prefix` itself and every key `<prefix>_<name>`."""
    _FAMILIES[prefix] = factory


def known_devices() -> str:
    """The accepted keys, for messages: the exact ones and each family as `<prefix>` or `<prefix>_<anything>`."""
    from pivot_testbed.capture import builtin_adapters  # noqa: F401  (registers the shipped adapters)

    families = [f"{prefix} (or {prefix}_<aircraft>, e.g. {prefix}_matrice_300)" for prefix in sorted(_FAMILIES)]
    return ", ".join([*families, *sorted(_ADAPTERS)]) or "none"


def adapter_for(capture_device: str) -> DeviceAdapter:
    """The adapter registered for `capture_device` (error naming the known ones)."""
    from pivot_testbed.capture import builtin_adapters  # noqa: F401  (registers the shipped adapters)

    if capture_device in _ADAPTERS:
        return _ADAPTERS[capture_device]()
    family, separator, rest = capture_device.partition("_")
    if family in _FAMILIES and (not separator or rest):
        return _FAMILIES[family](capture_device)
    raise ValueError(f"unknown capture_device {capture_device!r}: known devices are {known_devices()}")
