"""Keep COLMAP's glog quiet and out of /tmp (it writes log files there by default)."""

from __future__ import annotations

import pycolmap


def quiet_colmap() -> None:
    """Send COLMAP's log to stderr (no files), warnings and errors only."""
    pycolmap.logging.logtostderr = True
    pycolmap.logging.minloglevel = 2
