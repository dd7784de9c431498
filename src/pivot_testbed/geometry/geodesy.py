"""WGS84 geodetic coordinates <-> the scene's local East-North-Up world, through pymap3d.

The ENU world is the tangent frame at an origin (`EnuOrigin`, e.g. the scene's `GeodeticOrigin`): x east,
y north, z up along the ellipsoid normal, metres. The conversion is exact on the WGS84 ellipsoid (via
ECEF), never a flat-earth approximation, so a point 10 km east of the origin at the origin's height lies
about 7.8 m below the tangent plane (negative up).

Heights are ellipsoidal (metres above the WGS84 ellipsoid), in and out. A device altitude is not
necessarily ellipsoidal: DJI's `AbsoluteAltitude`, for instance, may be above mean sea level (a geoid)
or above another reference depending on the model and the positioning mode. This module holds no geoid
model; the caller decides what height it passes and records that choice.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import pymap3d
from numpy.typing import ArrayLike, NDArray

from pivot_testbed.geometry.arrays import finite_1d

FloatArray = NDArray[np.float64]


class EnuOrigin(Protocol):
    """The tangent point of an ENU world (the scene model's `GeodeticOrigin` is one)."""

    @property
    def latitude_deg(self) -> float: ...

    @property
    def longitude_deg(self) -> float: ...

    @property
    def height_m(self) -> float: ...


def enu_from_geodetic(
    latitude_deg: ArrayLike, longitude_deg: ArrayLike, height_m: ArrayLike, origin: EnuOrigin
) -> FloatArray:
    """Local ENU coordinates (metres) of WGS84 points about `origin`.

    Args:
        latitude_deg: WGS84 latitudes in degrees, scalar or (N,).
        longitude_deg: WGS84 longitudes in degrees, scalar or (N,).
        height_m: ellipsoidal heights in metres, scalar or (N,).
        origin: the tangent point of the ENU world.

    Returns:
        (N, 3) array of east, north, up in metres (a scalar input is one point, N = 1); the three
        inputs broadcast against each other.
    """
    lat, lon, height = np.broadcast_arrays(
        finite_1d("latitude_deg", latitude_deg),
        finite_1d("longitude_deg", longitude_deg),
        finite_1d("height_m", height_m),
    )
    east, north, up = pymap3d.geodetic2enu(
        lat, lon, height, origin.latitude_deg, origin.longitude_deg, origin.height_m, deg=True
    )
    return np.stack([east, north, up], axis=-1).astype(np.float64)


def geodetic_from_enu(enu_m: NDArray[np.floating[Any]], origin: EnuOrigin) -> tuple[FloatArray, FloatArray, FloatArray]:
    """WGS84 latitude (deg), longitude (deg) and ellipsoidal height (m) of local ENU points.

    Args:
        enu_m: (N, 3) or (3,) east, north, up in metres about `origin`.
        origin: the tangent point of the ENU world.

    Returns:
        Three (N,) arrays: latitude_deg, longitude_deg, height_m (longitude in [-180, 180]).
    """
    points = np.atleast_2d(np.asarray(enu_m, dtype=np.float64))
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"enu_m must have shape (N, 3) or (3,), got {np.shape(enu_m)}")
    if not np.all(np.isfinite(points)):
        raise ValueError("enu_m has a non-finite value")
    lat, lon, height = pymap3d.enu2geodetic(
        points[:, 0], points[:, 1], points[:, 2], origin.latitude_deg, origin.longitude_deg, origin.height_m, deg=True
    )
    return (
        np.asarray(lat, dtype=np.float64),
        np.asarray(lon, dtype=np.float64),
        np.asarray(height, dtype=np.float64),
    )


def enu_rotation(from_origin: EnuOrigin, to_origin: EnuOrigin) -> FloatArray:
    """Rotation (3, 3) taking vectors of the ENU frame at `from_origin` to the ENU frame at `to_origin`.

    Both tangent frames are fixed to the earth, so R = R_to^T R_from with R_x the ECEF-from-ENU
    rotation at each origin (exact; about 1.6e-5 rad per 100 m between the origins).
    """

    def ecef_from_enu(origin: EnuOrigin) -> FloatArray:
        lat, lon = np.radians(origin.latitude_deg), np.radians(origin.longitude_deg)
        east = [-np.sin(lon), np.cos(lon), 0.0]
        north = [-np.sin(lat) * np.cos(lon), -np.sin(lat) * np.sin(lon), np.cos(lat)]
        up = [np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)]
        return np.array([east, north, up], dtype=np.float64).T

    return ecef_from_enu(to_origin).T @ ecef_from_enu(from_origin)


def reexpress_poses(
    world_from_cam: NDArray[np.floating[Any]], from_origin: EnuOrigin, to_origin: EnuOrigin
) -> FloatArray:
    """Camera-to-world poses (N, 4, 4) of the ENU world at `from_origin`, in the ENU world at `to_origin`."""
    poses = np.asarray(world_from_cam, dtype=np.float64).reshape(-1, 4, 4)
    latitude, longitude, height = geodetic_from_enu(poses[:, :3, 3], from_origin)
    out = poses.copy()
    out[:, :3, 3] = enu_from_geodetic(latitude, longitude, height, to_origin)
    out[:, :3, :3] = enu_rotation(from_origin, to_origin) @ poses[:, :3, :3]
    return out
