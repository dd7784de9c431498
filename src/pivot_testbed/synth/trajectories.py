"""Trajectory generators for the PIVOT taxonomy, sized to a synthetic `World`.

One generator per trajectory of the PIVOT v1 catalogue (`CATALOGUE`), planned in the world's ENU frame
(metres) with every camera centre `CLEARANCE_M` clear of the terrain and the obstacles; the camera is the
gimbal (a DJI attitude with roll 0, OpenCV axes). What each trajectory type flies, and where it looks:
docs/synth.md, "The generators in detail".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pivot_testbed.geometry.dji import enu_from_cam_rotation
from pivot_testbed.geometry.frames import make_pose
from pivot_testbed.geometry.rotations import wrap_deg
from pivot_testbed.scene.enums import (
    AltitudeBand,
    CameraDirection,
    CaptureMode,
    LensType,
    MandatoryLevel,
    MotionType,
)
from pivot_testbed.scene.model import TrajectoryMetadata

if TYPE_CHECKING:
    from pivot_testbed.synth.world import World

FloatArray = NDArray[np.float64]

CLEARANCE_M = 3.0
"""Smallest distance of a camera centre from the terrain and from any obstacle (metres)."""
MAX_SPEED_MPS = 15.0
"""Fastest a planned video flight may be (the Mini 4 Pro flies up to 16 m/s)."""
ALTITUDE_FRACTIONS: Mapping[AltitudeBand, float] = MappingProxyType(
    {AltitudeBand.LOW: 0.2, AltitudeBand.MID: 0.4, AltitudeBand.HIGH: 0.65, AltitudeBand.LOW_TO_MID: 0.3}
)
"""Nominal altitude of each band above the scene centre's ground, in units of the scene size."""
VERTICAL_START_FRACTION = 0.08
PANORAMA_YAW_STEPS = 8
AIM_AHEAD_FRACTION = 0.8
"""Traversals and the loop pitch the camera to look at the ground this far ahead (units of R)."""
AIM_OUTWARD_FRACTION = 1.3
"""Outward orbits pitch the camera to look at the ground this far from the scene centre (units of R)."""
_SAMPLE_SPACING_M = 0.5
_VELOCITY_STEP_S = 0.05

# --- the v1 catalogue --------------------------------------------------------------------------------

_V1_VIDEO_RES = (3840, 2160)
_V1_PANORAMA_RES = (4032, 3024)
_C, _O = MandatoryLevel.CORE, MandatoryLevel.OPTIONAL
_STD, _WIDE = LensType.STANDARD_FOV, LensType.WIDE_FOV
_VIDEO, _PHOTOS = CaptureMode.VIDEO_FRAMES, CaptureMode.PHOTOS
_A, _CD, _M = AltitudeBand, CameraDirection, MotionType

