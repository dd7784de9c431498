"""Rotation distances. Radians inside; degrees only where a name says `_deg`."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


def geodesic_angle_rad(rotation_a: ArrayLike, rotation_b: ArrayLike) -> NDArray[np.float64]:
    """Geodesic angle between (..., 3, 3) rotations, in radians [0, pi].

    This is arccos((trace(Ra^T Rb) - 1) / 2), evaluated as atan2(|vee(R - R^T)| / 2, (trace R - 1) / 2)
    with R = Ra^T Rb: the same angle, but accurate to rounding near 0 and 180 degrees, where arccos
    loses half the digits (an error of 1e-8 rad from a last-bit change of the trace).
    """
    a = np.asarray(rotation_a, dtype=np.float64)
    b = np.asarray(rotation_b, dtype=np.float64)
    relative = np.swapaxes(a, -1, -2) @ b
    cos_angle = (np.trace(relative, axis1=-2, axis2=-1) - 1.0) / 2.0
    skew = relative - np.swapaxes(relative, -1, -2)
    sin_angle = 0.5 * np.sqrt(skew[..., 2, 1] ** 2 + skew[..., 0, 2] ** 2 + skew[..., 1, 0] ** 2)
    return np.arctan2(sin_angle, cos_angle)


def geodesic_angle_deg(
    rotation_a: NDArray[np.floating[Any]], rotation_b: NDArray[np.floating[Any]]
) -> NDArray[np.float64]:
    """`geodesic_angle_rad` in degrees [0, 180]."""
    return np.degrees(geodesic_angle_rad(rotation_a, rotation_b))


def wrap_deg(angle_deg: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles in degrees to [-180, 180)."""
    return (np.asarray(angle_deg, dtype=np.float64) + 180.0) % 360.0 - 180.0
