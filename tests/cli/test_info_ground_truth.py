"""`pivot info --ground-truth` with true cameras from outside: a poses CSV or a COLMAP model folder."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from pivot_testbed.cli.main import app
from pivot_testbed.geometry.errors import pose_errors
from pivot_testbed.geometry.frames import invert_pose
from pivot_testbed.geometry.geodesy import reexpress_poses
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene
from pivot_testbed.scene.model import GeodeticOrigin, Scene

runner = CliRunner()


@pytest.fixture(scope="module")
def scene() -> Scene:
    return example_scene(frames_per_trajectory=8)


@pytest.fixture()
def scene_dir(tmp_path: Path, scene: Scene) -> Path:
    save_scene(scene, tmp_path / "scene")
    return tmp_path / "scene"


def _truth(scene: Scene) -> tuple[list[str], np.ndarray]:
    frames = list(scene.frames())
    return [f.image.removeprefix("images/") for f in frames], np.array(
        [f.poses[PoseSource.TRUE].matrix for f in frames]
    )


def _write_csv(path: Path, scene: Scene) -> None:
    """The true poses as a generic-adapter CSV: ENU about another origin (60 m away), quaternions."""
    origin = GeodeticOrigin(
        latitude_deg=scene.origin.latitude_deg + 5e-4, longitude_deg=scene.origin.longitude_deg, height_m=400.0
    )
    names, poses = _truth(scene)
    moved = reexpress_poses(poses, scene.origin, origin)
    lines = [f"# origin: {origin.latitude_deg}, {origin.longitude_deg}, {origin.height_m}"]
    lines.append("image,east_m,north_m,up_m,qw,qx,qy,qz,horizontal_accuracy_m")
    for name, pose in zip(names, moved, strict=True):
        x, y, z, w = Rotation.from_matrix(pose[:3, :3]).as_quat()
        lines.append(
            f"{name},{pose[0, 3]:.17g},{pose[1, 3]:.17g},{pose[2, 3]:.17g},{w:.17g},{x:.17g},{y:.17g},{z:.17g},0.02"
        )
    path.write_text("\n".join(lines) + "\n")


def _write_colmap(folder: Path, scene: Scene, scale: float) -> None:
    """The true cameras as a COLMAP text model in another frame: rotated, shifted and scaled."""
    names, poses = _truth(scene)
    rotation = Rotation.from_euler("zyx", [40.0, 10.0, -5.0], degrees=True).as_matrix()
    folder.mkdir()
    (folder / "cameras.txt").write_text("1 PINHOLE 320 240 250 250 160 120\n")
    (folder / "points3D.txt").write_text("")
    lines = []
    for image_id, (name, pose) in enumerate(zip(names, poses, strict=True), start=1):
        moved = pose.copy()
        moved[:3, :3] = rotation @ pose[:3, :3]
        moved[:3, 3] = scale * rotation @ pose[:3, 3] + [100.0, -20.0, 5.0]
        cam_from_world = invert_pose(moved)
        x, y, z, w = Rotation.from_matrix(cam_from_world[:3, :3]).as_quat()
        t = cam_from_world[:3, 3]
        lines += [f"{image_id} {w:.17g} {x:.17g} {y:.17g} {z:.17g} {t[0]:.17g} {t[1]:.17g} {t[2]:.17g} 1 {name}", ""]
    (folder / "images.txt").write_text("\n".join(lines) + "\n")


def _info(scene_dir: Path, truth: Path) -> dict:
    result = runner.invoke(app, ["info", str(scene_dir), "--json", "--ground-truth", str(truth)])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_poses_csv_scores_the_scene_in_its_own_world(scene_dir: Path, scene: Scene, tmp_path: Path) -> None:
    _write_csv(tmp_path / "truth.csv", scene)
    summary = _info(scene_dir, tmp_path / "truth.csv")
    assert summary["ground_truth"]["kind"] == "poses_csv"
    assert summary["ground_truth"]["matched_frames"] == summary["frames"]
    registered = [f for f in scene.frames() if f.registered]
    direct = pose_errors(
        np.array([f.poses[PoseSource.OPTIMIZED].matrix for f in registered]),
        np.array([f.poses[PoseSource.TRUE].matrix for f in registered]),
    )
    optimized = summary["accuracy"]["optimized"]
    assert optimized["frames"] == len(registered)
    assert optimized["translation_median_m"] == pytest.approx(float(np.median(direct.translation_m)), abs=1e-6)
    assert optimized["rotation_median_deg"] == pytest.approx(float(np.median(direct.rotation_deg)), abs=1e-5)
    assert optimized["tilt_median_deg"] == pytest.approx(float(np.median(direct.tilt_deg)), abs=1e-5)
    measured = summary["accuracy"]["measured"]
    assert measured["frames"] == summary["frames"] and measured["translation_median_m"] > 1.0  # 1.5 m GPS noise
    assert optimized["after_sim3"]["translation_median_m"] <= optimized["translation_median_m"] + 1e-9
    assert optimized["relative"]["pairs"] > 10 and optimized["relative"]["rotation_median_deg"] < 0.5

    table = runner.invoke(app, ["info", str(scene_dir), "--ground-truth", str(tmp_path / "truth.csv")])
    assert table.exit_code == 0 and "poses_csv" in table.output and "Sim3" in table.output


def test_colmap_model_of_true_cameras_in_another_frame(scene_dir: Path, scene: Scene, tmp_path: Path) -> None:
    _write_csv(tmp_path / "truth.csv", scene)
    _write_colmap(tmp_path / "true_model", scene, scale=2.5)
    in_world = _info(scene_dir, tmp_path / "truth.csv")["accuracy"]["optimized"]
    summary = _info(scene_dir, tmp_path / "true_model")
    assert summary["ground_truth"]["kind"] == "colmap_model"
    other = summary["accuracy"]["optimized"]
    assert other["translation_median_m"] > 50.0  # unaligned: another frame
    # the shape is the same whatever frame the truth is in; translations in the truth's unit (x 2.5)
    assert other["after_sim3"]["rotation_median_deg"] == pytest.approx(in_world["after_sim3"]["rotation_median_deg"])
    assert other["after_sim3"]["translation_median_m"] == pytest.approx(
        2.5 * in_world["after_sim3"]["translation_median_m"], rel=1e-6
    )
    assert other["after_sim3"]["scale"] == pytest.approx(2.5 * in_world["after_sim3"]["scale"], rel=1e-6)
    assert other["relative"]["rotation_median_deg"] == pytest.approx(in_world["relative"]["rotation_median_deg"])


def test_bad_ground_truth_files_exit_2_naming_the_problem(scene_dir: Path, scene: Scene, tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("image,latitude_deg,longitude_deg,height_m,yaw_deg,pitch_deg,roll_deg,colour\n")
    result = runner.invoke(app, ["info", str(scene_dir), "--ground-truth", str(bad)])
    assert result.exit_code == 2 and "unknown column(s) ['colour']" in result.output
    elsewhere = tmp_path / "elsewhere.csv"
    elsewhere.write_text(
        "image,latitude_deg,longitude_deg,height_m,yaw_deg,pitch_deg,roll_deg\nIMG_1.JPG,46,7,500,0,-90,0\n"
    )
    result = runner.invoke(app, ["info", str(scene_dir), "--ground-truth", str(elsewhere)])
    assert result.exit_code == 2 and "none of its 1 images" in result.output and "IMG_1.JPG" in result.output
    result = runner.invoke(app, ["info", str(scene_dir), "--ground-truth", str(tmp_path / "truth.txt")])
    assert result.exit_code == 2 and "not found" in result.output