_V1_ROWS: tuple[tuple[str, MandatoryLevel, MotionType, AltitudeBand, bool, CameraDirection, LensType], ...] = (
    ("orbit_inward_low", _C, _M.ORBIT, _A.LOW, True, _CD.SCENE_INWARD, _STD),
    ("orbit_inward_mid", _C, _M.ORBIT, _A.MID, True, _CD.SCENE_INWARD, _STD),
    ("orbit_inward_high", _C, _M.ORBIT, _A.HIGH, True, _CD.SCENE_INWARD, _STD),
    ("traversal_forward_low", _C, _M.TRAVERSAL, _A.LOW, False, _CD.ALONG_TRACK, _WIDE),
    ("traversal_backward_low", _C, _M.TRAVERSAL, _A.LOW, False, _CD.ALONG_TRACK, _WIDE),
    ("traversal_left_low", _C, _M.TRAVERSAL, _A.LOW, False, _CD.ALONG_TRACK, _WIDE),
    ("traversal_right_low", _C, _M.TRAVERSAL, _A.LOW, False, _CD.ALONG_TRACK, _WIDE),
    ("traverse_loop_low", _C, _M.TRAVERSE_LOOP, _A.LOW, True, _CD.ALONG_TRACK, _STD),
    ("bev_orbit_area", _C, _M.BEV_ORBIT, _A.HIGH, True, _CD.NADIR, _STD),
    ("rocket_upward", _C, _M.VERTICAL_ASCENT, _A.LOW_TO_HIGH, False, _CD.SCENE_INWARD, _WIDE),
    ("scattered_low", _C, _M.SCATTERED, _A.LOW, False, _CD.MULTI_ANGLE, _STD),
    ("panorama_360_station_a", _C, _M.PANORAMA_360, _A.LOW_TO_MID, True, _CD.SWEEP_360, _STD),
    ("panorama_360_station_b", _C, _M.PANORAMA_360, _A.LOW_TO_MID, True, _CD.SWEEP_360, _STD),
    ("panorama_360_station_c", _C, _M.PANORAMA_360, _A.LOW_TO_MID, True, _CD.SWEEP_360, _STD),
    ("orbit_outward_low", _O, _M.ORBIT, _A.LOW, True, _CD.SCENE_OUTWARD, _STD),
    ("orbit_outward_mid", _O, _M.ORBIT, _A.MID, True, _CD.SCENE_OUTWARD, _STD),
    ("orbit_outward_high", _O, _M.ORBIT, _A.HIGH, True, _CD.SCENE_OUTWARD, _STD),
    ("traversal_forward_mid", _O, _M.TRAVERSAL, _A.MID, False, _CD.ALONG_TRACK, _WIDE),
    ("traversal_backward_mid", _O, _M.TRAVERSAL, _A.MID, False, _CD.ALONG_TRACK, _WIDE),
    ("traversal_forward_high", _O, _M.TRAVERSAL, _A.HIGH, False, _CD.ALONG_TRACK, _WIDE),
    ("traversal_backward_high", _O, _M.TRAVERSAL, _A.HIGH, False, _CD.ALONG_TRACK, _WIDE),
    ("bev_traverse_area", _O, _M.BEV_TRAVERSE, _A.HIGH, False, _CD.NADIR, _STD),
    ("rocket_downward", _O, _M.VERTICAL_DESCENT, _A.HIGH_TO_LOW, False, _CD.SCENE_INWARD, _WIDE),
    ("scattered_mid", _O, _M.SCATTERED, _A.MID, False, _CD.MULTI_ANGLE, _STD),
    ("scattered_high", _O, _M.SCATTERED, _A.HIGH, False, _CD.MULTI_ANGLE, _STD),
)


SYNTH_CAPTURE_DEVICE = "dji_drone_mini_4_pro"
"""The device the synthetic captures imitate (v1's aircraft; its files are DJI's formats)."""


def _v1_metadata(
    row: tuple[str, MandatoryLevel, MotionType, AltitudeBand, bool, CameraDirection, LensType],
) -> TrajectoryMetadata:
    _, level, motion, band, closed, direction, lens = row
    panorama = motion is MotionType.PANORAMA_360
    photos = panorama or motion is MotionType.SCATTERED
    return TrajectoryMetadata(
        mandatory_level=level,
        motion_type=motion,
        altitude_band=band,
        path_closed=closed,
        camera_direction=direction,
        lens_type=lens,
        resolution=_V1_PANORAMA_RES if panorama else _V1_VIDEO_RES,
        aspect_ratio="4:3" if panorama else "16:9",
        capture_mode=_PHOTOS if photos else _VIDEO,
        capture_device=SYNTH_CAPTURE_DEVICE,
    )


CATALOGUE: Mapping[str, TrajectoryMetadata] = MappingProxyType({row[0]: _v1_metadata(row) for row in _V1_ROWS})
"""The PIVOT v1 catalogue at v1's resolutions, in v1's order (`capture_device` = the Mini 4 Pro)."""


