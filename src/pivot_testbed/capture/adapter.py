"""The device adapter interface: a trajectory's raw files -> frames with timestamps and raw readings.

A new device is one module that implements `DeviceAdapter`, and an `AdapterSpec` naming its `capture_device`
key (the value of that field in `trajectories_metadata.json`) or a family prefix (``dji`` takes ``dji`` and
every ``dji_<aircraft>``, so any DJI aircraft is named as it is without a list to keep up), and its factory as an
import string. The specs are `PROJECT_ADAPTERS` and those other distributions declare in the entry-point group
`pivot_testbed.capture_adapters`; an adapter's module is imported when a key asks for it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Protocol

from pivot_testbed.capture.image_intrinsics import ImageCameraTags
from pivot_testbed.entry_points import (
    PluginError,
    check_import_string,
    entry_point_source,
    entry_point_specs,
    import_object,
)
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


@dataclass(frozen=True)
class AdapterSpec:
    """Which `capture_device` keys an adapter reads, and where its factory is (imported when a key asks for it)."""

    capture_device: str
    factory: str
    """`package.module:attribute`: called with the trajectory's `capture_device` key, returns a `DeviceAdapter`."""
    family: bool = False
    """Also every key `<capture_device>_<name>` (``dji`` takes ``dji_matrice_300``: any aircraft, no list to keep)."""

    def __post_init__(self) -> None:
        if not self.capture_device or (self.family and "_" in self.capture_device):
            raise PluginError(
                f"capture_device must be a non-empty key (a family's without '_'), got {self.capture_device!r}"
            )
        check_import_string(self.factory, f"capture_device {self.capture_device!r}: factory")

    def takes(self, capture_device: str) -> bool:
        if capture_device == self.capture_device:
            return True
        family, separator, rest = capture_device.partition("_")
        return self.family and family == self.capture_device and bool(separator and rest)

    def load(self, capture_device: str) -> DeviceAdapter:
        factory = import_object(self.factory, f"capture_device {self.capture_device!r}: factory")
        adapter: DeviceAdapter = factory(capture_device)
        return adapter


ENTRY_POINT_GROUP = "pivot_testbed.capture_adapters"
"""`[project.entry-points."pivot_testbed.capture_adapters"] KEY = "package.module:SPEC"`: SPEC an `AdapterSpec`."""

PROJECT_ADAPTERS = (
    AdapterSpec("dji", "pivot_testbed.capture.dji.adapter:DjiAdapter", family=True),
    AdapterSpec("generic", "pivot_testbed.capture.generic:GenericAdapter"),
)
"""The adapters this package ships: DJI's formats for every DJI aircraft, and images with a pose CSV."""

_specs: list[AdapterSpec] | None = None


def _found() -> list[AdapterSpec]:
    global _specs
    if _specs is None:
        specs = list(PROJECT_ADAPTERS)
        for entry, spec in entry_point_specs(ENTRY_POINT_GROUP, AdapterSpec):
            if any(s.capture_device == spec.capture_device for s in specs):
                raise PluginError(f"{entry_point_source(entry)}: capture_device {spec.capture_device!r} is taken")
            specs.append(spec)
        _specs = specs
    return _specs


def register_adapter(spec: AdapterSpec) -> None:
    """Add an adapter in this process only (a notebook, a test); an installed package uses the entry point."""
    specs = _found()
    if any(s.capture_device == spec.capture_device for s in specs):
        raise PluginError(f"capture_device {spec.capture_device!r} is already registered")
    specs.append(spec)


def known_devices() -> str:
    """The accepted keys, for messages: the exact ones and each family as `<prefix>` or `<prefix>_<anything>`."""
    specs = _found()
    families = [
        f"{s.capture_device} (or {s.capture_device}_<aircraft>, e.g. {s.capture_device}_matrice_300)"
        for s in specs
        if s.family
    ]
    exact = sorted(s.capture_device for s in specs if not s.family)
    return ", ".join([*sorted(families), *exact]) or "none"


def adapter_for(capture_device: str) -> DeviceAdapter:
    """The adapter for `capture_device` (an exact key before a family's; error naming the known ones)."""
    specs = _found()
    exact = [s for s in specs if s.capture_device == capture_device]
    chosen = exact or [s for s in specs if s.takes(capture_device)]
    if not chosen:
        raise ValueError(f"unknown capture_device {capture_device!r}: known devices are {known_devices()}")
    return chosen[0].load(capture_device)
