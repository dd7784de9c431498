"""Recognises the shipped adapters' trajectory folders (`adapter.PROJECT_ADAPTERS` registers them):

- `DjiAdapter` for the family ``dji``: the key ``dji`` and every ``dji_<aircraft>`` (``dji_drone_mini_4_pro``,
  ``dji_matrice_300``, ``dji_p4_multispectral`` ...): the DJI formats are read alike, so a key names the
  aircraft in the metadata without changing the reader.
- `GenericAdapter` under ``generic`` (images plus ``poses.csv``).

`detect_device` recognises a trajectory folder whose catalogue entry leaves ``capture_device`` out.
"""

from __future__ import annotations

from pathlib import Path

from PIL import ExifTags, Image, UnidentifiedImageError

from pivot_testbed.capture.adapter import known_devices
from pivot_testbed.capture.dji.adapter import DJI_DEVICE_FAMILY, PHOTO_SUFFIXES
from pivot_testbed.capture.generic import GENERIC_DEVICE, POSES_CSV


def _exif_make(path: Path) -> str | None:
    try:
        with Image.open(path) as image:
            make = image.getexif().get(ExifTags.Base.Make)
    except (OSError, UnidentifiedImageError):
        return None
    return make.replace("\x00", "").strip() if isinstance(make, str) else None


def detect_device(folder: Path, name: str) -> str:
    """The ``capture_device`` of a trajectory folder whose catalogue entry has none.

    ``generic`` when the folder has a ``poses.csv``; ``dji`` when its first photo's EXIF ``Make`` is DJI, or
    it holds a DJI ``.SRT`` telemetry sidecar. Anything else is a ValueError naming the trajectory and the
    keys to choose from: the device is never assumed.
    """
    entries = sorted(p for p in folder.iterdir() if p.is_file()) if folder.is_dir() else []
    if any(p.name == POSES_CSV for p in entries):
        return GENERIC_DEVICE
    photos = [p for p in entries if p.suffix.lower() in PHOTO_SUFFIXES]
    make = _exif_make(photos[0]) if photos else None
    if (make or "").upper().startswith("DJI") or any(p.suffix.lower() == ".srt" for p in entries):
        return DJI_DEVICE_FAMILY
    found = f"EXIF Make {make!r}" if make else "no DJI photo, SRT or poses.csv"
    raise ValueError(
        f"trajectory {name!r}: trajectories_metadata.json gives no capture_device and the files do not tell "
        f"({found} in {folder}); set capture_device to one of: {known_devices()}"
    )