def v1_metadata_entry(metadata: TrajectoryMetadata) -> dict[str, Any]:
    """The entry of `trajectories_metadata.json` (v1 keys, `res` = [width, height], plus `capture_device`)."""
    return {
        "mandatory_level": metadata.mandatory_level.value,
        "motion_type": metadata.motion_type.value,
        "altitude_band": metadata.altitude_band.value,
        "path_closed": metadata.path_closed,
        "camera_direction": metadata.camera_direction.value,
        "lens_type": metadata.lens_type.value,
        "res": list(metadata.resolution),
        "aspect_ratio": metadata.aspect_ratio,
        "capture_mode": metadata.capture_mode.value,
        "capture_device": metadata.capture_device,
    }


def scaled_resolution(aspect_ratio: str, width: int) -> tuple[int, int]:
    """(width, height) of an image `width` pixels wide at an aspect ratio `W:H`, height rounded to even."""
    w_ratio, h_ratio = (int(part) for part in aspect_ratio.split(":"))
    return width, 2 * round(width * h_ratio / w_ratio / 2)


def scaled_metadata(name: str, width: int) -> TrajectoryMetadata:
    """The catalogue entry `name` at an image width (pixels), same aspect ratio (a copy)."""
    if name not in CATALOGUE:
        raise KeyError(f"unknown trajectory {name!r}; the v1 catalogue has: {', '.join(CATALOGUE)}")
    entry = CATALOGUE[name]
    return entry.model_copy(update={"resolution": scaled_resolution(entry.aspect_ratio, width)})


# --- camera paths ------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CameraStates:
    """The true camera at n instants: `times_s` (n,), centres (n, 3) ENU m, velocity (n, 3) m/s,
    gimbal `yaw_deg` / `pitch_deg` (n,) (DJI angles, roll 0)."""

    times_s: FloatArray
    position_enu_m: FloatArray
    velocity_enu_mps: FloatArray
    yaw_deg: FloatArray
    pitch_deg: FloatArray

    @property
    def world_from_cam(self) -> FloatArray:
        """(n, 4, 4) camera-to-world poses (ENU world, OpenCV camera axes)."""
        return make_pose(enu_from_cam_rotation(self.yaw_deg, self.pitch_deg, 0.0), self.position_enu_m)


_Sampler = Callable[[FloatArray], tuple[FloatArray, FloatArray, FloatArray]]
"""Times (n,) in seconds -> camera centres (n, 3), yaw (n,), pitch (n,) degrees."""


@dataclass(frozen=True, eq=False)
class CameraPath:
    """A camera's flight, defined for every time: before 0 and after `duration_s` the drone hovers."""

    duration_s: float
    sampler: _Sampler

    def states(self, times_s: NDArray[np.floating[Any]]) -> CameraStates:
        """The camera at `times_s` (seconds from the first shot); velocity by central differences."""
        t = np.asarray(times_s, dtype=np.float64)
        clamped = np.clip(t, 0.0, self.duration_s)
        position, yaw, pitch = self.sampler(clamped)
        before, _, _ = self.sampler(np.clip(t - _VELOCITY_STEP_S, 0.0, self.duration_s))
        after, _, _ = self.sampler(np.clip(t + _VELOCITY_STEP_S, 0.0, self.duration_s))
        velocity = (after - before) / (2.0 * _VELOCITY_STEP_S)
        return CameraStates(times_s=t, position_enu_m=position, velocity_enu_mps=velocity, yaw_deg=yaw, pitch_deg=pitch)


@dataclass(frozen=True, eq=False)
class PlannedTrajectory:
    """A trajectory ready to render: name, metadata (at the rendered resolution), shot times and path."""

    name: str
    metadata: TrajectoryMetadata
    shot_times_s: FloatArray
    """(n,) seconds from the first shot: video frames at i / fps, photos `photo_interval_s` apart."""
    path: CameraPath

    @property
    def shots(self) -> CameraStates:
        return self.path.states(self.shot_times_s)

    @property
    def is_video(self) -> bool:
        return self.metadata.capture_mode is CaptureMode.VIDEO_FRAMES


