"""Per-frame telemetry of a DJI video: its telemetry sources matched to the frames by time.

Sources, in order of preference for each group of readings (position; gimbal attitude; aircraft
attitude), frame by frame: the MP4's embedded track (`embedded_track`, read through ExifTool), the
sidecar SRT (`srt_track`), and a flight log. A frame takes a group from the first source that has all
of it (latitude and longitude for the position; yaw, pitch and roll for an attitude).

Time. A frame's time ``t`` is its presentation time from the first frame (`VideoInfo.frame_times_s`).
SRT cue i and embedded sample i hold over ``[start_s, end_s)`` of that timeline; a frame takes the
sample whose span holds it, interpolated towards the next sample (positions and altitudes linearly,
angles on the circle, the shorter way round); a frame in the last span takes the last sample. Cue times
are whole milliseconds, so the spans are shifted back by half a millisecond when frames are assigned.
Frames before the first sample are covered by it when they lie within one sample duration of it (the
Mavic Pro's SRT starts at 1 s). Any other frame outside every span is an error.

Clocks. The SRT's date lines (aircraft-local time, ``utc_offset_hours`` from UTC) put the video's first
frame on the UTC clock (the median over the cues of date minus cue start). The MP4's ``creation_time``
must agree with it within ``max_clock_offset_s``, as the video's start or as its end (DJI models differ:
ExifTool's DJI reader takes it as the end for the SRT generation without date lines). Without SRT dates,
``creation_time`` is the clock: the end of the video when there is an SRT (that generation), the start
otherwise. A flight log (absolute UTC times) is used only when the video's own sources leave a group
missing; it must cover the video's span, and when it flags recording (``CUSTOM.isVideo``) the video must
lie within one recording run, within ``max_clock_offset_s``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.capture.adapter import AdapterOptions, Fallback
from pivot_testbed.capture.dji.errors import TelemetryError
from pivot_testbed.capture.dji.exiftool import EmbeddedTelemetry
from pivot_testbed.capture.dji.flightlog import FlightLog
from pivot_testbed.capture.dji.srt import SrtCue
from pivot_testbed.capture.video import VideoInfo
from pivot_testbed.geometry.rotations import wrap_deg
from pivot_testbed.scene.enums import YawSource
from pivot_testbed.scene.model import RawReadings

FloatArray = NDArray[np.float64]

POSITION_FIELDS = ("latitude_deg", "longitude_deg", "absolute_altitude_m", "relative_altitude_m")
GIMBAL_FIELDS = ("gimbal_yaw_deg", "gimbal_pitch_deg", "gimbal_roll_deg")
FLIGHT_FIELDS = ("flight_yaw_deg", "flight_pitch_deg", "flight_roll_deg")
FIELDS = POSITION_FIELDS + GIMBAL_FIELDS + FLIGHT_FIELDS
_GROUPS = {"position": POSITION_FIELDS, "gimbal": GIMBAL_FIELDS, "flight": FLIGHT_FIELDS}
_GROUP_KEYS = {"position": POSITION_FIELDS[:2], "gimbal": GIMBAL_FIELDS, "flight": FLIGHT_FIELDS}
_GROUP_NAMES = {
    "position": "position (latitude, longitude)",
    "gimbal": "gimbal attitude (yaw, pitch, roll)",
    "flight": "aircraft attitude (yaw, pitch, roll; needed for yaw_source=flight)",
}
_ANGLES = frozenset(GIMBAL_FIELDS + FLIGHT_FIELDS)
_HALF_MS = 0.0005  # half the resolution of SRT cue times
_LABEL = "<U16"  # dtype of the per-frame source labels ("" = not filled yet)
_EPOCH = datetime(1970, 1, 1)


@dataclass(frozen=True, eq=False)
class TelemetryTrack:
    """Telemetry samples on a video's timeline; sample i holds over ``[start_s[i], end_s[i])``.

    Attributes:
        source: the label recorded as position / attitude source (``srt``, ``embedded``).
        path: the file the samples came from (the SRT, or the video for the embedded track).
        unit: what a sample is called in messages (``cues``, ``samples``).
        start_s, end_s: (n,) sample spans, seconds from the video's first frame; starts increasing.
        values: RawReadings field name -> (n,) values (degrees, metres); NaN where absent.
        first_frame_utc_s: the video's first frame on the UTC clock (seconds since the epoch) by this
            source's own dates; None when it has none.
    """

    source: str
    path: Path
    unit: str
    start_s: FloatArray
    end_s: FloatArray
    values: Mapping[str, FloatArray]
    first_frame_utc_s: float | None


@dataclass(frozen=True, eq=False)
class VideoTelemetry:
    """The raw readings of every frame of a video and where its clock puts it.

    Attributes:
        video: the video file.
        readings: one RawReadings per frame, in frame order.
        first_frame_utc: the first frame's time (timezone-aware, UTC); None when no clock is known.
        flight_log: the flight log that filled readings, if one did.
        fallbacks: the groups of readings some frames took from a later source than the first one read
            (`fallback_notes`); empty when every frame had its groups from the first source.
    """

    video: Path
    readings: tuple[RawReadings, ...]
    first_frame_utc: datetime | None
    flight_log: Path | None
    fallbacks: tuple[Fallback, ...] = ()


def srt_track(path: Path, cues: Sequence[SrtCue], utc_offset_hours: float) -> TelemetryTrack:
    """The cues of a DJI SRT (as `read_srt` returns them) as a telemetry track."""
    starts = np.array([cue.start_s for cue in cues], dtype=np.float64)
    values = {
        field: np.array([_nan_if_none(getattr(cue, field)) for cue in cues], dtype=np.float64) for field in FIELDS
    }
    offsets = [
        (cue.timestamp - _EPOCH).total_seconds() - utc_offset_hours * 3600.0 - cue.start_s
        for cue in cues
        if cue.timestamp is not None
    ]
    return TelemetryTrack(
        source="srt",
        path=path,
        unit="cues",
        start_s=starts,
        end_s=np.array([cue.end_s for cue in cues], dtype=np.float64),
        values=values,
        first_frame_utc_s=float(np.median(offsets)) if offsets else None,
    )


def embedded_track(telemetry: EmbeddedTelemetry) -> TelemetryTrack:
    """An MP4's embedded samples as a telemetry track; a sample without a duration lasts until the next
    one (the last one: the median spacing)."""
    starts = telemetry.time_s
    spacing = np.diff(starts)
    following = np.append(starts[1:], starts[-1] + (float(np.median(spacing)) if len(spacing) else 0.0))
    ends = np.where(np.isfinite(telemetry.duration_s), starts + telemetry.duration_s, following)
    return TelemetryTrack(
        source="embedded",
        path=telemetry.path,
        unit="samples",
        start_s=starts,
        end_s=ends,
        values={field: telemetry.values.get(field, np.full(len(starts), np.nan)) for field in FIELDS},
        first_frame_utc_s=None,
    )


def match_video_telemetry(
    video: VideoInfo,
    embedded: TelemetryTrack | None,
    srt: TelemetryTrack | None,
    flight_logs: Sequence[FlightLog],
    options: AdapterOptions,
) -> VideoTelemetry:
    """The readings of every frame of ``video`` from its sources (see the module doc for the rules).

    Raises:
        TelemetryError: naming the file and by how much: a track that does not cover every frame; an MP4
            ``creation_time`` that disagrees with the SRT's dates; no flight log covering the video, or
            one whose recording runs disagree with the video's clock; a flight log needed but no clock to
            align it; a frame left without a position or without the camera attitude ``yaw_source`` asks.
    """
    times = video.frame_times_s
    tracks = [track for track in (embedded, srt) if track is not None]
    for track in tracks:
        _check_coverage(track, video)
    first_utc = _first_frame_utc_s(video, srt, options.max_clock_offset_s)
    values = {field: np.full(len(times), np.nan) for field in FIELDS}
    sources = {group: np.full(len(times), "", dtype=_LABEL) for group in _GROUPS}
    for track in tracks:
        _fill(values, sources, track.source, _sample(track, times))
    used_log: FlightLog | None = None
    if flight_logs and any(np.any(labels == "") for labels in sources.values()):
        if first_utc is None:
            reason = "a flight log is needed but the video has no clock to align it (no SRT dates, no creation_time)"
            raise TelemetryError(video.path, "clock", reason)
        used_log = _flight_log_for(video, flight_logs, first_utc, options.max_clock_offset_s)
        _fill(values, sources, "flight_log", _flight_log_values(used_log, first_utc + times))
    required = ["position", "gimbal"] + (["flight"] if options.yaw_source is YawSource.FLIGHT else [])
    for group in required:
        _check_present(video, group, sources[group], tracks, flight_logs, used_log)
    yaw_group = "flight" if options.yaw_source is YawSource.FLIGHT else "gimbal"
    readings = tuple(
        RawReadings(
            **{field: _none_if_nan(values[field][i]) for field in FIELDS},
            position_source=str(sources["position"][i]),
            attitude_source=f"{sources[yaw_group][i]}:{options.yaw_source.value}",
        )
        for i in range(len(times))
    )
    return VideoTelemetry(
        video=video.path,
        readings=readings,
        first_frame_utc=None if first_utc is None else datetime.fromtimestamp(first_utc, UTC),
        flight_log=None if used_log is None else used_log.path,
        fallbacks=fallback_notes(video, embedded, srt, used_log, {group: sources[group] for group in required}),
    )


_SHORT_NAMES = {"position": "position", "gimbal": "gimbal attitude", "flight": "aircraft attitude"}


def fallback_notes(
    video: VideoInfo,
    embedded: TelemetryTrack | None,
    srt: TelemetryTrack | None,
    used_log: FlightLog | None,
    sources: Mapping[str, NDArray[np.str_]],
) -> tuple[Fallback, ...]:
    """What the frames of `video` took from a later source than the first one read, per group and source,
    with why: SRT readings where an embedded track was read but lacks them, flight-log readings where the SRT
    is missing or lacks them. Recorded per frame (`position_source`, `attitude_source`); these let the caller
    say it once."""
    out = []
    for group, labels in sources.items():
        what = _SHORT_NAMES[group]
        from_srt = int(np.sum(labels == "srt"))
        if from_srt and embedded is not None:
            out.append(Fallback(what, "the SRT", "the embedded track has none", video.path, from_srt))
        from_log = int(np.sum(labels == "flight_log"))
        if from_log and used_log is not None:
            reason = "no SRT beside the video" if srt is None else "the SRT has none"
            if embedded is not None:
                reason += ", nor the embedded track"
            out.append(Fallback(what, "the flight log", reason, video.path, from_log))
    return tuple(out)


# --- time matching ------------------------------------------------------------------------------------


def _span_index(track: TelemetryTrack, times: FloatArray) -> NDArray[np.int64]:
    """Index of the sample whose (half-millisecond-shifted) span start is the last one at or before t."""
    return np.searchsorted(track.start_s - _HALF_MS, times, side="right").astype(np.int64) - 1


def _check_coverage(track: TelemetryTrack, video: VideoInfo) -> None:
    times = video.frame_times_s
    index = _span_index(track, times)
    first_span = track.end_s[0] - track.start_s[0]
    lead_ok = track.start_s[0] - times <= first_span
    covered = np.where(index < 0, lead_ok, times < track.end_s[np.maximum(index, 0)] - _HALF_MS)
    if np.all(covered):
        return
    missing = np.flatnonzero(~covered)
    first = int(missing[0])
    raise TelemetryError(
        track.path,
        "coverage",
        f"{len(track.start_s)} {track.unit} for the {len(times)} frames of {video.path.name}: {len(missing)} frames "
        f"({len(missing) / video.fps:.3f} s, first frame {first} at {times[first]:.3f} s) lie outside the "
        f"telemetry, which covers {track.start_s[0]:.3f}-{track.end_s[-1]:.3f} s of the "
        f"{video.duration_s:.3f} s video",
    )


def _sample(track: TelemetryTrack, times: FloatArray) -> dict[str, FloatArray]:
    """Every field at the frame times: the sample holding t, interpolated towards the next one."""
    last = len(track.start_s) - 1
    index = np.clip(_span_index(track, times), 0, last)
    following = np.minimum(index + 1, last)
    span = track.start_s[following] - track.start_s[index]
    weight = np.clip((times - track.start_s[index]) / np.where(span > 0, span, 1.0), 0.0, 1.0)
    weight = np.where(span > 0, weight, 0.0)
    sampled: dict[str, FloatArray] = {}
    for field, series in track.values.items():
        a, b = series[index], series[following]
        delta = wrap_deg(b - a) if field in _ANGLES else b - a
        value = a + weight * delta
        value = wrap_deg(value) if field in _ANGLES else value
        sampled[field] = np.where(weight > 0, value, a)
    return sampled


def _fill(
    values: dict[str, FloatArray],
    sources: dict[str, NDArray[np.str_]],
    label: str,
    sampled: Mapping[str, FloatArray],
) -> None:
    """Give each group the source's values on the frames that have the group complete and lack it still."""
    for group, fields in _GROUPS.items():
        complete = np.logical_and.reduce([np.isfinite(sampled[field]) for field in _GROUP_KEYS[group]])
        take = complete & (sources[group] == "")
        for field in fields:
            values[field][take] = sampled[field][take]
        sources[group][take] = label


