"""The DJI device adapter: a trajectory folder of DJI photos, or of DJI videos with their telemetry.

Photos (``capture_mode: photos``): every ``*.JPG`` / ``*.JPEG`` is read with `read_photo_metadata` and
the frames are ordered by capture time, then file name. Raw readings: position from the XMP
``drone-dji`` tags or else EXIF GPS (``position_source`` ``xmp`` / ``exif``); ``absolute_altitude_m`` the
XMP ``AbsoluteAltitude``, else the EXIF ``GPSAltitude``; gimbal and flight angles from the XMP
(``attitude_source`` ``xmp:<yaw_source>``); accuracies from the RTK standard deviations when present:
horizontal = sqrt((RtkStdLon^2 + RtkStdLat^2) / 2), the per-axis RMS, so that an isotropic horizontal
covariance diag(h^2, h^2) keeps the trace of diag(lon^2, lat^2); vertical = RtkStdHgt.

Videos (``capture_mode: video_frames``): every ``*.MP4`` / ``*.MOV`` with its sidecar ``.SRT`` (same stem,
any case); one frame per video frame, the telemetry matched by time (`video_telemetry`): the embedded
track through ExifTool when one new enough is installed (`find_exiftool`), the SRT, and the flight logs
of ``AdapterOptions.flight_logs`` where those leave readings missing (all the logs are read once per video
trajectory, so a broken one is an error even where no video needs it). Videos are ordered by their first
frame's time, then file name.

Either way a frame must have a position and the camera attitude that ``yaw_source`` asks for (gimbal
yaw, pitch, roll; for ``flight`` also the aircraft's yaw); both yaws are recorded when known. The one
exception: a photo with no gimbal angle at all (the Phantom 3 Professional and Inspire 1 write no XMP
attitude) is a position-only frame (``attitude_source`` None): its measured pose has an unknown rotation
(`Pose.rotation_unknown`), and the geo-registration uses its position only. A photo with some gimbal angles
but not all is an error, as before.

Upside-down mounts (XMP ``GimbalReverse`` / ``CamReverse`` = 1, e.g. a Matrice's upward gimbal): the gimbal
angles give the optical axis; an upside-down gimbal or camera turns the image 180 degrees about that axis
(its top is then the side the angles call the bottom). Each of the two tags that is 1 is one such half turn,
so exactly one of them gives ``RawReadings.camera_upside_down`` (the measured pose adds 180 degrees of roll),
and both together cancel (a camera that flips its image back on a reversed gimbal). This is the convention
derived from DJI's field descriptions ("whether the gimbal / camera is upside down"); no upward-gimbal photo
with ground truth was available to confirm it.

Timestamps are timezone-aware: the photo's own zone (EXIF ``OffsetTime*``, else the XMP ``CreateDate``'s
offset, `read_photo_metadata`) when it states one, else DJI's zone-less local time gets ``utc_offset_hours``.

The ``capture_device`` key: ``dji`` or any ``dji_<aircraft>`` (``dji_matrice_300``, ``dji_mini_2`` ...),
registered as a family: the DJI formats are read alike, so the key names the aircraft in the metadata
without changing the reader. The photos' EXIF ``Make``/``Model`` are handed on (`TrajectoryFiles.camera`)
and recorded in the scene.

Files: DJI sidecars that carry nothing needed here (``.LRF`` proxies, ``.THM`` thumbnails, ``.DNG`` raw
twins of photos, JPEGs beside videos) and operating-system litter (``.DS_Store``, ``._*``,
``Thumbs.db``) are ``recognised``; anything else not used (a video in a photo trajectory, an SRT
without its video, sub-folders ...) is ``unrecognised``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from datetime import datetime, timedelta, timezone
from pathlib import Path

from pivot_testbed.capture.adapter import AdapterOptions, CapturedFrame, Fallback, TrajectoryFiles
from pivot_testbed.capture.dji.errors import TelemetryError
from pivot_testbed.capture.dji.exiftool import find_exiftool, read_embedded_telemetry
from pivot_testbed.capture.dji.flightlog import read_flight_log
from pivot_testbed.capture.dji.photo import PhotoMetadata, read_photo_metadata
from pivot_testbed.capture.dji.srt import read_srt
from pivot_testbed.capture.dji.video_telemetry import (
    VideoTelemetry,
    embedded_track,
    match_video_telemetry,
    srt_track,
)
from pivot_testbed.capture.image_intrinsics import ImageCameraTags
from pivot_testbed.capture.video import VideoInfo, probe_video
from pivot_testbed.scene.enums import CaptureMode, YawSource
from pivot_testbed.scene.model import RawReadings, TrajectoryMetadata

DJI_DEVICE_FAMILY = "dji"
"""The ``capture_device`` family this adapter is registered under: ``dji`` and every ``dji_<aircraft>``."""

PHOTO_SUFFIXES = frozenset({".jpg", ".jpeg"})
VIDEO_SUFFIXES = frozenset({".mp4", ".mov"})
_SIDECAR_SUFFIXES = frozenset({".lrf", ".thm", ".dng"})
_SYSTEM_NAMES = frozenset({".ds_store", "thumbs.db", "desktop.ini"})


class DjiAdapter:
    """Reads DJI photo and video trajectories (see the module doc)."""

    def __init__(self, name: str) -> None:
        self.name = name

    def read_trajectory(
        self, folder: Path, name: str, metadata: TrajectoryMetadata, options: AdapterOptions
    ) -> TrajectoryFiles:
        """The frames of the trajectory ``name`` in ``folder``, with the files used, recognised or not.

        Raises:
            TelemetryError: a photo, SRT, flight log or embedded track that is unreadable or incomplete,
                or telemetry that does not cover a video or disagrees with its clock (file named).
            ValueError: the folder is missing or has no photo / video, or a video is unreadable.
        """
        folder = Path(folder)
        if not folder.is_dir():
            raise ValueError(f"trajectory {name!r}: {folder} is not a folder")
        entries = sorted(folder.iterdir())
        if metadata.capture_mode is CaptureMode.PHOTOS:
            return _read_photos(folder, name, entries, options)
        return _read_videos(folder, name, entries, options)


# --- photos -------------------------------------------------------------------------------------------


def _read_photos(folder: Path, name: str, entries: Sequence[Path], options: AdapterOptions) -> TrajectoryFiles:
    photos = [path for path in entries if path.is_file() and path.suffix.lower() in PHOTO_SUFFIXES]
    if not photos:
        raise ValueError(f"trajectory {name!r}: no JPG/JPEG photo in {folder}")
    chosen = set(photos)
    others = [path for path in entries if path not in chosen]
    recognised = [path for path in others if _is_sidecar(path)]
    photo_metadata = sorted(
        (read_photo_metadata(path) for path in photos),
        key=lambda meta: (_sort_time(_aware(meta.timestamp, options)), meta.path.name),
    )
    frames = [
        CapturedFrame(source=meta.path, raw=_photo_readings(meta, options), timestamp=_aware(meta.timestamp, options))
        for meta in photo_metadata
    ]
    return TrajectoryFiles(
        frames=frames,
        used=[meta.path for meta in photo_metadata],
        recognised=recognised,
        unrecognised=[path for path in others if path not in recognised],
        camera=camera_tags(photo_metadata[0]),
        fallbacks=_photo_fallbacks(photo_metadata),
    )


def camera_tags(meta: PhotoMetadata) -> ImageCameraTags:
    """The camera tags of one photo, for `intrinsics_from_image`."""
    return ImageCameraTags(
        where=str(meta.path),
        width=meta.width,
        height=meta.height,
        capture_width=meta.capture_width,
        capture_height=meta.capture_height,
        make=meta.make,
        model=meta.model,
        focal_length_mm=meta.focal_length_mm,
        focal_length_35mm_mm=meta.focal_length_35mm_mm,
        dewarp_data=meta.dewarp_data,
        dewarp_flag=meta.dewarp_flag,
        calibrated_focal_length_px=meta.calibrated_focal_length_px,
        calibrated_optical_center_x_px=meta.calibrated_optical_center_x_px,
        calibrated_optical_center_y_px=meta.calibrated_optical_center_y_px,
    )


def _photo_fallbacks(photos: Sequence[PhotoMetadata]) -> list[Fallback]:
    """The photos whose position or altitude came from EXIF GPS for want of the drone-dji XMP tags."""
    out = [
        Fallback("position", "EXIF GPS", "no drone-dji GpsLatitude / GpsLongitude in the XMP", meta.path, 1)
        for meta in photos
        if meta.position_source == "exif"
    ]
    out.extend(
        Fallback("absolute altitude", "EXIF GPSAltitude", "no drone-dji AbsoluteAltitude in the XMP", meta.path, 1)
        for meta in photos
        if meta.absolute_altitude_m is None and meta.gps_altitude_m is not None
    )
    return out


def _photo_readings(meta: PhotoMetadata, options: AdapterOptions) -> RawReadings:
    gimbal = {"GimbalYawDegree": meta.gimbal_yaw_deg, "GimbalPitchDegree": meta.gimbal_pitch_deg,
              "GimbalRollDegree": meta.gimbal_roll_deg}  # fmt: skip
    position_only = all(value is None for value in gimbal.values())
    needed = {} if position_only else dict(gimbal)
    if options.yaw_source is YawSource.FLIGHT and not position_only:
        needed["FlightYawDegree"] = meta.flight_yaw_deg
    missing = [f"drone-dji:{tag}" for tag, value in needed.items() if value is None]
    if missing:
        reason = f"missing, and the camera attitude needs it (yaw_source={options.yaw_source.value})"
        raise TelemetryError(meta.path, "XMP " + ", ".join(missing), reason)
    horizontal = None
    if meta.rtk_std_lon_m is not None and meta.rtk_std_lat_m is not None:
        horizontal = math.sqrt((meta.rtk_std_lon_m**2 + meta.rtk_std_lat_m**2) / 2.0)
    return RawReadings(
        latitude_deg=meta.latitude_deg,
        longitude_deg=meta.longitude_deg,
        absolute_altitude_m=meta.absolute_altitude_m if meta.absolute_altitude_m is not None else meta.gps_altitude_m,
        relative_altitude_m=meta.relative_altitude_m,
        gimbal_yaw_deg=meta.gimbal_yaw_deg,
        gimbal_pitch_deg=meta.gimbal_pitch_deg,
        gimbal_roll_deg=meta.gimbal_roll_deg,
        flight_yaw_deg=meta.flight_yaw_deg,
        flight_pitch_deg=meta.flight_pitch_deg,
        flight_roll_deg=meta.flight_roll_deg,
        horizontal_accuracy_m=horizontal,
        vertical_accuracy_m=meta.rtk_std_hgt_m,
        position_source=meta.position_source,
        attitude_source=None if position_only else f"xmp:{options.yaw_source.value}",
        camera_upside_down=True if bool(meta.gimbal_reverse) != bool(meta.cam_reverse) else None,
    )


# --- videos -------------------------------------------------------------------------------------------


def _read_videos(folder: Path, name: str, entries: Sequence[Path], options: AdapterOptions) -> TrajectoryFiles:
    videos = [path for path in entries if path.is_file() and path.suffix.lower() in VIDEO_SUFFIXES]
    if not videos:
        raise ValueError(f"trajectory {name!r}: no MP4/MOV video in {folder}")
    srts = [path for path in entries if path.is_file() and path.suffix.lower() == ".srt"]
    pairs = [(video, _sidecar_srt(video, srts)) for video in videos]
    exiftool = find_exiftool()
    offset = timedelta(hours=options.utc_offset_hours)
    logs = tuple(read_flight_log(path, utc_offset=offset) for path in options.flight_logs)
    read: list[tuple[VideoInfo, VideoTelemetry, Path | None]] = []
    for video, srt in pairs:
        info = probe_video(video)
        embedded = None if exiftool is None else read_embedded_telemetry(exiftool, video)
        telemetry = match_video_telemetry(
            info,
            None if embedded is None else embedded_track(embedded),
            None if srt is None else srt_track(srt, read_srt(srt), options.utc_offset_hours),
            logs,
            options,
        )
        read.append((info, telemetry, srt))
    read.sort(key=lambda item: (_sort_time(item[1].first_frame_utc), item[0].path.name))
    frames: list[CapturedFrame] = []
    used: dict[Path, None] = {}  # insertion-ordered set: a flight log used by several videos is listed once
    for info, telemetry, srt in read:
        frames.extend(_video_frames(info, telemetry, options))
        used.update((path, None) for path in (info.path, srt, telemetry.flight_log) if path is not None)
    logs_here = {path.resolve() for path in options.flight_logs}
    others = [path for path in entries if path not in used]
    recognised = [
        path
        for path in others
        if _is_sidecar(path) or path.suffix.lower() in PHOTO_SUFFIXES or path.resolve() in logs_here
    ]
    return TrajectoryFiles(
        frames=frames,
        used=list(used),
        recognised=recognised,
        unrecognised=[path for path in others if path not in recognised],
        fallbacks=[note for _, telemetry, _ in read for note in telemetry.fallbacks],
    )


def _sidecar_srt(video: Path, srts: Sequence[Path]) -> Path | None:
    matches = [srt for srt in srts if srt.stem.lower() == video.stem.lower()]
    if len(matches) > 1:
        names = ", ".join(srt.name for srt in matches)
        raise ValueError(f"{video}: more than one SRT sidecar ({names}); keep one")
    return matches[0] if matches else None


def _video_frames(info: VideoInfo, telemetry: VideoTelemetry, options: AdapterOptions) -> list[CapturedFrame]:
    start = telemetry.first_frame_utc
    zone = timezone(timedelta(hours=options.utc_offset_hours))
    return [
        CapturedFrame(
            source=info.path,
            raw=raw,
            timestamp=None if start is None else (start + timedelta(seconds=float(t))).astimezone(zone),
            video_frame_index=index,
            video_time_s=float(t),
        )
        for index, (t, raw) in enumerate(zip(info.frame_times_s, telemetry.readings, strict=True))
    ]


# --- shared -------------------------------------------------------------------------------------------


def _is_sidecar(path: Path) -> bool:
    """A DJI sidecar without anything needed here, or operating-system litter."""
    name = path.name.lower()
    return path.is_file() and (
        path.suffix.lower() in _SIDECAR_SUFFIXES or name in _SYSTEM_NAMES or name.startswith("._")
    )


def _aware(stamp: datetime | None, options: AdapterOptions) -> datetime | None:
    """A naive (device-local) time with the zone ``utc_offset_hours``; an aware one unchanged."""
    if stamp is None or stamp.tzinfo is not None:
        return stamp
    return stamp.replace(tzinfo=timezone(timedelta(hours=options.utc_offset_hours)))


def _sort_time(stamp: datetime | None) -> float:
    """Sort key of a timezone-aware capture time, unknown ones last."""
    return math.inf if stamp is None else stamp.timestamp()
