"""Write a scene of this package out as a processed PIVOT v1 scene folder, for the import tests.

The inverse of the import, spelled out here independently of `pivot_testbed.compat` (it must not call
the importer's conversions, or the tests would be circular):

- a vector of the ENU world (east, north, up) is (north, east, down) = (y, x, -z) in v1's NED world;
- v1 camera axes are OpenGL's: x right = OpenCV x, y up = -OpenCV y, z backward = -OpenCV z;
- the calibrated principal point is written in OpenCV's convention (COLMAP's minus half a pixel) and,
  as v1 did, a fisheye calibration loses k4; `camera_intrinsic_colmap` is written as v1's reader of
  `cameras.txt` left it: every value a string, COLMAP's four distortion parameters under k1 k2 p1 p2;
- v1's Chamfer numbers are computed here by brute force in v1's own frames (NED, OpenGL), with v1's
  default parameters (k = 1, s_t = AABB diagonal of the COLMAP centres, s_r = 180 deg, weights 1/2),
  rounded to 3 decimals;
- the COLMAP model is written by hand in COLMAP's text format, in the NED world (OpenCV cameras).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image
from scipy.spatial.transform import Rotation

from pivot_testbed.compat.v1_metadata import v1_entry
from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource, PoseSource
from pivot_testbed.scene.model import Intrinsics, Scene
from pivot_testbed.scene.points import PointCloud, read_points_ply, write_points_ply


def ned(vector_enu: np.ndarray) -> np.ndarray:
    """(east, north, up) -> (north, east, down)."""
    return np.array([vector_enu[1], vector_enu[0], -vector_enu[2]])


def v1_pose(world_from_cam_cv: np.ndarray) -> np.ndarray:
    """An ENU / OpenCV camera-to-world pose as v1 stores it: NED world, OpenGL camera axes."""
    rotation, centre = world_from_cam_cv[:3, :3], world_from_cam_cv[:3, 3]
    x_cv, y_cv, z_cv = rotation[:, 0], rotation[:, 1], rotation[:, 2]
    gl_axes_enu = (x_cv, -y_cv, -z_cv)
    out = np.eye(4)
    for column, axis in enumerate(gl_axes_enu):
        out[:3, column] = ned(axis)
    out[:3, 3] = ned(centre)
    return out


def ned_from_cam_cv(world_from_cam_cv: np.ndarray) -> np.ndarray:
    """The same camera in the NED world, OpenCV axes kept (what v1's COLMAP model holds)."""
    out = np.eye(4)
    for column in range(3):
        out[:3, column] = ned(world_from_cam_cv[:3, column])
    out[:3, 3] = ned(world_from_cam_cv[:3, 3])
    return out


def calibration_dict(intrinsics: Intrinsics) -> dict[str, Any]:
    """`camera_intrinsic_calibration` as v1 wrote it (numbers, OpenCV principal point, fisheye k4 lost)."""
    d = intrinsics.distortion
    fisheye = intrinsics.model is CameraModel.OPENCV_FISHEYE
    return {
        "camera_type": "OPENCV_FISHEYE" if fisheye else "OPENCV",
        "h": intrinsics.height,
        "w": intrinsics.width,
        "fl_x": intrinsics.fx,
        "fl_y": intrinsics.fy,
        "cx": intrinsics.cx - 0.5,
        "cy": intrinsics.cy - 0.5,
        "k1": d["k1"],
        "k2": d["k2"],
        "k3": d["k3"] if fisheye else 0,
        "p1": 0 if fisheye else d["p1"],
        "p2": 0 if fisheye else d["p2"],
    }


def colmap_dict(intrinsics: Intrinsics) -> dict[str, Any]:
    """`camera_intrinsic_colmap` as v1's `cameras.txt` reader left it: strings, positional keys."""
    p = intrinsics.params
    fisheye = intrinsics.model is CameraModel.OPENCV_FISHEYE
    return {
        "camera_type": "OPENCV_FISHEYE" if fisheye else "OPENCV",
        "w": str(intrinsics.width),
        "h": str(intrinsics.height),
        "fl_x": repr(p[0]),
        "fl_y": repr(p[1]),
        "cx": repr(p[2]),
        "cy": repr(p[3]),
        "k1": repr(p[4]),
        "k2": repr(p[5]),
        "k3": 0,
        "p1": repr(p[6]),
        "p2": repr(p[7]),
    }


def v1_angle_deg(rotation_a: np.ndarray, rotation_b: np.ndarray) -> float:
    cosine = (np.trace(rotation_a.T @ rotation_b) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, cosine))))


