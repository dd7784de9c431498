"""A stand-in ExifTool for tests (prints a version for ``-ver``, a prepared JSON otherwise) and such a JSON."""

from __future__ import annotations

import stat
import sys
from pathlib import Path

VIDEO = Path("DJI_20261213101500_0001_D.MP4")


def write_fake_exiftool(folder: Path, version: str, output: str = "[]", exit_status: int = 0) -> Path:
    """An executable ``exiftool`` in ``folder`` that answers ``-ver`` with ``version`` and any other call
    by printing ``output`` (and exiting with ``exit_status``)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "output.json").write_text(output, encoding="utf-8")
    script = folder / "exiftool"
    script.write_text(
        f"#!{sys.executable}\n"
        "import pathlib, sys\n"
        f"if sys.argv[1:] == ['-ver']:\n    print({version!r})\n    sys.exit(0)\n"
        f"sys.stdout.write((pathlib.Path({str(folder)!r}) / 'output.json').read_text(encoding='utf-8'))\n"
        f"sys.stderr.write('fake exiftool says no' if {exit_status} else '')\n"
        f"sys.exit({exit_status})\n",
        encoding="utf-8",
    )
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return script


def mini4pro_json() -> dict[str, object]:
    """Shaped like `exiftool -ee -n -j -g3` on a Mini 4 Pro MP4 (tags of ExifTool's DJI.pm protobuf tables).

    Doc2 has no GPS fix (no coordinates); Doc3 has a level gimbal (protobuf drops GimbalPitch = 0); no sample
    carries GimbalRoll (always 0) or DroneRoll; Doc5 is a debug (dbgi) sample without telemetry tags; Doc10
    is listed first and is the latest sample.
    """

    def sample(t: float, **tags: float) -> dict[str, float]:
        return {"SampleTime": t, "SampleDuration": 0.0333667, "ISO": 100, **tags}

    return {
        "SourceFile": str(VIDEO),
        "Main": {"ExifToolVersion": 13.59, "CreateDate": "2026:12:13 09:15:00", "Duration": 2.0},
        "Doc10": sample(
            0.1001001,
            GPSLatitude=46.5004,
            GPSLongitude=7.2504,
            AbsoluteAltitude=530.4,
            RelativeAltitude=30.4,
            GimbalPitch=-31.0,
            GimbalYaw=-179.0,
            DronePitch=-2.1,
            DroneYaw=-178.0,
        ),
        "Doc1": sample(
            0.0,
            GPSLatitude=46.5001,
            GPSLongitude=7.2501,
            AbsoluteAltitude=530.1,
            RelativeAltitude=30.1,
            GimbalPitch=-30.0,
            GimbalYaw=179.0,
            DronePitch=-2.0,
            DroneYaw=-179.5,
        ),
        "Doc2": sample(
            0.0333667,
            AbsoluteAltitude=530.2,
            RelativeAltitude=30.2,
            GimbalPitch=-30.5,
            GimbalYaw=179.5,
            DronePitch=-2.0,
            DroneYaw=-179.8,
        ),
        "Doc3": sample(
            0.0667334,
            GPSLatitude=46.5003,
            GPSLongitude=7.2503,
            AbsoluteAltitude=530.3,
            RelativeAltitude=30.3,
            GimbalYaw=180.0,
            DroneYaw=179.9,
        ),
        "Doc5": {"SampleTime": 0.0667334, "SampleDuration": 0.0333667},
    }
