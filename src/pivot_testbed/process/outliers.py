"""Gross outliers in a trajectory's measured positions: readings no flight could have produced.

Three tests per trajectory, each generous enough that a clean flight never trips it (the readings'
noise, the clock's one-second resolution and a tailwind are all allowed for); what they catch are the
gross faults of real devices: a GPS fix a thousand kilometres off, an absolute altitude of -4,385 m, a
jump of hundreds of metres between two photos seconds apart.

- **Speed.** Between consecutive timed frames (by capture time), the horizontal and the vertical
  distance may not exceed what the device can fly in that time: `margin x max speed x (dt + clock
  resolution)` plus `noise_sigmas` of the two readings' stated (or default) accuracies. A reading that
  breaks the limit with both neighbours is the outlier; where only one pair breaks it (the first or last
  frame, or a step in the readings), the frame farther from the trajectory's median position is.
- **Distance from the robust centre.** The horizontal (vertical) distance of each reading from the
  trajectory's median position may not exceed the median distance plus the larger of `centre_mads`
  scaled MADs and the device's reach: with every frame timed, what it can fly in the trajectory's
  duration (no real reading can be farther from the others); without, its range (`max_range_m`,
  `max_height_m`). This catches outliers the speed test cannot see: untimed frames, a trajectory of two.
- **Absolute against take-off plus relative altitude.** Where a reading has both altitudes, absolute
  minus relative is the take-off point's absolute height, the same for every frame of one flight; a
  frame whose difference is more than `altitude_floor_m` (or `centre_mads` scaled MADs) from the
  trajectory's median difference has a broken altitude. Skipped when heights are read as relative
  altitude plus a stated take-off height (absolute altitudes are then not used).

The tests run on the readings about the trajectory's own median position, so they do not depend on
the scene's origin (the frames stage places the origin at the first reading that is not an outlier).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.geometry.geodesy import enu_from_geodetic
from pivot_testbed.process.measured import reading_height_m
from pivot_testbed.scene.model import GeodeticOrigin, RawReadings

MAD_TO_SIGMA = 1.4826
"""Scale of the median absolute deviation to a normal distribution's standard deviation."""


@dataclass(frozen=True)
class DeviceLimits:
    """What a device can fly: the largest ground speeds (m/s) and how far from its take-off it reaches (m)."""

    max_horizontal_speed_m_s: float
    max_vertical_speed_m_s: float
    """The larger of the ascent and descent speeds."""
    max_range_m: float
    max_height_m: float


DEVICE_LIMITS: dict[str, DeviceLimits] = {
    # Manufacturer specifications (sport mode; vertical: the larger of ascent and descent), ranges those of
    # the video link (FCC) and heights the flight app's height limit.
    "dji_drone_mini_4_pro": DeviceLimits(16.0, 5.0, 20_000.0, 500.0),
    "dji_drone_mini_3_pro": DeviceLimits(16.0, 5.0, 12_000.0, 500.0),
    "dji_drone_air_3": DeviceLimits(21.0, 10.0, 20_000.0, 500.0),
    "dji_mavic_3": DeviceLimits(21.0, 8.0, 15_000.0, 500.0),
    "dji_phantom_4_pro": DeviceLimits(20.0, 6.0, 7_000.0, 500.0),
    "dji_phantom_3": DeviceLimits(16.0, 5.0, 5_000.0, 500.0),
}
"""Limits per `capture_device`; any other device gets `GENERIC_LIMITS`."""

GENERIC_LIMITS = DeviceLimits(30.0, 15.0, 20_000.0, 1_000.0)
"""Limits of an unknown device: above every consumer drone's."""


def device_limits(capture_device: str | None) -> DeviceLimits:
    """The device's limits; one not in `DEVICE_LIMITS` (`dji` alone, another aircraft, none) gets the generic ones."""
    return GENERIC_LIMITS if capture_device is None else DEVICE_LIMITS.get(capture_device, GENERIC_LIMITS)


@dataclass(frozen=True)
class OutlierOptions:
    speed_margin: float = 1.5
    """Factor on the device's top speeds: ground speed with a tailwind exceeds the air speed the specs state."""
    clock_resolution_s: float = 1.0
    """Added to every time difference: photo times are whole seconds."""
    noise_sigmas: float = 3.0
    """Allowance for the two readings' noise, in sigmas of their stated (else default) accuracy."""
    centre_mads: float = 6.0
    """Scaled MADs beyond the median a distance from the centre, or an altitude difference, may reach."""
    altitude_floor_m: float = 50.0
    """Absolute minus relative altitude may differ this much from its median before it is an outlier."""


@dataclass(frozen=True)
class Outlier:
    """One reading the tests reject, and why (each reason names the value and the bound it broke)."""

    frame: str
    reasons: tuple[str, ...]

    def describe(self) -> str:
        return f"{self.frame} ({'; '.join(self.reasons)})"


