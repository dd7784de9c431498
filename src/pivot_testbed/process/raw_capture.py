"""The raw capture folder as PIVOT v1 users have it.

    RAW/trajectories_metadata.json        the v1 catalogue (+ capture_device)
    RAW/*_calibration.json                physical calibrations, v1 format and names
    RAW/<trajectory>/...                  photos, or videos with their DJI sidecars
    RAW/flight_logs/*.csv                 flight logs (optional; attitude for consumer SRTs)

Anything else at the top level is listed in one warning.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pivot_testbed.compat.v1_calibration import find_v1_calibration, read_v1_calibration
from pivot_testbed.compat.v1_metadata import METADATA_FILE, read_v1_metadata
from pivot_testbed.scene.model import Intrinsics, TrajectoryMetadata

FLIGHT_LOG_DIR = "flight_logs"
GROUND_TRUTH_FILE = "ground_truth.json"


@dataclass(frozen=True)
class RawTrajectory:
    name: str
    folder: Path
    metadata: TrajectoryMetadata
    calibration_file: Path


@dataclass(frozen=True)
class RawCapture:
    root: Path
    trajectories: list[RawTrajectory]
    flight_logs: tuple[Path, ...]
    unrecognised: list[Path]


def read_raw_capture(root: Path, calibration_files: dict[str, Path] | None = None) -> RawCapture:
    """Check the folder against its catalogue; every mismatch is an error naming the folder or entry."""
    if not root.is_dir():
        raise NotADirectoryError(f"{root}: not a folder (expected a raw capture folder)")
    catalogue = read_v1_metadata(root / METADATA_FILE)
    folders = {p.name: p for p in root.iterdir() if p.is_dir() and p.name != FLIGHT_LOG_DIR}
    missing = [name for name in catalogue if name not in folders]
    if missing:
        raise ValueError(f"{root}: trajectories in {METADATA_FILE} without a folder: {', '.join(missing)}")
    extra = sorted(name for name in folders if name not in catalogue and not name.startswith("."))
    if extra:
        raise ValueError(f"{root}: folders without an entry in {METADATA_FILE}: {', '.join(extra)}")
    explicit = calibration_files or {}
    unknown = sorted(set(explicit) - set(catalogue))
    if unknown:
        raise ValueError(f"calibration given for unknown trajectories: {', '.join(unknown)}")
    trajectories = []
    for name, metadata in catalogue.items():
        calibration = explicit.get(name) or find_v1_calibration(
            root, metadata.capture_mode, metadata.aspect_ratio, metadata.lens_type
        )
        trajectories.append(RawTrajectory(name, folders[name], metadata, calibration))
    logs_dir = root / FLIGHT_LOG_DIR
    logs = tuple(sorted(logs_dir.glob("*.csv"))) if logs_dir.is_dir() else ()
    known_files = {METADATA_FILE, GROUND_TRUTH_FILE}
    unrecognised = sorted(
        p
        for p in root.iterdir()
        if p.is_file()
        and p.name not in known_files
        and not p.name.endswith("_calibration.json")
        and not p.name.startswith(".")
    )
    return RawCapture(root, trajectories, logs, unrecognised)


def load_calibration(trajectory: RawTrajectory, image_size: tuple[int, int]) -> Intrinsics:
    """The trajectory's calibration, checked against the size of its images (width, height)."""
    intrinsics = read_v1_calibration(trajectory.calibration_file)
    if (intrinsics.width, intrinsics.height) != image_size:
        raise ValueError(
            f"{trajectory.calibration_file}: calibration is {intrinsics.width}x{intrinsics.height} but the "
            f"images of trajectory {trajectory.name!r} are {image_size[0]}x{image_size[1]}"
        )
    return intrinsics