@dataclass(frozen=True)
class Timing:
    """How shots are spaced in time: the video frame rate (Hz) and the time between stills (s)."""

    video_fps: float
    photo_interval_s: float = 3.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.video_fps) and self.video_fps > 0):
            raise ValueError(f"video_fps must be a positive number, got {self.video_fps}")
        if not (math.isfinite(self.photo_interval_s) and self.photo_interval_s > 0):
            raise ValueError(f"photo_interval_s must be a positive number, got {self.photo_interval_s}")


# --- geometry helpers ---------------------------------------------------------------------------------


def _yaw_pitch_towards(position: FloatArray, target: FloatArray) -> tuple[FloatArray, FloatArray]:
    """DJI yaw (clockwise from north) and pitch (degrees) of the directions from positions to targets."""
    d = np.broadcast_to(target, position.shape) - position
    yaw = np.degrees(np.arctan2(d[:, 0], d[:, 1]))
    pitch = np.degrees(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])))
    return yaw, pitch


def _heading_deg(tangent: FloatArray) -> FloatArray:
    return np.asarray(np.degrees(np.arctan2(tangent[:, 0], tangent[:, 1])), dtype=np.float64)


def _unit(angle_deg: float) -> FloatArray:
    """Horizontal unit vector (east, north) of a DJI heading (degrees clockwise from north)."""
    a = math.radians(angle_deg)
    return np.array([math.sin(a), math.cos(a)])


def _band_height(world: World, band: AltitudeBand) -> float:
    return ALTITUDE_FRACTIONS[band] * world.size_m + float(world.centre[2])


def _pitch_to_ground(world: World, z: float, distance_m: float) -> float:
    """Pitch (degrees, negative = down) of a camera at height z looking at the centre's ground level
    `distance_m` away horizontally."""
    return -math.degrees(math.atan2(z - float(world.centre[2]), distance_m))


_Curve = Callable[[FloatArray], FloatArray]
"""Path parameter u in [0, 1] (n,) -> horizontal positions (n, 2), metres."""


def _length_m(curve: _Curve) -> float:
    points = curve(np.linspace(0.0, 1.0, 2001))
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def _level_clear(world: World, curve: _Curve, z: float) -> bool:
    samples = max(200, math.ceil(_length_m(curve) / _SAMPLE_SPACING_M))
    xy = curve(np.linspace(0.0, 1.0, samples))
    return bool(world.is_free(np.column_stack([xy, np.full(len(xy), z)]), CLEARANCE_M).all())


def _first_clear(world: World, candidates: list[_Curve], z: float) -> tuple[_Curve, float]:
    """The first candidate curve clear at altitude z, lifting all of them 1 m at a time if none is."""
    for lift in range(math.ceil(world.size_m) + 1):
        for curve in candidates:
            if _level_clear(world, curve, z + lift):
                return curve, z + lift
    raise ValueError(f"no clear flight path found in world (seed {world.seed}, size {world.size_m} m)")


def _circle(centre_xy: FloatArray, radius: float, start_deg: float, turn: float) -> _Curve:
    def curve(u: FloatArray) -> FloatArray:
        angle = np.radians(start_deg) + turn * 2.0 * np.pi * u
        return np.asarray(centre_xy + radius * np.column_stack([np.cos(angle), np.sin(angle)]), dtype=np.float64)

    return curve


def _segment(start_xy: FloatArray, end_xy: FloatArray) -> _Curve:
    def curve(u: FloatArray) -> FloatArray:
        return np.asarray(start_xy + u[:, None] * (end_xy - start_xy), dtype=np.float64)

    return curve


