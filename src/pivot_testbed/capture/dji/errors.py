"""The one exception the DJI readers raise for a file they cannot trust."""

from __future__ import annotations

import os
from pathlib import Path


class TelemetryError(ValueError):
    """A DJI metadata file (photo, SRT, flight log) is unreadable, incomplete or malformed.

    Attributes:
        path: the file.
        field: the tag, column or item that failed (``"GPS"``, ``"OSD.yaw"``, ``"cue"`` ...).
        line: 1-based line (SRT) or CSV line (flight log, header = line 1); None for photos.
        reason: what is wrong, without the location.
    """

    def __init__(self, path: str | os.PathLike[str], field: str, reason: str, line: int | None = None):
        self.path = Path(path)
        self.field = field
        self.line = line
        self.reason = reason
        where = f"{self.path}" if line is None else f"{self.path}:{line}"
        super().__init__(f"{where}: {field}: {reason}")
