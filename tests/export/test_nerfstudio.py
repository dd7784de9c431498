"""The nerfstudio export read back: poses, intrinsics, splits, points, downscales and camera-model mixing."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from pivot_testbed.export import (
    ExportCondition,
    ExportFormat,
    ExportOptions,
    ExportResult,
    Holdout,
    MixedModels,
    Roles,
    export_scene,
)
from pivot_testbed.geometry.frames import opencv_from_opengl_pose
from pivot_testbed.scene.enums import IntrinsicsSource
from pivot_testbed.scene.io import load_scene
from pivot_testbed.scene.model import Scene
from pivot_testbed.scene.points import read_points_ply
from tests.export.roundtrip import expected_poses, read_json, undo_points, undo_similarity
from tests.export.scenes import POINTS, with_fisheye

POSE_CONDITIONS = ("OO", "OM", "MO", "MM", "TT", "TM", "MT", "TO", "OT")


def _export(
    scene_dir: Path, out: Path, poses: str, intrinsics: str = "optimized", unregistered: str = "drop", **options: Any
) -> ExportResult:
    condition = ExportCondition.parse(poses, intrinsics, unregistered=unregistered)
    return export_scene(scene_dir, out, ExportOptions(format=ExportFormat.NERFSTUDIO, condition=condition, **options))


@pytest.mark.parametrize("intrinsics", [s.value for s in IntrinsicsSource])
@pytest.mark.parametrize("poses", POSE_CONDITIONS)
def test_round_trip_gives_each_frames_chosen_pose_and_intrinsics(
    tmp_path: Path, scene_dir: Path, poses: str, intrinsics: str
) -> None:
    out = tmp_path / "out"
    _export(scene_dir, out, poses, intrinsics, unregistered="fallback-measured" if poses == "OT" else "drop")
    scene = load_scene(scene_dir)
    transforms, manifest = read_json(out / "transforms.json"), read_json(out / "manifest.json")
    assert transforms["applied_scale"] == 1.0 and transforms["orientation_override"] == "none"
    assert transforms["camera_model"] == "OPENCV"
    expected = expected_poses(scene, manifest)
    assert len(transforms["frames"]) == len(expected) > 0
    for entry in transforms["frames"]:
        frame_id = entry["pivot_frame_id"]
        world_from_cam = undo_similarity(
            transforms["applied_transform"], opencv_from_opengl_pose(entry["transform_matrix"])
        )
        np.testing.assert_allclose(world_from_cam, expected[frame_id], atol=1e-9)
        source = scene.trajectory(frame_id.split("/")[0]).intrinsics[IntrinsicsSource(intrinsics)]
        fx, fy, cx, cy, k1, k2, p1, p2 = source.params
        assert [entry[k] for k in ("fl_x", "fl_y", "cx", "cy", "w", "h")] == [fx, fy, cx, cy, 320, 180]
        assert [entry[k] for k in ("k1", "k2", "k3", "k4", "p1", "p2")] == [k1, k2, 0.0, 0.0, p1, p2]
        assert (out / entry["file_path"]).is_file()


def test_splits_match_the_manifest(tmp_path: Path, scene_dir: Path) -> None:
    out = tmp_path / "out"
    _export(scene_dir, out, "OM", roles=Roles(holdout=Holdout(fraction=0.25), seed=5))
    transforms, manifest = read_json(out / "transforms.json"), read_json(out / "manifest.json")
    by_split: dict[str, list[str]] = {}
    for record in manifest["frames"]:
        by_split.setdefault(record["split"], []).append(record["image"])
    assert transforms["train_filenames"] == by_split["train"]
    assert sorted(transforms["val_filenames"]) == sorted(by_split["seen"] + by_split["unseen"])
    assert transforms["test_filenames"] == transforms["val_filenames"]
    assert all(image is None for image in by_split["dropped"])
    assert {e["file_path"] for e in transforms["frames"]} == set(
        transforms["train_filenames"] + transforms["val_filenames"]
    )


def test_a_frame_sharing_its_pose_source_gets_the_identical_matrix(tmp_path: Path, scene_dir: Path) -> None:
    def matrices(poses: str, intrinsics: str) -> dict[str, np.ndarray]:
        out = tmp_path / f"{poses}_{intrinsics}"
        _export(scene_dir, out, poses, intrinsics)
        document = read_json(out / "transforms.json")
        return {e["pivot_frame_id"]: np.asarray(e["transform_matrix"]) for e in document["frames"]}

    oo, oo_calibrated = matrices("OO", "optimized"), matrices("OO", "calibrated")
    om, mm = matrices("OM", "optimized"), matrices("MM", "optimized")
    assert oo.keys() == oo_calibrated.keys()
    for frame_id in oo:
        np.testing.assert_array_equal(oo[frame_id], oo_calibrated[frame_id])
        np.testing.assert_array_equal(oo[frame_id][:3, 3], om[frame_id][:3, 3])  # same translation source
        np.testing.assert_array_equal(om[frame_id][:3, :3], mm[frame_id][:3, :3])  # same rotation source


def test_sparse_points_are_normalized_like_the_poses(tmp_path: Path, scene_dir: Path) -> None:
    out = tmp_path / "out"
    _export(scene_dir, out, "OO")
    transforms = read_json(out / "transforms.json")
    assert transforms["ply_file_path"] == "sparse_pc.ply"
    exported = read_points_ply(out / "sparse_pc.ply")
    original = read_points_ply(scene_dir / POINTS)
    np.testing.assert_allclose(
        undo_points(transforms["applied_transform"], exported.positions_m), original.positions_m, atol=1e-4
    )
    np.testing.assert_array_equal(exported.colors_rgb, original.colors_rgb)


def test_no_points_no_ply(tmp_path: Path, scene: Scene, make_scene_dir: Callable[..., Path]) -> None:
    result = _export(make_scene_dir(scene, with_points=False), tmp_path / "out", "OO")
    assert "ply_file_path" not in read_json(tmp_path / "out" / "transforms.json")
    assert result.manifest["points"] is None and not (tmp_path / "out" / "sparse_pc.ply").exists()


def test_downscales_follow_nerfstudios_convention(tmp_path: Path, scene_dir: Path) -> None:
    out = tmp_path / "out"
    _export(scene_dir, out, "OO", downscales=(2, 3))
    transforms = read_json(out / "transforms.json")
    entry = transforms["frames"][0]
    name = Path(entry["file_path"]).name
    full = np.asarray(Image.open(out / entry["file_path"]), dtype=np.float64)
    for factor, size in ((2, (160, 90)), (3, (106, 60))):
        reduced = Image.open(out / f"images_{factor}" / name)
        assert reduced.size == size
        w, h = size
        blocks = full[: h * factor, : w * factor].reshape(h, factor, w, factor, 3).mean(axis=(1, 3))
        assert np.abs(np.asarray(reduced, np.float64) - blocks).mean() < 3.0  # JPEG re-encoding only
    eval_camera = read_json(out / "eval_cameras.json")["cameras"][0]
    scaled = eval_camera["downscaled"]["2"]
    assert (scaled["width"], scaled["height"]) == (160, 90)
    np.testing.assert_allclose(scaled["params"][:4], np.asarray(eval_camera["intrinsics"]["params"][:4]) / 2)
    assert scaled["params"][4:] == eval_camera["intrinsics"]["params"][4:]
    assert (out / scaled["image"]).is_file()


def test_images_are_hard_linked_else_copied(tmp_path: Path, scene_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    result = _export(scene_dir, tmp_path / "linked", "OO")
    frame = result.frames[0]
    assert (tmp_path / "linked" / frame.image).stat().st_ino == (scene_dir / frame.source_image).stat().st_ino
    assert result.manifest["images"]["linked"] == len(result.frames) and result.manifest["images"]["copied"] == 0

    def no_link(source: object, target: object) -> None:
        raise OSError("cross-device link")

    monkeypatch.setattr("pivot_testbed.fsutil.os.link", no_link)
    copied = _export(scene_dir, tmp_path / "copied", "OO")
    assert copied.manifest["images"]["copied"] == len(copied.frames)
    image = copied.frames[0]
    assert (tmp_path / "copied" / image.image).read_bytes() == (scene_dir / image.source_image).read_bytes()


def test_mixed_models_are_an_error_by_default(
    tmp_path: Path, scene: Scene, make_scene_dir: Callable[..., Path]
) -> None:
    mixed = make_scene_dir(with_fisheye(scene, "traversal_forward_low"))
    with pytest.raises(ValueError) as error:
        _export(mixed, tmp_path / "out", "OO")
    message = str(error.value)
    assert "OPENCV (orbit_inward_low, orbit_inward_mid, orbit_outward_low)" in message
    assert "OPENCV_FISHEYE (traversal_forward_low)" in message and "--mixed-models per-frame" in message
    assert not (tmp_path / "out").exists()


def test_mixed_models_per_frame(tmp_path: Path, scene: Scene, make_scene_dir: Callable[..., Path]) -> None:
    mixed = make_scene_dir(with_fisheye(scene, "traversal_forward_low"))
    _export(mixed, tmp_path / "out", "OO", mixed_models=MixedModels.PER_FRAME)
    transforms = read_json(tmp_path / "out" / "transforms.json")
    assert transforms["camera_model"] == "PER_FRAME"
    models = {e["pivot_frame_id"].split("/")[0]: e["camera_model"] for e in transforms["frames"]}
    assert models["traversal_forward_low"] == "OPENCV_FISHEYE" and models["orbit_inward_low"] == "OPENCV"
    fisheye = next(e for e in transforms["frames"] if e["camera_model"] == "OPENCV_FISHEYE")
    assert [fisheye[k] for k in ("k1", "k2", "k3", "k4", "p1", "p2")] == [0.05, -0.01, 0.002, 0.0, 0.0, 0.0]


def test_mixed_models_undistort_gives_one_pinhole_file_and_keeps_the_captures(
    tmp_path: Path, scene: Scene, make_scene_dir: Callable[..., Path]
) -> None:
    mixed = make_scene_dir(with_fisheye(scene, "traversal_forward_low"))
    result = _export(mixed, tmp_path / "out", "OO", mixed_models=MixedModels.UNDISTORT, downscales=(2,))
    out = tmp_path / "out"
    transforms, manifest = read_json(out / "transforms.json"), read_json(out / "manifest.json")
    cameras = {c["id"]: c for c in read_json(out / "eval_cameras.json")["cameras"]}
    assert transforms["camera_model"] == "PINHOLE" and manifest["nerfstudio"]["camera_models"]["mixed"]
    entries = {e["pivot_frame_id"]: e for e in transforms["frames"]}
    for frame in result.frames:
        entry = entries[frame.id]
        assert frame.undistorted and entry["file_path"] == frame.image and frame.image.endswith("_undistorted.jpg")
        assert [entry[k] for k in ("k1", "k2", "k3", "k4", "p1", "p2")] == [0.0] * 6
        assert entry["fl_x"] == frame.image_intrinsics.fx and (entry["w"], entry["h"]) == (320, 180)
        assert (out / frame.image).is_file() and (out / "images_2" / Path(frame.image).name).is_file()
        if frame.split.is_eval:
            camera = cameras[frame.id]
            assert camera["image"] == frame.captured_image != frame.image
            assert (out / camera["image"]).read_bytes() == (mixed / frame.source_image).read_bytes()
            assert camera["intrinsics"]["model"] == frame.intrinsics.model.value
            assert camera["intrinsics"]["params"] == frame.intrinsics.params
        else:
            assert frame.captured_image is None
    assert manifest["images"]["written"] == len(result.frames)
    assert manifest["images"]["linked"] == sum(f.split.is_eval for f in result.frames)
