"""Readers of DJI capture metadata: photo EXIF/XMP, video SRT telemetry, flight-log CSV.

Pure parsing into typed frozen records, in DJI's own units and conventions (degrees, metres, seconds;
yaw clockwise from north, pitch -90 = nadir). Turning them into poses and scenes happens elsewhere.
"""

from pivot_testbed.capture.dji.errors import TelemetryError
from pivot_testbed.capture.dji.flightlog import REQUIRED_COLUMNS, FlightLog, FlightLogSamples, read_flight_log
from pivot_testbed.capture.dji.photo import PhotoMetadata, PositionSource, read_photo_metadata
from pivot_testbed.capture.dji.srt import SrtCue, read_srt

__all__ = [
    "REQUIRED_COLUMNS",
    "FlightLog",
    "FlightLogSamples",
    "PhotoMetadata",
    "PositionSource",
    "SrtCue",
    "TelemetryError",
    "read_flight_log",
    "read_photo_metadata",
    "read_srt",
]