@dataclass(frozen=True)
class _Jump:
    """A reading that broke the speed limit against its neighbour (indices into the placed readings)."""

    reading: int
    neighbour: int
    horizontal_m: float
    vertical_m: float
    seconds: float


def _scaled_mad(values: NDArray[np.float64]) -> float:
    return MAD_TO_SIGMA * float(np.median(np.abs(values - np.median(values))))


def _seconds(times: Sequence[datetime | None]) -> NDArray[np.float64]:
    known = [t for t in times if t is not None]
    if not known:
        return np.full(len(times), np.nan)
    start = min(known)
    return np.array([np.nan if t is None else (t - start).total_seconds() for t in times], dtype=np.float64)


def find_outliers(
    frames: Sequence[str],
    readings: Sequence[RawReadings],
    times: Sequence[datetime | None],
    heights_m: Sequence[float],
    limits: DeviceLimits,
    default_horizontal_accuracy_m: float,
    default_vertical_accuracy_m: float,
    check_altitude: bool = True,
    options: OutlierOptions | None = None,
) -> list[Outlier]:
    """The outliers among one trajectory's readings (see the module docstring), in the frames' order.

    `frames` name the readings (frame ids or files); `heights_m` are the heights the measured poses use
    (`measured.reading_height_m`); readings without a position or height (NaN) are left to the callers' own
    errors.
    `check_altitude` False skips the absolute-against-relative test (heights not from absolute altitudes).
    """
    options = options or OutlierOptions()
    reasons: dict[int, list[str]] = {}
    placed = [
        i
        for i, r in enumerate(readings)
        if r.latitude_deg is not None and r.longitude_deg is not None and math.isfinite(heights_m[i])
    ]
    if len(placed) < 2:
        return []
    latitudes = np.array([readings[i].latitude_deg for i in placed], dtype=np.float64)
    longitudes = np.array([readings[i].longitude_deg for i in placed], dtype=np.float64)
    heights = np.array([heights_m[i] for i in placed], dtype=np.float64)
    centre = GeodeticOrigin(
        latitude_deg=float(np.median(latitudes)),
        longitude_deg=float(np.median(longitudes)),
        height_m=float(np.median(heights)),
    )
    positions_m = enu_from_geodetic(latitudes, longitudes, heights, centre)
    positions_m[:, 2] = heights - centre.height_m  # heights, not ENU up: far fixes sink below the tangent plane
    sigma_h = np.array([readings[i].horizontal_accuracy_m or default_horizontal_accuracy_m for i in placed])
    sigma_v = np.array([readings[i].vertical_accuracy_m or default_vertical_accuracy_m for i in placed])
    seconds = _seconds([times[i] for i in placed])

    # Distance from the robust centre (the ENU origin is the median position).
    horizontal = np.linalg.norm(positions_m[:, :2], axis=1)
    vertical = np.abs(positions_m[:, 2])
    timed = bool(np.all(np.isfinite(seconds)))
    duration_s = float(np.nanmax(seconds) - np.nanmin(seconds)) + options.clock_resolution_s if timed else math.nan
    reach_h = options.speed_margin * limits.max_horizontal_speed_m_s * duration_s if timed else limits.max_range_m
    reach_v = options.speed_margin * limits.max_vertical_speed_m_s * duration_s if timed else limits.max_height_m
    bound_h = float(np.median(horizontal)) + max(options.centre_mads * _scaled_mad(horizontal), reach_h)
    bound_v = float(np.median(vertical)) + max(options.centre_mads * _scaled_mad(vertical), reach_v)
    bound_h += options.noise_sigmas * float(np.max(sigma_h))
    bound_v += options.noise_sigmas * float(np.max(sigma_v))
    far = set()
    for k in range(len(placed)):
        if horizontal[k] > bound_h:
            reasons.setdefault(placed[k], []).append(
                f"{horizontal[k]:,.0f} m horizontally from the trajectory's median position (bound {bound_h:,.0f} m)"
            )
            far.add(k)
        if vertical[k] > bound_v:
            reasons.setdefault(placed[k], []).append(
                f"{vertical[k]:,.0f} m above or below the trajectory's median height (bound {bound_v:,.0f} m)"
            )
            far.add(k)

    # Speed between consecutive timed frames, the far ones left out.
    kept = sorted((k for k in range(len(placed)) if k not in far and np.isfinite(seconds[k])), key=lambda k: seconds[k])
    for jump in _speed_outliers(kept, positions_m, sigma_h, sigma_v, seconds, limits, options):
        elapsed_s = max(jump.seconds, 1e-3)
        reasons.setdefault(placed[jump.reading], []).append(
            f"moved {jump.horizontal_m:,.0f} m horizontally and {jump.vertical_m:,.0f} m vertically in "
            f"{jump.seconds:.1f} s from {frames[placed[jump.neighbour]]} ({jump.horizontal_m / elapsed_s:,.1f} / "
            f"{jump.vertical_m / elapsed_s:,.1f} m/s; the device flies at most "
            f"{limits.max_horizontal_speed_m_s:g} / {limits.max_vertical_speed_m_s:g} m/s)"
        )

    if check_altitude:
        pairs = [(i, readings[i].absolute_altitude_m, readings[i].relative_altitude_m) for i in placed]
        both = [
            (i, absolute, relative) for i, absolute, relative in pairs if absolute is not None and relative is not None
        ]
        if len(both) >= 2:
            offsets = np.array([absolute - relative for _, absolute, relative in both])
            median = float(np.median(offsets))
            bound = max(options.altitude_floor_m, options.centre_mads * _scaled_mad(offsets))
            for (i, absolute, relative), offset in zip(both, offsets, strict=True):
                if abs(offset - median) > bound:
                    reasons.setdefault(i, []).append(
                        f"absolute altitude {absolute:,.1f} m is {offset - median:+,.0f} m off take-off plus relative "
                        f"altitude ({median:,.1f} + {relative:,.1f} m; bound {bound:,.0f} m)"
                    )
    return [Outlier(frames[i], tuple(reasons[i])) for i in sorted(reasons)]