def _superellipse(centre_xy: FloatArray, half_axes: tuple[float, float], rotation_deg: float) -> _Curve:
    """A rounded rectangle |x/a|^4 + |y/b|^4 = 1, rotated, parametrized by arc length."""
    theta = np.linspace(0.0, 2.0 * np.pi, 4097)
    c, s = np.cos(theta), np.sin(theta)
    local = np.column_stack(
        [half_axes[0] * np.sign(c) * np.sqrt(np.abs(c)), half_axes[1] * np.sign(s) * np.sqrt(np.abs(s))]
    )
    r = np.radians(rotation_deg)
    table = local @ np.array([[np.cos(r), np.sin(r)], [-np.sin(r), np.cos(r)]]) + centre_xy
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(table, axis=0), axis=1))])
    arc /= arc[-1]

    def curve(u: FloatArray) -> FloatArray:
        return np.column_stack([np.interp(u, arc, table[:, 0]), np.interp(u, arc, table[:, 1])])

    return curve


# --- paths from curves ----------------------------------------------------------------------------------

_Aim = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]
"""(camera centres (n, 3), direction of travel (n, 2)) -> yaw, pitch (degrees)."""


def _video_path(
    curve3: Callable[[FloatArray], FloatArray], aim: _Aim, closed: bool, frames: int, fps: float
) -> CameraPath:
    """A constant-speed video path: frame i at u = i / frames (closed) or i / (frames - 1) (open)."""
    if frames < 2:
        raise ValueError(f"a video trajectory needs at least 2 frames, got {frames}")
    span_s = (frames if closed else frames - 1) / fps
    last_u = (frames - 1) / frames if closed else 1.0
    du = 1e-4

    def sampler(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        u = np.clip(t / span_s, 0.0, last_u)
        position = curve3(u)
        if closed:
            ahead, behind = curve3((u + du) % 1.0), curve3((u - du) % 1.0)
        else:
            ahead, behind = curve3(np.minimum(u + du, 1.0)), curve3(np.maximum(u - du, 0.0))
        yaw, pitch = aim(position, (ahead - behind)[:, :2])
        return position, yaw, pitch

    path = CameraPath(duration_s=(frames - 1) / fps, sampler=sampler)
    speed = np.linalg.norm(path.states(np.arange(frames) / fps).velocity_enu_mps, axis=1).max()
    if speed > MAX_SPEED_MPS:
        raise ValueError(
            f"planned flight is too fast ({speed:.1f} m/s > {MAX_SPEED_MPS} m/s): "
            f"raise the frame count ({frames}) or the frame rate ({fps} fps)"
        )
    return path


def _level(curve: _Curve, z: float) -> Callable[[FloatArray], FloatArray]:
    def curve3(u: FloatArray) -> FloatArray:
        xy = curve(u)
        return np.column_stack([xy, np.full(len(xy), z)])

    return curve3


def _still_path(position: FloatArray, yaw_deg: FloatArray, pitch_deg: FloatArray, interval_s: float) -> CameraPath:
    """Stills `interval_s` apart; the drone hovers at each from half an interval before to half after."""
    count = len(position)

    def sampler(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        index = np.clip(np.floor(t / interval_s + 0.5).astype(np.int64), 0, count - 1)
        return position[index], yaw_deg[index], pitch_deg[index]

    return CameraPath(duration_s=(count - 1) * interval_s, sampler=sampler)


def _aim_at(target: FloatArray) -> _Aim:
    def aim(position: FloatArray, _travel: FloatArray) -> tuple[FloatArray, FloatArray]:
        return _yaw_pitch_towards(position, target)

    return aim


def _aim_along(offset_deg: float, pitch_deg: float) -> _Aim:
    def aim(position: FloatArray, travel: FloatArray) -> tuple[FloatArray, FloatArray]:
        yaw = wrap_deg(_heading_deg(travel) + offset_deg)
        return yaw, np.full(len(position), pitch_deg)

    return aim


def _aim_away(centre_xy: FloatArray, pitch_deg: float) -> _Aim:
    def aim(position: FloatArray, _travel: FloatArray) -> tuple[FloatArray, FloatArray]:
        outward = position[:, :2] - centre_xy
        return _heading_deg(outward), np.full(len(position), pitch_deg)

    return aim


# --- generators ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Request:
    """What a generator is asked for: the world, the catalogue entry, the frame count and the timing."""

    world: World
    name: str
    metadata: TrajectoryMetadata
    frames: int
    timing: Timing


def _orbit(request: _Request, rng: np.random.Generator) -> CameraPath:
    world, band = request.world, request.metadata.altitude_band
    radius = world.radius_m
    start, turn = float(rng.uniform(0.0, 360.0)), float(rng.choice([-1.0, 1.0]))
    origin_xy = np.zeros(2)
    if request.metadata.camera_direction is CameraDirection.SCENE_INWARD:
        curve, z = _first_clear(world, [_circle(origin_xy, 1.5 * radius, start, turn)], _band_height(world, band))
        aim = _aim_at(world.centre + np.array([0.0, 0.0, 0.05 * world.size_m]))
    else:
        radii = (0.35, 0.45, 0.55, 0.3, 0.65, 0.75)
        candidates = [_circle(origin_xy, f * radius, start, turn) for f in radii]
        curve, z = _first_clear(world, candidates, _band_height(world, band))
        orbit_radius = float(np.hypot(*curve(np.zeros(1))[0]))
        aim = _aim_away(origin_xy, _pitch_to_ground(world, z, AIM_OUTWARD_FRACTION * radius - orbit_radius))
    return _video_path(_level(curve, z), aim, True, request.frames, request.timing.video_fps)


_TRAVERSAL_CAMERA_OFFSET_DEG = {"forward": 0.0, "backward": 180.0, "left": 90.0, "right": -90.0}
"""Camera yaw minus the direction of flight, by traversal direction (flying left = camera looks right of track)."""


def _traversal_direction(name: str) -> str:
    direction = name.split("_")[1]
    if direction not in _TRAVERSAL_CAMERA_OFFSET_DEG:
        raise ValueError(
            f"traversal {name!r}: direction {direction!r} is not one of {list(_TRAVERSAL_CAMERA_OFFSET_DEG)}"
        )
    return direction


def _line_candidates(
    radius: float, extent: tuple[float, float], offsets: list[float], start_deg: float
) -> list[_Curve]:
    """Lines of heading `start_deg + 15 k` degrees from `extent[0]` R behind to `extent[1]` R ahead of the
    point `offset` R to the right of the centre, for each offset."""
    candidates = []
    for k in range(24):
        heading = start_deg + 15.0 * k
        along, right = _unit(heading), _unit(heading + 90.0)
        for offset in offsets:
            middle = offset * radius * right
            candidates.append(_segment(middle - extent[0] * radius * along, middle + extent[1] * radius * along))
    return candidates


def _traversal(request: _Request, rng: np.random.Generator) -> CameraPath:
    world, band = request.world, request.metadata.altitude_band
    direction = _traversal_direction(request.name)
    radius, start = world.radius_m, float(rng.uniform(0.0, 360.0))
    if direction in ("forward", "backward"):
        # Start (forward) or end (backward) farther out, so the camera faces the scene most of the way.
        extent = (1.3, 0.5) if direction == "forward" else (0.5, 1.3)
        candidates = _line_candidates(radius, extent, [0.0, 0.15, -0.15, 0.3, -0.3], start)
    else:
        # The camera looks to the right of the track (flying left) or to its left (flying right); put the
        # track on the other side of the centre so the camera looks across the scene.
        side = -0.6 if direction == "left" else 0.6
        candidates = _line_candidates(radius, (1.0, 1.0), [side, side * 0.8, side * 1.2], start)
    curve, z = _first_clear(world, candidates, _band_height(world, band))
    pitch = _pitch_to_ground(world, z, AIM_AHEAD_FRACTION * radius)
    aim = _aim_along(_TRAVERSAL_CAMERA_OFFSET_DEG[direction], pitch)
    return _video_path(_level(curve, z), aim, False, request.frames, request.timing.video_fps)


def _traverse_loop(request: _Request, rng: np.random.Generator) -> CameraPath:
    world = request.world
    radius, start = world.radius_m, float(rng.uniform(0.0, 180.0))
    candidates = [
        _superellipse(np.zeros(2), (0.6 * scale * radius, 0.4 * scale * radius), start + 15.0 * k)
        for scale in (1.0, 0.8, 1.2)
        for k in range(12)
    ]
    curve, z = _first_clear(world, candidates, _band_height(world, request.metadata.altitude_band))
    aim = _aim_along(0.0, _pitch_to_ground(world, z, AIM_AHEAD_FRACTION * radius))
    return _video_path(_level(curve, z), aim, True, request.frames, request.timing.video_fps)


def _bev(request: _Request, rng: np.random.Generator) -> CameraPath:
    world = request.world
    radius, start = world.radius_m, float(rng.uniform(0.0, 360.0))
    closed = request.metadata.motion_type is MotionType.BEV_ORBIT
    if closed:
        candidates = [_circle(np.zeros(2), 0.45 * radius, start, float(rng.choice([-1.0, 1.0])))]
    else:
        candidates = _line_candidates(radius, (1.0, 1.0), [0.0], start)
    curve, z = _first_clear(world, candidates, _band_height(world, AltitudeBand.HIGH))
    return _video_path(_level(curve, z), _aim_along(0.0, -90.0), closed, request.frames, request.timing.video_fps)


def _vertical(request: _Request, rng: np.random.Generator) -> CameraPath:
    world = request.world
    low = VERTICAL_START_FRACTION * world.size_m + float(world.centre[2])
    high = _band_height(world, AltitudeBand.HIGH)
    start = float(rng.uniform(0.0, 360.0))
    for lift in range(math.ceil(world.size_m) + 1):
        for k in range(12):
            xy = 1.2 * world.radius_m * _unit(start + 30.0 * k)
            bottom = max(low, float(world.height_at(xy[0], xy[1])) + CLEARANCE_M) + lift
            column = np.column_stack([np.tile(xy, (200, 1)), np.linspace(bottom, high + lift, 200)])
            if world.is_free(column, CLEARANCE_M).all():
                z0, z1 = (bottom, high + lift)
                if request.metadata.motion_type is MotionType.VERTICAL_DESCENT:
                    z0, z1 = z1, z0
                return _video_path(
                    _column(xy, z0, z1),
                    _aim_at(world.centre + np.array([0.0, 0.0, 0.05 * world.size_m])),
                    False,
                    request.frames,
                    request.timing.video_fps,
                )
    raise ValueError(f"no clear vertical flight found in world (seed {world.seed}, size {world.size_m} m)")


def _column(xy: FloatArray, z0: float, z1: float) -> Callable[[FloatArray], FloatArray]:
    def curve3(u: FloatArray) -> FloatArray:
        return np.column_stack([np.tile(xy, (len(u), 1)), z0 + u * (z1 - z0)])

    return curve3


def _scattered(request: _Request, rng: np.random.Generator) -> CameraPath:
    world, radius = request.world, request.world.radius_m
    altitude = _band_height(world, request.metadata.altitude_band)
    positions: list[FloatArray] = []
    targets: list[list[float]] = []
    for _ in range(1000 * request.frames):
        if len(positions) == request.frames:
            break
        azimuth = rng.uniform(0.0, 2.0 * np.pi)
        distance = rng.uniform(0.5, 1.25) * radius
        z = altitude * rng.uniform(0.85, 1.15)
        point = np.array([distance * np.cos(azimuth), distance * np.sin(azimuth), z])
        if not world.is_free(point[None, :], CLEARANCE_M)[0]:
            continue
        aim_angle, aim_distance = rng.uniform(0.0, 2.0 * np.pi), 0.5 * radius * np.sqrt(rng.uniform())
        target_xy = aim_distance * np.array([np.cos(aim_angle), np.sin(aim_angle)])
        positions.append(point)
        targets.append([*target_xy, float(world.height_at(target_xy[0], target_xy[1])) + 1.0])
    if len(positions) < request.frames:
        raise ValueError(f"{request.name}: found only {len(positions)} clear places for {request.frames} photos")
    position, target = np.array(positions), np.array(targets)
    order = np.argsort(np.arctan2(position[:, 1], position[:, 0]))  # fly round the scene
    yaw, pitch = _yaw_pitch_towards(position[order], target[order])
    return _still_path(position[order], yaw, pitch, request.timing.photo_interval_s)


def _panorama(request: _Request, rng: np.random.Generator) -> CameraPath:
    world, frames = request.world, request.frames
    if frames < PANORAMA_YAW_STEPS or frames % PANORAMA_YAW_STEPS:
        raise ValueError(f"{request.name}: a panorama takes rows of {PANORAMA_YAW_STEPS} photos, got {frames}")
    station = "abc".index(request.name[-1]) if request.name[-1] in "abc" else 0
    base = float(rng.uniform(0.0, 360.0)) + 120.0 * station
    candidates = [f * world.radius_m * _unit(base + da) for f in (0.45, 0.35, 0.55, 0.25) for da in (0.0, 20.0, -20.0)]
    altitude = _band_height(world, AltitudeBand.LOW_TO_MID)
    for lift in range(math.ceil(world.size_m) + 1):
        for xy in candidates:
            point = np.array([[xy[0], xy[1], altitude + lift]])
            if world.is_free(point, CLEARANCE_M)[0]:
                rows = frames // PANORAMA_YAW_STEPS
                pitches = np.linspace(-10.0, -60.0, rows) if rows > 1 else np.array([-25.0])
                start_yaw = float(rng.uniform(-180.0, 180.0))
                yaw = wrap_deg(start_yaw + 360.0 / PANORAMA_YAW_STEPS * np.arange(frames))
                pitch = np.repeat(pitches, PANORAMA_YAW_STEPS).astype(np.float64)
                return _still_path(np.repeat(point, frames, axis=0), yaw, pitch, request.timing.photo_interval_s)
    raise ValueError(f"no clear panorama station found in world (seed {world.seed}, size {world.size_m} m)")


_GENERATORS: Mapping[MotionType, Callable[[_Request, np.random.Generator], CameraPath]] = MappingProxyType(
    {
        MotionType.ORBIT: _orbit,
        MotionType.TRAVERSAL: _traversal,
        MotionType.TRAVERSE_LOOP: _traverse_loop,
        MotionType.BEV_ORBIT: _bev,
        MotionType.BEV_TRAVERSE: _bev,
        MotionType.VERTICAL_ASCENT: _vertical,
        MotionType.VERTICAL_DESCENT: _vertical,
        MotionType.SCATTERED: _scattered,
        MotionType.PANORAMA_360: _panorama,
    }
)


def plan_trajectory(
    world: World, name: str, frames: int, width: int, timing: Timing, rng: np.random.Generator
) -> PlannedTrajectory:
    """Plan catalogue trajectory `name` in `world`: `frames` shots at images `width` pixels wide.

    Raises:
        KeyError: `name` is not in the catalogue.
        ValueError: too few frames, a panorama count that is not a multiple of 8, or a flight that
            would be faster than `MAX_SPEED_MPS`.
    """
    metadata = scaled_metadata(name, width)
    if frames < 2:
        raise ValueError(f"{name}: at least 2 frames are needed, got {frames}")
    path = _GENERATORS[metadata.motion_type](_Request(world, name, metadata, frames, timing), rng)
    interval = 1.0 / timing.video_fps if metadata.capture_mode is CaptureMode.VIDEO_FRAMES else timing.photo_interval_s
    shot_times = np.arange(frames, dtype=np.float64) * interval
    return PlannedTrajectory(name=name, metadata=metadata, shot_times_s=shot_times, path=path)
