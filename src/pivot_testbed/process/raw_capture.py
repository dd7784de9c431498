"""The raw capture folder as PIVOT v1 users have it.

    RAW/trajectories_metadata.json        the v1 catalogue (+ capture_device)
    RAW/*_calibration.json                physical calibrations, v1 format and names
    RAW/<trajectory>/...                  photos, or videos with their DJI sidecars
    RAW/flight_logs/*.csv                 flight logs (optional; attitude for consumer SRTs)

Anything else at the top level is listed in one warning. `read_raw_capture` checks the folder against
its catalogue and reports every problem it finds in one error, not the first one per run.

Calibration, per trajectory: the `--calibration TRAJECTORY=FILE` given, else the v1-named file in the
folder, else (photos) the images' own tags (`capture.image_intrinsics`); a calibration stated at another
size of the same aspect ratio is rescaled to the images (`rescale_intrinsics`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pivot_testbed.capture.adapter import adapter_for
from pivot_testbed.capture.builtin_adapters import detect_device
from pivot_testbed.capture.image_intrinsics import ImageIntrinsics, rescale_intrinsics
from pivot_testbed.compat.v1_calibration import find_v1_calibration, read_v1_calibration
from pivot_testbed.compat.v1_metadata import METADATA_FILE, read_v1_metadata
from pivot_testbed.scene.enums import CalibrationSource
from pivot_testbed.scene.model import CameraRecord, Intrinsics, TrajectoryMetadata

FLIGHT_LOG_DIR = "flight_logs"
GROUND_TRUTH_FILE = "ground_truth.json"


@dataclass(frozen=True)
class RawTrajectory:
    name: str
    folder: Path
    metadata: TrajectoryMetadata
    """The catalogue entry, with `capture_device` filled in (`detect_device`) where the entry had none."""
    calibration_file: Path | None
    calibration_missing: str | None = None
    """Why no calibration file was found (the error to raise if the images carry no intrinsics either)."""


@dataclass(frozen=True)
class RawCapture:
    root: Path
    trajectories: list[RawTrajectory]
    flight_logs: tuple[Path, ...]
    unrecognised: list[Path]


def read_raw_capture(root: Path, calibration_files: dict[str, Path] | None = None) -> RawCapture:
    """Check the folder against its catalogue; every mismatch is named (folder, entry, file), all in one error."""
    if not root.is_dir():
        raise NotADirectoryError(f"{root}: not a folder (expected a raw capture folder)")
    catalogue = read_v1_metadata(root / METADATA_FILE)
    folders = {p.name: p for p in root.iterdir() if p.is_dir() and p.name != FLIGHT_LOG_DIR}
    problems: list[str] = []
    missing = [name for name in catalogue if name not in folders]
    if missing:
        problems.append(f"trajectories in {METADATA_FILE} without a folder: {', '.join(missing)}")
    extra = sorted(name for name in folders if name not in catalogue and not name.startswith("."))
    if extra:
        problems.append(f"folders without an entry in {METADATA_FILE}: {', '.join(extra)}")
    explicit = calibration_files or {}
    unknown = sorted(set(explicit) - set(catalogue))
    if unknown:
        problems.append(f"calibration given for unknown trajectories: {', '.join(unknown)}")
    for name, path in sorted(explicit.items()):
        if name in catalogue and not path.is_file():
            problems.append(f"--calibration {name}={path}: no such file")
    trajectories = []
    for name, metadata in catalogue.items():
        if name not in folders:
            continue
        try:
            if metadata.capture_device is None:
                metadata = metadata.model_copy(update={"capture_device": detect_device(folders[name], name)})
            else:
                adapter_for(metadata.capture_device)
        except ValueError as error:
            problems.append(str(error) if metadata.capture_device is None else f"trajectory {name!r}: {error}")
            continue
        calibration, why = explicit.get(name), None
        if calibration is None:
            try:
                calibration = find_v1_calibration(
                    root, metadata.capture_mode, metadata.aspect_ratio, metadata.lens_type
                )
            except FileNotFoundError as error:
                why = f"trajectory {name!r}: {error}"
        trajectories.append(RawTrajectory(name, folders[name], metadata, calibration, why))
    if problems:
        noun = "problem" if len(problems) == 1 else "problems"
        listing = "".join(f"\n  {problem}" for problem in problems)
        raise ValueError(f"{root}: {len(problems)} {noun} with the raw capture folder:{listing}")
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


def load_calibration(
    trajectory: RawTrajectory, image_size: tuple[int, int], from_image: ImageIntrinsics | None = None
) -> tuple[Intrinsics, CameraRecord]:
    """The trajectory's calibrated intrinsics at the size of its images (width, height), and their source.

    The calibration file when there is one (rescaled from another size of the same aspect ratio), else the
    intrinsics the images' tags give (`from_image`); with neither, FileNotFoundError saying how to give one.
    The returned record has no EXIF make / model (the caller adds them).
    """
    if trajectory.calibration_file is None:
        if from_image is None:
            raise FileNotFoundError(
                f"{trajectory.calibration_missing}; the images of trajectory {trajectory.name!r} carry no "
                "intrinsics either (no DJI DewarpData or CalibratedFocalLength, no EXIF focal length with a "
                "known sensor or 35 mm equivalent)"
            )
        intrinsics = rescale_intrinsics(from_image.intrinsics, image_size, f"trajectory {trajectory.name!r}")
        return intrinsics, CameraRecord(calibration_source=from_image.source)
    stated = read_v1_calibration(trajectory.calibration_file)
    intrinsics = rescale_intrinsics(
        stated, image_size, f"{trajectory.calibration_file} (trajectory {trajectory.name!r})"
    )
    record = CameraRecord(
        calibration_source=CalibrationSource.FILE,
        calibration_file=trajectory.calibration_file.name,
        calibration_size=None if intrinsics is stated else (stated.width, stated.height),
    )
    return intrinsics, record
