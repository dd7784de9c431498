"""Measured poses: the device's readings -> `world_from_cam` in the scene's ENU world.

Position: WGS84 latitude/longitude and the device's absolute altitude, taken as the ellipsoidal
height (DJI's `AbsoluteAltitude` is the aircraft's own estimate, often barometric; without a geoid
model this is the honest reading), or, when only a relative altitude exists, that relative altitude
(the world is then relative to take-off). Orientation: DJI gimbal pitch and roll with the gimbal or
flight yaw (`yaw_source`). Covariance: diagonal from the stated accuracy, else the device default.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pivot_testbed.geometry.dji import measured_world_from_cam
from pivot_testbed.geometry.geodesy import enu_from_geodetic
from pivot_testbed.scene.enums import YawSource
from pivot_testbed.scene.model import GeodeticOrigin, Pose, RawReadings


def reading_height_m(raw: RawReadings, where: str) -> float:
    if raw.absolute_altitude_m is not None:
        return raw.absolute_altitude_m
    if raw.relative_altitude_m is not None:
        return raw.relative_altitude_m
    raise ValueError(f"{where}: no altitude (neither absolute nor relative)")


def origin_from_reading(raw: RawReadings, where: str) -> GeodeticOrigin:
    if raw.latitude_deg is None or raw.longitude_deg is None:
        raise ValueError(f"{where}: no position, cannot place the scene origin there")
    return GeodeticOrigin(
        latitude_deg=raw.latitude_deg, longitude_deg=raw.longitude_deg, height_m=reading_height_m(raw, where)
    )


def _attitude_deg(raw: RawReadings, yaw_source: YawSource, where: str) -> tuple[float, float, float]:
    yaw = raw.gimbal_yaw_deg if yaw_source is YawSource.GIMBAL else raw.flight_yaw_deg
    if yaw is None:
        raise ValueError(f"{where}: no {yaw_source.value} yaw reading")
    if raw.gimbal_pitch_deg is None:
        raise ValueError(f"{where}: no gimbal pitch reading")
    return yaw, raw.gimbal_pitch_deg, raw.gimbal_roll_deg or 0.0


def measured_poses(
    readings: Sequence[RawReadings],
    names: Sequence[str],
    origin: GeodeticOrigin,
    yaw_source: YawSource,
    default_horizontal_accuracy_m: float,
    default_vertical_accuracy_m: float,
) -> list[Pose]:
    """One measured pose per reading; `names` (frame ids or files) name the reading in errors."""
    if not readings:
        return []
    for raw, where in zip(readings, names, strict=True):
        if raw.latitude_deg is None or raw.longitude_deg is None:
            raise ValueError(f"{where}: no position reading")
    latitudes = np.array([r.latitude_deg for r in readings], dtype=np.float64)
    longitudes = np.array([r.longitude_deg for r in readings], dtype=np.float64)
    heights = np.array([reading_height_m(r, w) for r, w in zip(readings, names, strict=True)])
    positions_m = enu_from_geodetic(latitudes, longitudes, heights, origin)
    attitude = np.array([_attitude_deg(r, yaw_source, w) for r, w in zip(readings, names, strict=True)])
    poses = measured_world_from_cam(positions_m, attitude[:, 0], attitude[:, 1], attitude[:, 2])
    out = []
    for raw, world_from_cam in zip(readings, poses, strict=True):
        horizontal = raw.horizontal_accuracy_m or default_horizontal_accuracy_m
        vertical = raw.vertical_accuracy_m or default_vertical_accuracy_m
        out.append(Pose.from_matrix(world_from_cam, np.diag([horizontal**2, horizontal**2, vertical**2])))
    return out