def v1_chamfer(a: list[np.ndarray], b: list[np.ndarray], scale_t: float) -> dict[str, float]:
    """v1's directed distances D(a -> b) (t, r, tr), by brute force, unrounded."""
    out = {}
    for variant in ("t", "r", "tr"):
        nearest = []
        for pose_a in a:
            distances = []
            for pose_b in b:
                d_t = float(np.linalg.norm(pose_a[:3, 3] - pose_b[:3, 3])) / scale_t
                d_r = v1_angle_deg(pose_a[:3, :3], pose_b[:3, :3]) / 180.0
                distances.append({"t": d_t, "r": d_r, "tr": 0.5 * d_t + 0.5 * d_r}[variant])
            nearest.append(min(distances))
        out[variant] = float(np.mean(nearest))
    return out


def _write_image(source: Path | None, target: Path, intrinsics: Intrinsics, number: int) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    if source is not None and source.is_file():
        with Image.open(source) as image:
            image.convert("RGB").save(target, format="JPEG", quality=92)
        return
    rng = np.random.default_rng(number)
    v, u = np.mgrid[0 : intrinsics.height, 0 : intrinsics.width]
    base = np.stack([u * 255 / intrinsics.width, v * 255 / intrinsics.height, np.full_like(u, number * 9 % 255)], -1)
    pixels = np.clip(base + rng.normal(0, 8, base.shape), 0, 255).astype(np.uint8)
    Image.fromarray(pixels).save(target, format="JPEG", quality=90)


def _write_colmap_text_model(
    folder: Path, scene: Scene, registered: dict[str, list[int]], points_ned: np.ndarray, colors: np.ndarray
) -> None:
    """cameras.txt, images.txt, points3D.txt of COLMAP's text format (NED world, OpenCV cameras)."""
    folder.mkdir(parents=True, exist_ok=True)
    cameras, images = [], []
    image_id = 1
    for camera_id, trajectory in enumerate(scene.trajectories, start=1):
        intrinsics = (
            trajectory.intrinsics.get(IntrinsicsSource.OPTIMIZED) or trajectory.intrinsics[IntrinsicsSource.CALIBRATED]
        )
        params = " ".join(repr(p) for p in intrinsics.params)
        cameras.append(f"{camera_id} {intrinsics.model.value} {intrinsics.width} {intrinsics.height} {params}")
        for index in registered.get(trajectory.name, []):
            frame = trajectory.frames[index]
            cam_from_world = np.linalg.inv(ned_from_cam_cv(frame.poses[PoseSource.OPTIMIZED].matrix))
            qx, qy, qz, qw = Rotation.from_matrix(cam_from_world[:3, :3]).as_quat()
            tx, ty, tz = cam_from_world[:3, 3]
            name = f"{trajectory.name}/frame_{index:06d}.JPG"
            values = " ".join(repr(float(v)) for v in (qw, qx, qy, qz, tx, ty, tz))
            images.append(f"{image_id} {values} {camera_id} {name}\n\n")
            image_id += 1
    (folder / "cameras.txt").write_text(
        "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
        f"# Number of cameras: {len(cameras)}\n" + "\n".join(cameras) + "\n"
    )
    (folder / "images.txt").write_text(
        "# Image list with two lines of data per image:\n#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
        f"#   POINTS2D[] as (X, Y, POINT3D_ID)\n# Number of images: {len(images)}, mean observations per image: 0\n"
        + "".join(images)
    )
    lines = [
        f"{i + 1} {x!r} {y!r} {z!r} {r} {g} {b} 0.5"
        for i, ((x, y, z), (r, g, b)) in enumerate(zip(points_ned.tolist(), colors.tolist(), strict=True))
    ]
    (folder / "points3D.txt").write_text(
        "# 3D point list with one line of data per point:\n"
        "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
        f"# Number of points: {len(lines)}, mean track length: 0\n" + "\n".join(lines) + "\n"
    )


