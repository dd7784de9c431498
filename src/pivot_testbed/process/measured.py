"""Measured poses: the device's readings -> `world_from_cam` in the scene's ENU world.

Position: WGS84 latitude/longitude and the device's absolute altitude, taken as the ellipsoidal
height (DJI's `AbsoluteAltitude` is the aircraft's own estimate, often barometric; without a geoid
model this is the honest reading), or, when only a relative altitude exists, that relative altitude
(the world is then relative to take-off). The two cannot be mixed in one scene: absolute heights are
above the device's datum (tens or hundreds of metres), relative ones above each flight's take-off, so a
capture in which some trajectories have an absolute altitude and others only a relative one is an error
naming them (`check_altitudes`), unless a take-off height is stated (`takeoff_height_m`): then every
frame's height is its relative altitude plus that height, for all trajectories alike. Orientation: DJI
gimbal pitch and roll with the gimbal or flight yaw (`yaw_source`), turned half a turn about the optical
axis where the camera is upside down (`RawReadings.camera_upside_down`). A reading without any attitude
(`attitude_source` None, a position-only frame) gets `PLACEHOLDER_ATTITUDE_DEG` and `rotation_unknown`.
Covariance: diagonal from the stated accuracy (`is None` decides, so a stated 0 is not replaced by the
default; it is floored at `MIN_ACCURACY_M`, as no fix is exact and a zero variance would make the
geo-registration's weights infinite), else the device default.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pivot_testbed.geometry.dji import measured_world_from_cam
from pivot_testbed.geometry.geodesy import enu_from_geodetic
from pivot_testbed.scene.enums import YawSource
from pivot_testbed.scene.model import GeodeticOrigin, Pose, RawReadings

MIN_ACCURACY_M = 0.001
"""Smallest position accuracy (1-sigma, m) used: a stated 0 (RTK std rounded to 0.000) becomes this."""
PLACEHOLDER_ATTITUDE_DEG = (0.0, -90.0, 0.0)
"""Yaw, pitch, roll of the placeholder rotation of a position-only pose: nadir, image top to the north."""

TAKEOFF_OPTION = "takeoff_height_m (pivot process --takeoff-height-m)"
"""The setting (`ProcessConfig.takeoff_height_m`) that reads every trajectory's relative altitude above it."""


def reading_height_m(raw: RawReadings, where: str, takeoff_height_m: float | None = None) -> float:
    """The reading's height (m): its absolute altitude, else its relative one; with `takeoff_height_m`, always
    its relative altitude plus that take-off height."""
    if takeoff_height_m is not None:
        if raw.relative_altitude_m is None:
            raise ValueError(f"{where}: no relative altitude, which {TAKEOFF_OPTION} adds the take-off height to")
        return takeoff_height_m + raw.relative_altitude_m
    if raw.absolute_altitude_m is not None:
        return raw.absolute_altitude_m
    if raw.relative_altitude_m is not None:
        return raw.relative_altitude_m
    raise ValueError(f"{where}: no altitude (neither absolute nor relative)")


def check_altitudes(trajectories: Sequence[tuple[str, Sequence[RawReadings]]], takeoff_height_m: float | None) -> None:
    """Raise ValueError when the trajectories' heights would not share one datum (see the module docstring):
    some frames with an absolute altitude and others with only a relative one, in one trajectory or across
    trajectories, and no take-off height stated. The message names the trajectories of each kind."""
    if takeoff_height_m is not None:
        return
    absolute: list[str] = []
    relative: list[str] = []
    for name, readings in trajectories:
        without_absolute = sum(r.absolute_altitude_m is None for r in readings)
        if 0 < without_absolute < len(readings):
            raise ValueError(
                f"trajectory {name}: {without_absolute} of its {len(readings)} frames have no absolute altitude, the "
                f"others have one; heights of two datums cannot be mixed. Set {TAKEOFF_OPTION} to use the relative "
                "altitude plus that take-off height (m) for every frame"
            )
        (relative if without_absolute else absolute).append(name)
    if absolute and relative:
        raise ValueError(
            f"altitudes cannot be mixed: {', '.join(absolute)} have absolute altitudes, {', '.join(relative)} only "
            f"relative ones (above each flight's take-off), so their heights would differ by the take-off's own. "
            f"Set {TAKEOFF_OPTION} (the take-off point's height, m) to use the relative altitude plus that height "
            "for every trajectory"
        )


def origin_from_reading(raw: RawReadings, where: str, takeoff_height_m: float | None = None) -> GeodeticOrigin:
    if raw.latitude_deg is None or raw.longitude_deg is None:
        raise ValueError(f"{where}: no position, cannot place the scene origin there")
    return GeodeticOrigin(
        latitude_deg=raw.latitude_deg,
        longitude_deg=raw.longitude_deg,
        height_m=reading_height_m(raw, where, takeoff_height_m),
    )


def _position_only(raw: RawReadings) -> bool:
    return raw.attitude_source is None and raw.gimbal_pitch_deg is None and raw.gimbal_yaw_deg is None


def _attitude_deg(raw: RawReadings, yaw_source: YawSource, where: str) -> tuple[float, float, float]:
    if _position_only(raw):
        return PLACEHOLDER_ATTITUDE_DEG
    half_turn = 180.0 if raw.camera_upside_down else 0.0
    yaw = raw.gimbal_yaw_deg if yaw_source is YawSource.GIMBAL else raw.flight_yaw_deg
    if yaw is None:
        raise ValueError(f"{where}: no {yaw_source.value} yaw reading")
    if raw.gimbal_pitch_deg is None:
        raise ValueError(f"{where}: no gimbal pitch reading")
    return yaw, raw.gimbal_pitch_deg, (raw.gimbal_roll_deg or 0.0) + half_turn


def measured_poses(
    readings: Sequence[RawReadings],
    names: Sequence[str],
    origin: GeodeticOrigin,
    yaw_source: YawSource,
    default_horizontal_accuracy_m: float,
    default_vertical_accuracy_m: float,
    takeoff_height_m: float | None = None,
) -> list[Pose]:
    """One measured pose per reading; `names` (frame ids or files) name the reading in errors; heights as
    `reading_height_m` reads them."""
    if not readings:
        return []
    for raw, where in zip(readings, names, strict=True):
        if raw.latitude_deg is None or raw.longitude_deg is None:
            raise ValueError(f"{where}: no position reading")
    latitudes = np.array([r.latitude_deg for r in readings], dtype=np.float64)
    longitudes = np.array([r.longitude_deg for r in readings], dtype=np.float64)
    heights = np.array([reading_height_m(r, w, takeoff_height_m) for r, w in zip(readings, names, strict=True)])
    positions_m = enu_from_geodetic(latitudes, longitudes, heights, origin)
    attitude = np.array([_attitude_deg(r, yaw_source, w) for r, w in zip(readings, names, strict=True)])
    poses = measured_world_from_cam(positions_m, attitude[:, 0], attitude[:, 1], attitude[:, 2])
    out = []
    for raw, world_from_cam in zip(readings, poses, strict=True):
        horizontal = default_horizontal_accuracy_m if raw.horizontal_accuracy_m is None else raw.horizontal_accuracy_m
        vertical = default_vertical_accuracy_m if raw.vertical_accuracy_m is None else raw.vertical_accuracy_m
        horizontal, vertical = max(horizontal, MIN_ACCURACY_M), max(vertical, MIN_ACCURACY_M)
        pose = Pose.from_matrix(world_from_cam, np.diag([horizontal**2, horizontal**2, vertical**2]))
        if _position_only(raw):
            pose.rotation_unknown = True
        out.append(pose)
    return out
