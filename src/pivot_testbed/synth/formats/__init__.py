"""Writers of real DJI file formats for the simulator: tagged JPEG photos, SRT telemetry, flight-log CSV.

Each writes atomically and produces files that `pivot_testbed.capture.dji` and the usual tools
(Pillow, ExifTool, SRT viewers, flight-log viewers) read as if a DJI aircraft had written them.
"""

from pivot_testbed.synth.formats.dji_flightlog import FlightLogRow, write_flight_log
from pivot_testbed.synth.formats.dji_jpeg import PhotoTags, dji_photo_name, write_dji_jpeg
from pivot_testbed.synth.formats.dji_srt import SrtFrame, write_srt

__all__ = [
    "FlightLogRow",
    "PhotoTags",
    "SrtFrame",
    "dji_photo_name",
    "write_dji_jpeg",
    "write_flight_log",
    "write_srt",
]
