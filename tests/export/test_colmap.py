"""The COLMAP export read back with pycolmap: training frames only, inverse poses, intrinsics, points."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pycolmap
import pytest

from pivot_testbed.export import ExportCondition, ExportFormat, ExportOptions, ExportResult, Normalization, export_scene
from pivot_testbed.geometry.frames import invert_pose
from pivot_testbed.scene.enums import IntrinsicsSource
from pivot_testbed.scene.io import load_scene
from pivot_testbed.scene.points import read_points_ply
from tests.export.roundtrip import expected_poses, read_json, undo_points, undo_similarity
from tests.export.scenes import POINTS

pycolmap.logging.logtostderr = True


def _export(scene_dir: Path, out: Path, poses: str, intrinsics: str = "optimized") -> ExportResult:
    condition = ExportCondition.parse(poses, intrinsics)
    return export_scene(scene_dir, out, ExportOptions(format=ExportFormat.COLMAP, condition=condition))


@pytest.mark.parametrize(
    ("poses", "intrinsics"),
    [(p, "optimized") for p in ("OO", "OM", "MO", "MM", "TT", "TM")] + [("OM", "calibrated"), ("MM", "true")],
)
def test_model_round_trip(tmp_path: Path, scene_dir: Path, poses: str, intrinsics: str) -> None:
    out = tmp_path / "out"
    _export(scene_dir, out, poses, intrinsics)
    scene, manifest = load_scene(scene_dir), read_json(out / "manifest.json")
    similarity = Normalization.from_dict(manifest["normalization"]).export_from_world[:3]
    expected = expected_poses(scene, manifest)
    train = {Path(r["image"]).name: r["id"] for r in manifest["frames"] if r["split"] == "train"}
    model = pycolmap.Reconstruction(str(out / "sparse" / "0"))
    assert {image.name for image in model.images.values()} == set(train)
    assert model.num_cameras() == len(manifest["roles"]["train"])
    for image in model.images.values():
        frame_id = train[image.name]
        cam_from_world = np.eye(4)
        cam_from_world[:3] = image.cam_from_world().matrix()
        world_from_cam = undo_similarity(similarity, invert_pose(cam_from_world))
        np.testing.assert_allclose(world_from_cam, expected[frame_id], atol=1e-9)
        camera = model.cameras[image.camera_id]
        source = scene.trajectory(frame_id.split("/")[0]).intrinsics[IntrinsicsSource(intrinsics)]
        assert camera.model.name == source.model.value and (camera.width, camera.height) == (
            source.width,
            source.height,
        )
        np.testing.assert_allclose(camera.params, source.params)
        assert (out / "images" / image.name).is_file()
    points = np.array([p.xyz for p in model.points3D.values()])
    assert all(p.track.length() == 0 for p in model.points3D.values())
    original = read_points_ply(scene_dir / POINTS).positions_m
    # in the training cameras' frame: moved from the optimized poses' unless the translations are the optimized ones
    moved = manifest["points_alignment"]
    assert (moved is None) == (poses[0] == "O")
    if moved is not None:
        rotation, translation = np.asarray(moved["rotation"]), np.asarray(moved["translation_m"])
        original = moved["scale"] * original @ rotation.T + translation
    np.testing.assert_allclose(np.sort(undo_points(similarity, points), axis=0), np.sort(original, axis=0), atol=1e-4)
    # Evaluation frames are not in the model but in eval_cameras.json.
    evaluated = {c["id"] for c in read_json(out / "eval_cameras.json")["cameras"]}
    assert evaluated == {r["id"] for r in manifest["frames"] if r["split"] in ("seen", "unseen")}
    assert evaluated.isdisjoint(train.values())


def test_images_bin_keeps_the_classic_layout(tmp_path: Path, scene_dir: Path) -> None:
    """Readers without rigs and frames (the original 3DGS read_write_model, gsplat) parse images.bin."""
    out = tmp_path / "out"
    result = _export(scene_dir, out, "OO")
    data = (out / "sparse" / "0" / "images.bin").read_bytes()
    (count,) = struct.unpack_from("<Q", data, 0)
    offset, names = 8, []
    for _ in range(count):
        _image_id, *_pose, _camera_id = struct.unpack_from("<i7di", data, offset)
        offset += struct.calcsize("<i7di")
        end = data.index(b"\0", offset)
        names.append(data[offset:end].decode())
        offset = end + 1
        (points2d,) = struct.unpack_from("<Q", data, offset)
        offset += 8 + points2d * struct.calcsize("<ddq")
    assert offset == len(data)
    assert sorted(names) == sorted(Path(f.image).name for f in result.frames if f.split.value == "train")