def _check_present(
    video: VideoInfo,
    group: str,
    labels: NDArray[np.str_],
    tracks: Sequence[TelemetryTrack],
    flight_logs: Sequence[FlightLog],
    used_log: FlightLog | None,
) -> None:
    missing = np.flatnonzero(labels == "")
    if len(missing) == 0:
        return
    tried = [f"{track.path.name} ({track.source})" for track in tracks] or ["no SRT and no embedded track"]
    if used_log is not None:
        tried.append(f"{used_log.path.name} (flight log)")
    elif not flight_logs:
        tried.append("no flight log (AdapterOptions.flight_logs)")
    first = int(missing[0])
    raise TelemetryError(
        video.path,
        group,
        f"{len(missing)} of {len(labels)} frames have no {_GROUP_NAMES[group]} (first frame {first} at "
        f"{video.frame_times_s[first]:.3f} s); sources: {', '.join(tried)}",
    )


# --- clocks and flight logs ---------------------------------------------------------------------------


def _first_frame_utc_s(video: VideoInfo, srt: TelemetryTrack | None, max_offset_s: float) -> float | None:
    created = None if video.creation_time is None else video.creation_time.timestamp()
    if srt is None or srt.first_frame_utc_s is None:
        if created is None:
            return None
        return created - video.duration_s if srt is not None else created
    by_srt = srt.first_frame_utc_s
    if created is not None:
        differences = (created - by_srt, created - (by_srt + video.duration_s))  # as the start, as the end
        offset = min(abs(difference) for difference in differences)
        if offset > max_offset_s:
            whole_hours = any(
                round(d / 3600.0) != 0 and abs(d - round(d / 3600.0) * 3600.0) <= max_offset_s for d in differences
            )
            hint = (
                " (whole hours: check utc_offset_hours; some DJI firmware writes local time into creation_time)"
                if whole_hours
                else ""
            )
            raise TelemetryError(
                video.path,
                "clock",
                f"creation_time {_iso(created)} is neither the start nor the end of the {video.duration_s:.3f} s "
                f"video by {srt.path.name}'s dates (first frame at {_iso(by_srt)}): "
                f"the clocks disagree by {offset:.3f} s, more than max_clock_offset_s = {max_offset_s}{hint}",
            )
    return by_srt