def _speed_outliers(
    kept: list[int],
    positions_m: NDArray[np.float64],
    sigma_h: NDArray[np.float64],
    sigma_v: NDArray[np.float64],
    seconds: NDArray[np.float64],
    limits: DeviceLimits,
    options: OutlierOptions,
) -> list[_Jump]:
    """Readings (indices into `positions_m`) that break the speed limit, removed one at a time (see the module)."""
    found: list[_Jump] = []
    kept = list(kept)
    while len(kept) >= 2:
        index = np.array(kept)
        a, b = index[:-1], index[1:]
        dt = np.abs(seconds[b] - seconds[a])
        step = positions_m[b] - positions_m[a]
        moved_h = np.linalg.norm(step[:, :2], axis=1)
        moved_v = np.abs(step[:, 2])
        slack = dt + options.clock_resolution_s
        allowed_h = options.speed_margin * limits.max_horizontal_speed_m_s * slack + options.noise_sigmas * np.hypot(
            sigma_h[a], sigma_h[b]
        )
        allowed_v = options.speed_margin * limits.max_vertical_speed_m_s * slack + options.noise_sigmas * np.hypot(
            sigma_v[a], sigma_v[b]
        )
        broken = (moved_h > allowed_h) | (moved_v > allowed_v)
        if not broken.any():
            break
        counts = np.zeros(len(kept), dtype=int)
        counts[:-1] += broken
        counts[1:] += broken
        centre = np.median(positions_m[index], axis=0)
        distance = np.linalg.norm(positions_m[index] - centre, axis=1)
        worst = int(np.lexsort((-distance, -counts))[0])
        pair = worst - 1 if worst > 0 and broken[worst - 1] else worst
        neighbour = kept[pair] if pair != worst else kept[pair + 1]
        found.append(_Jump(kept[worst], neighbour, float(moved_h[pair]), float(moved_v[pair]), float(dt[pair])))
        del kept[worst]
    return found


def trajectory_outliers(
    frames: Sequence[str],
    readings: Sequence[RawReadings],
    times: Sequence[datetime | None],
    capture_device: str | None,
    default_horizontal_accuracy_m: float,
    default_vertical_accuracy_m: float,
    takeoff_height_m: float | None = None,
) -> list[Outlier]:
    """`find_outliers` with the device's limits and the heights the measured poses use (`reading_height_m`)."""
    heights = [_height_or_nan(r, where, takeoff_height_m) for r, where in zip(readings, frames, strict=True)]
    return find_outliers(
        frames,
        readings,
        times,
        heights,
        device_limits(capture_device),
        default_horizontal_accuracy_m,
        default_vertical_accuracy_m,
        check_altitude=takeoff_height_m is None,
    )


def _height_or_nan(raw: RawReadings, where: str, takeoff_height_m: float | None) -> float:
    """The reading's height, NaN where it has none (the measured poses' own error names that reading)."""
    try:
        return reading_height_m(raw, where, takeoff_height_m)
    except ValueError:
        return math.nan


def outlier_warning(outliers: Sequence[Outlier], dropped: bool) -> str:
    """The one console line: every outlier frame with its reasons, and what became of its prior."""
    what = (
        "left without a measured pose (--drop-outliers)"
        if dropped
        else "kept as measured poses and position priors (pivot process --drop-outliers leaves them without one)"
    )
    return f"{len(outliers)} measured position outlier(s), {what}: " + "; ".join(o.describe() for o in outliers)
