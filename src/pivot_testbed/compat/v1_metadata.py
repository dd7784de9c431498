"""Read and write the PIVOT v1 trajectory catalogue, `trajectories_metadata.json`.

The file maps each trajectory name to its metadata: `mandatory_level`, `motion_type`, `altitude_band`,
`path_closed`, `camera_direction`, `lens_type`, `res` ([width, height] in pixels), `aspect_ratio`,
`capture_mode`, and, in later v1 revisions, `capture_device` (left out: recognised from the files when the
capture is processed, `capture.adapter.detect_device`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ValidationError

from pivot_testbed import jsonio
from pivot_testbed.fsutil import atomic_write_text
from pivot_testbed.scene.io import format_validation_error
from pivot_testbed.scene.model import TrajectoryMetadata

METADATA_FILE = "trajectories_metadata.json"


def metadata_from_v1(name: str, entry: Any, path: Path) -> TrajectoryMetadata:
    """One catalogue entry as `TrajectoryMetadata`; errors name the file, the trajectory and the field."""
    if not isinstance(entry, dict):
        raise ValueError(f"{path}: trajectory {name!r}: expected an object of metadata fields")
    fields = dict(entry)
    if "res" in fields:
        fields["resolution"] = fields.pop("res")
    try:
        return TrajectoryMetadata.model_validate(fields)
    except ValidationError as error:
        problems = "; ".join(format_validation_error(error))
        raise ValueError(f"{path}: trajectory {name!r}: {problems}") from None


def read_v1_metadata(path: Path) -> dict[str, TrajectoryMetadata]:
    """The catalogue in file order."""
    try:
        document = jsonio.read_json(path)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: missing (a raw capture folder needs a {METADATA_FILE})") from None
    if not isinstance(document, dict) or not document:
        raise ValueError(f"{path}: expected an object mapping trajectory names to their metadata")
    return {name: metadata_from_v1(name, entry, path) for name, entry in document.items()}


def v1_entry(metadata: TrajectoryMetadata) -> dict[str, Any]:
    fields = metadata.model_dump(mode="json", exclude_none=True)
    fields["res"] = list(fields.pop("resolution"))
    return fields


def write_v1_metadata(path: Path, catalogue: dict[str, TrajectoryMetadata]) -> None:
    """Write the catalogue atomically, in the v1 layout (with `capture_device`)."""
    atomic_write_text(
        path, jsonio.dumps({name: v1_entry(m) for name, m in catalogue.items()}, str(path), indent=4) + "\n"
    )