def _flight_log_for(video: VideoInfo, logs: Sequence[FlightLog], first_utc: float, max_offset_s: float) -> FlightLog:
    """The first log whose time span covers the video's frames, checked against its recording runs."""
    start, end = first_utc + float(video.frame_times_s[0]), first_utc + float(video.frame_times_s[-1])
    shortfalls = []
    for log in logs:
        times = log.samples.time_s
        before, after = max(0.0, float(times[0]) - start), max(0.0, end - float(times[-1]))
        if before == after == 0.0:
            _check_recording(video, log, start, end, max_offset_s)
            return log
        shortfalls.append((before + after, before, after, log))
    _, before, after, closest = min(shortfalls, key=lambda item: item[0])
    raise TelemetryError(
        video.path,
        "flight log",
        f"no flight log covers the video ({_iso(start)} to {_iso(end)}): the closest, {closest.path.name}, "
        f"misses {before:.3f} s before and {after:.3f} s after it",
    )


def _check_recording(video: VideoInfo, log: FlightLog, start: float, end: float, max_offset_s: float) -> None:
    segments = log.recording_segments()
    if not segments:
        return
    outside = [(max(first - start, end - last, 0.0), first, last) for first, last in segments]
    offset, first, last = min(outside)
    if offset > max_offset_s:
        raise TelemetryError(
            video.path,
            "clock",
            f"{log.path.name} records video from {_iso(first)} to {_iso(last)} (the nearest run), but the "
            f"video runs {_iso(start)} to {_iso(end)}: the clocks disagree by {offset:.3f} s, more than "
            f"max_clock_offset_s = {max_offset_s}",
        )


def _flight_log_values(log: FlightLog, utc_s: FloatArray) -> dict[str, FloatArray]:
    state = log.interpolate(utc_s)
    nothing = np.full(len(utc_s), np.nan)
    return {
        "latitude_deg": state.latitude_deg,
        "longitude_deg": state.longitude_deg,
        "absolute_altitude_m": nothing,  # OSD.altitude is not above a stated datum (see flightlog.py)
        "relative_altitude_m": state.height_m,
        "gimbal_yaw_deg": state.gimbal_yaw_deg,
        "gimbal_pitch_deg": state.gimbal_pitch_deg,
        "gimbal_roll_deg": state.gimbal_roll_deg,
        "flight_yaw_deg": state.flight_yaw_deg,
        "flight_pitch_deg": state.flight_pitch_deg,
        "flight_roll_deg": state.flight_roll_deg,
    }


# --- small helpers ------------------------------------------------------------------------------------


def _iso(utc_s: float) -> str:
    return datetime.fromtimestamp(utc_s, UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _nan_if_none(value: float | None) -> float:
    return math.nan if value is None else float(value)


def _none_if_nan(value: float) -> float | None:
    return None if math.isnan(value) else float(value)
