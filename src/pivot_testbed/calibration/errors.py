"""The calibration's user-facing error."""

from __future__ import annotations


class CalibrationError(ValueError):
    """A calibration that cannot be done with the given input; the message says why and names the file."""
