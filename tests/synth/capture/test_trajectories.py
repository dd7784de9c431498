"""Trajectory generators: the v1 catalogue, clearance, the camera direction of every type, the presets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pivot_testbed.geometry import geodesic_angle_deg
from pivot_testbed.scene.enums import CaptureMode, MotionType
from pivot_testbed.synth.presets import PRESETS, PresetName
from pivot_testbed.synth.trajectories import (
    CATALOGUE,
    CLEARANCE_M,
    MAX_SPEED_MPS,
    PlannedTrajectory,
    Timing,
    plan_trajectory,
    scaled_resolution,
    v1_metadata_entry,
)
from pivot_testbed.synth.world import World, make_world

TIMING = Timing(video_fps=1.0)


@pytest.fixture(scope="module", params=[(40.0, 0), (60.0, 1)], ids=["40m-seed0", "60m-seed1"])
def planned(request: pytest.FixtureRequest) -> tuple[World, dict[str, PlannedTrajectory]]:
    size_m, seed = request.param
    world = make_world(seed, size_m)
    trajectories = {}
    for name in CATALOGUE:
        frames = 16 if name.startswith("panorama") else 20
        trajectories[name] = plan_trajectory(world, name, frames, 320, TIMING, np.random.default_rng(7))
    return world, trajectories


def _axes(trajectory: PlannedTrajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    poses = trajectory.shots.world_from_cam
    return poses[:, :3, 0], poses[:, :3, 2], poses[:, :3, 3]  # camera right, optical axis, centre


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_catalogue_is_v1(fixtures_dir: Path) -> None:
    v1 = json.loads((fixtures_dir / "pivot_v1" / "trajectories_metadata.json").read_text())
    assert list(CATALOGUE) == list(v1)
    for name, entry in v1.items():
        ours = v1_metadata_entry(CATALOGUE[name])
        assert ours.pop("capture_device") == "dji_drone_mini_4_pro"
        assert ours == entry, name


@pytest.mark.parametrize(
    ("aspect", "width", "expected"),
    [("16:9", 320, (320, 180)), ("16:9", 640, (640, 360)), ("4:3", 320, (320, 240)), ("4:3", 640, (640, 480))],
)
def test_scaled_resolution(aspect: str, width: int, expected: tuple[int, int]) -> None:
    assert scaled_resolution(aspect, width) == expected


def test_every_camera_centre_is_clear(planned: tuple[World, dict[str, PlannedTrajectory]]) -> None:
    world, trajectories = planned
    for name, trajectory in trajectories.items():
        # dense along the path, not only at the shots: the drone flies between them
        states = trajectory.path.states(np.linspace(0.0, trajectory.path.duration_s, 400))
        assert world.is_free(states.position_enu_m, CLEARANCE_M - 1e-6).all(), name
        assert trajectory.metadata.resolution[0] == 320


def test_orbits_look_in_or_out(planned: tuple[World, dict[str, PlannedTrajectory]]) -> None:
    world, trajectories = planned
    for name in ("orbit_inward_low", "orbit_inward_mid", "orbit_inward_high"):
        _, axis, centre = _axes(trajectories[name])
        target = world.centre + np.array([0.0, 0.0, 0.05 * world.size_m])
        assert np.allclose(np.einsum("ij,ij->i", axis, _unit(target - centre)), 1.0), name
        np.testing.assert_allclose(np.hypot(centre[:, 0], centre[:, 1]), 1.5 * world.radius_m)
    for name in ("orbit_outward_low", "orbit_outward_mid", "orbit_outward_high"):
        _, axis, centre = _axes(trajectories[name])
        radial = _unit(centre[:, :2])
        assert np.allclose(np.einsum("ij,ij->i", _unit(axis[:, :2]), radial), 1.0), name
    # a closed orbit's frames spread evenly over the whole circle
    _, _, centre = _axes(trajectories["orbit_inward_low"])
    azimuth = np.unwrap(np.arctan2(centre[:, 1], centre[:, 0]))
    np.testing.assert_allclose(np.abs(np.diff(azimuth)), 2 * np.pi / 20, rtol=1e-6)
    assert np.ptp(centre[:, 2]) == 0.0


@pytest.mark.parametrize(
    ("name", "along", "sideways"),
    [
        ("traversal_forward_low", 1.0, 0.0),
        ("traversal_backward_low", -1.0, 0.0),
        ("traversal_left_low", 0.0, -1.0),
        ("traversal_right_low", 0.0, 1.0),
        ("traversal_forward_high", 1.0, 0.0),
        ("traverse_loop_low", 1.0, 0.0),
    ],
)
def test_traversal_direction_is_the_way_the_drone_flies_seen_from_the_camera(
    planned: tuple[World, dict[str, PlannedTrajectory]], name: str, along: float, sideways: float
) -> None:
    _, trajectories = planned
    trajectory = trajectories[name]
    right, axis, _ = _axes(trajectory)
    motion = _unit(trajectory.shots.velocity_enu_mps[:, :2])
    np.testing.assert_allclose(np.einsum("ij,ij->i", motion, _unit(axis[:, :2])), along, atol=0.02)
    np.testing.assert_allclose(np.einsum("ij,ij->i", motion, _unit(right[:, :2])), sideways, atol=0.02)


def test_birds_eye_is_nadir_and_vertical_flights_look_at_the_centre(
    planned: tuple[World, dict[str, PlannedTrajectory]],
) -> None:
    world, trajectories = planned
    for name in ("bev_orbit_area", "bev_traverse_area"):
        _, axis, _ = _axes(trajectories[name])
        np.testing.assert_allclose(axis, np.tile([0.0, 0.0, -1.0], (len(axis), 1)), atol=1e-12)
    for name, sign in (("rocket_upward", 1.0), ("rocket_downward", -1.0)):
        _, axis, centre = _axes(trajectories[name])
        assert np.ptp(centre[:, :2], axis=0).max() == 0.0
        assert np.all(sign * np.diff(centre[:, 2]) > 0)
        target = world.centre + np.array([0.0, 0.0, 0.05 * world.size_m])
        assert np.allclose(np.einsum("ij,ij->i", axis, _unit(target - centre)), 1.0)


def test_stills_hover_and_panoramas_sweep_360(planned: tuple[World, dict[str, PlannedTrajectory]]) -> None:
    _, trajectories = planned
    for name in ("scattered_low", "scattered_mid", "scattered_high"):
        shots = trajectories[name].shots
        assert np.all(shots.velocity_enu_mps == 0.0)
        assert len(np.unique(shots.position_enu_m, axis=0)) == 20
        assert np.all(shots.pitch_deg < 0.0)
    stations = []
    for name in ("panorama_360_station_a", "panorama_360_station_b", "panorama_360_station_c"):
        shots = trajectories[name].shots
        assert len(np.unique(shots.position_enu_m, axis=0)) == 1
        stations.append(shots.position_enu_m[0])
        yaw_steps = np.diff(shots.yaw_deg.reshape(2, 8), axis=1) % 360.0
        np.testing.assert_allclose(yaw_steps, 45.0, atol=1e-9)
        np.testing.assert_allclose(shots.pitch_deg.reshape(2, 8)[:, 0], [-10.0, -60.0])
    assert len(np.unique(np.round(stations, 6), axis=0)) == 3


def test_planning_is_deterministic() -> None:
    world = make_world(2, 50.0)
    first, second = (
        plan_trajectory(world, "traverse_loop_low", 24, 320, TIMING, np.random.default_rng(11)) for _ in range(2)
    )
    assert np.array_equal(first.shots.world_from_cam, second.shots.world_from_cam)


@pytest.mark.parametrize("preset_name", list(PresetName))
def test_presets_keep_every_video_frame_and_fly_within_limits(preset_name: PresetName) -> None:
    from pivot_testbed.synth.capture import plan_capture
    from pivot_testbed.synth.presets import SynthConfig

    preset = PRESETS[preset_name]
    plan = plan_capture(SynthConfig(preset))
    assert plan.frame_count == preset.frame_count
    for flight in plan.flights:
        trajectory = flight.trajectory
        width, height = trajectory.metadata.resolution
        assert width == preset.width
        assert height == (width * 3 // 4 if trajectory.metadata.aspect_ratio == "4:3" else width * 9 // 16)
        if trajectory.metadata.capture_mode is not CaptureMode.VIDEO_FRAMES:
            continue
        poses = trajectory.shots.world_from_cam
        moved_m = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
        turned_deg = geodesic_angle_deg(poses[:-1, :3, :3], poses[1:, :3, :3])
        assert np.all((moved_m >= 0.3) | (turned_deg >= 10.0)), trajectory.name
        assert np.linalg.norm(trajectory.shots.velocity_enu_mps, axis=1).max() <= MAX_SPEED_MPS


def test_preset_contents() -> None:
    tiny, demo, full = (PRESETS[p] for p in PresetName)
    assert 3 <= len(tiny.trajectories) <= 4 and 50 <= tiny.frame_count <= 70
    assert 200 <= demo.frame_count <= 300
    demo_types = {CATALOGUE[t.name].motion_type for t in demo.trajectories}
    assert {MotionType.ORBIT, MotionType.TRAVERSAL, MotionType.TRAVERSE_LOOP, MotionType.BEV_ORBIT,
            MotionType.SCATTERED, MotionType.PANORAMA_360} <= demo_types  # fmt: skip
    assert "orbit_outward_low" in {t.name for t in demo.trajectories}
    assert [t.name for t in full.trajectories] == list(CATALOGUE)


def test_bad_requests() -> None:
    world = make_world(0, 40.0)
    rng = np.random.default_rng(0)
    with pytest.raises(KeyError, match="unknown trajectory"):
        plan_trajectory(world, "orbit_sideways_low", 20, 320, TIMING, rng)
    with pytest.raises(ValueError, match="at least 2 frames"):
        plan_trajectory(world, "orbit_inward_low", 1, 320, TIMING, rng)
    with pytest.raises(ValueError, match="rows of 8"):
        plan_trajectory(world, "panorama_360_station_a", 12, 320, TIMING, rng)
    with pytest.raises(ValueError, match="too fast"):
        plan_trajectory(world, "orbit_inward_low", 3, 320, TIMING, rng)
    with pytest.raises(ValueError, match="video_fps"):
        Timing(video_fps=0.0)