def write_v1_scene(
    scene: Scene,
    out: Path,
    scene_dir: Path | None = None,
    *,
    drop_colmap: dict[str, set[int]] | None = None,
    with_model: bool = True,
) -> dict[str, Any]:
    """Write `scene` (ENU, OpenCV) as the v1 scene folder `out`; returns the scene_data.json document.

    Frames the scene left unregistered, and those `drop_colmap` names (trajectory -> frame indices),
    get no `colmap_pose_c2w`. Images come from `scene_dir` (re-encoded as JPEG) or are generated.
    """
    drop = drop_colmap or {}
    registered: dict[str, list[int]] = {}
    for trajectory in scene.trajectories:
        registered[trajectory.name] = [
            i for i, f in enumerate(trajectory.frames) if f.registered and i not in drop.get(trajectory.name, set())
        ]
    colmap_poses = {
        t.name: [v1_pose(t.frames[i].poses[PoseSource.OPTIMIZED].matrix) for i in registered[t.name]]
        for t in scene.trajectories
    }
    centres = np.array([pose[:3, 3] for poses in colmap_poses.values() for pose in poses])
    aabb = float(np.linalg.norm(centres.max(axis=0) - centres.min(axis=0)))
    diameter = max(float(np.linalg.norm(a - b)) for a in centres for b in centres)
    names = sorted(t.name for t in scene.trajectories)

    trajectories: dict[str, Any] = {}
    number = 0
    for t_index, trajectory in enumerate(scene.trajectories):
        calibrated = trajectory.intrinsics[IntrinsicsSource.CALIBRATED]
        optimized = trajectory.intrinsics.get(IntrinsicsSource.OPTIMIZED)
        frames = []
        for index, frame in enumerate(trajectory.frames):
            file_name = f"trajectories/{trajectory.name}/frame_{index:06d}.JPG"
            _write_image(None if scene_dir is None else scene_dir / frame.image, out / file_name, calibrated, number)
            number += 1
            entry: dict[str, Any] = {
                "file_name": file_name,
                "measured_pose_c2w": v1_pose(frame.poses[PoseSource.MEASURED].matrix).tolist(),
            }
            if index in registered[trajectory.name]:
                entry["colmap_pose_c2w"] = v1_pose(frame.poses[PoseSource.OPTIMIZED].matrix).tolist()
                entry.update({"rot_error": 1.5, "rot_error_yaw": 1.0, "rot_error_pitch": -0.5, "rot_error_roll": 0.25})
                entry.update({"camera_center_error_distance": 2.0, "camera_center_error_x": 1.0})
                entry.update({"camera_center_error_y": -1.0, "camera_center_error_z": 1.4142})
            frames.append(entry)
        metrics = {}
        for reference in names:
            if colmap_poses[trajectory.name] and colmap_poses[reference]:
                values = v1_chamfer(colmap_poses[trajectory.name], colmap_poses[reference], aabb)
                metrics[reference] = {
                    f"directed_norm_chamfer_{variant}_distance": round(values[variant], 3)
                    for variant in ("tr", "t", "r")
                }
        unregistered = len(trajectory.frames) - len(registered[trajectory.name])
        trajectories[trajectory.name] = {
            **v1_entry(trajectory.metadata),
            "sampling_method": "distance_and_rot",
            "sample_details": {"min_distance_m": 0.3, "min_rotation_degree": 10},
            "color_name": f"colour_{t_index}",
            "color_value": [t_index, 2 * t_index, 3 * t_index],
            "fov_h": 65.0,
            "fov_v": 40.0,
            "fov_diag": 72.0,
            "camera_intrinsic_calibration": calibration_dict(calibrated),
            "camera_intrinsic_colmap": None
            if optimized is None or not registered[trajectory.name]
            else colmap_dict(optimized),
            "average_rot_error": 1.5,
            "average_cam_center_error_distance": 2.0,
            "missing_colmap_frames": unregistered,
            "number_frames_in_traj": len(trajectory.frames),
            "frames": frames,
            "trajectory_metrics": metrics,
        }

    if scene_dir is not None and scene.points is not None:
        cloud = read_points_ply(scene_dir / scene.points)
    else:
        rng = np.random.default_rng(3)
        cloud = PointCloud(rng.normal(0.0, 10.0, (50, 3)), rng.integers(0, 255, (50, 3), dtype=np.uint8))
    points_ned = np.array([ned(p) for p in cloud.positions_m]).reshape(-1, 3)
    write_points_ply(out / "sparse_model.ply", PointCloud(points_ned, cloud.colors_rgb))
    if with_model:
        sparse = out / "PYCOLMAP_soft_prior" / "sparse"
        _write_colmap_text_model(sparse / "0", scene, registered, points_ned, cloud.colors_rgb)
        first = scene.trajectories[0].name
        _write_colmap_text_model(
            sparse / "1", scene, {first: registered[first][:2]}, points_ned[:5], cloud.colors_rgb[:5]
        )
        (out / "PYCOLMAP_soft_prior" / "database.db").write_bytes(b"not a real database")
    total = sum(len(t.frames) for t in scene.trajectories)
    document = {
        "trajectories": trajectories,
        "pointcloud": "sparse_model.ply",
        "total_frames_number": total,
        "scene_diameter": round(diameter, 3),
        "aabb_diagonal": round(aabb, 3),
        "colmap_reg_frames_number": sum(len(v) for v in registered.values()),
        "colmap_per_image_observation": [100] * sum(len(v) for v in registered.values()),
        "pointcloud_number": len(cloud),
        "observations": 4 * len(cloud),
        "mean_track_length": 4.0,
        "mean_observations_per_image": 100.0,
        "mean_reprojection_error_px": 0.75,
    }
    (out / "scene_data.json").write_text(json.dumps(document, indent=4))
    return document
