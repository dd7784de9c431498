"""The COLMAP database `pivot process` builds: image ids in the given order, one rig per camera, clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pycolmap
import pytest
from PIL import Image

from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource
from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.sfm.database import (
    FeatureOptions,
    PositionPrior,
    SfmCamera,
    SfmImage,
    build_database,
    database_from_model,
    write_position_priors,
)

INTRINSICS = Intrinsics(
    model=CameraModel.PINHOLE, width=96, height=64, params=[80.0, 80.0, 48.0, 32.0], source=IntrinsicsSource.CALIBRATED
)


def _textured(path: Path, seed: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    coarse = rng.integers(0, 256, (16, 24, 3), dtype=np.uint8)
    Image.fromarray(coarse).resize((96, 64), Image.Resampling.BICUBIC).save(path)


def _inputs(root: Path) -> tuple[list[SfmCamera], list[SfmImage]]:
    cameras = [SfmCamera("b_trajectory", INTRINSICS), SfmCamera("a_trajectory", INTRINSICS)]
    images = []
    for index, (camera, name) in enumerate(
        [
            ("b_trajectory", "b/2.png"),
            ("a_trajectory", "a/1.png"),
            ("b_trajectory", "b/1.png"),
            ("a_trajectory", "a/0.png"),
        ]
    ):
        _textured(root / name, index)
        images.append(SfmImage(name, camera, np.array([index, 0.0, 0.0])))
    return cameras, images


def test_images_are_numbered_by_camera_then_in_the_given_order_with_a_frame_each(tmp_path: Path) -> None:
    cameras, images = _inputs(tmp_path / "images")
    camera_ids = build_database(tmp_path / "database.db", tmp_path / "images", cameras, images)
    assert camera_ids == {"b_trajectory": 1, "a_trajectory": 2}
    database = pycolmap.Database.open(str(tmp_path / "database.db"))
    try:
        by_id = {image.image_id: image for image in database.read_all_images()}
        assert [(i, by_id[i].name, by_id[i].camera_id) for i in sorted(by_id)] == [
            (1, "b/2.png", 1), (2, "b/1.png", 1), (3, "a/1.png", 2), (4, "a/0.png", 2)
        ]  # fmt: skip
        frames = {frame.frame_id: frame for frame in database.read_all_frames()}
        for image in by_id.values():
            frame = frames[image.frame_id]
            assert frame.rig_id == image.camera_id
            assert [(d.sensor_id.id, d.id) for d in frame.data_ids] == [(image.camera_id, image.image_id)]
            assert database.read_keypoints(image.image_id).shape[0] > 0
        rigs = database.read_all_rigs()
        assert sorted((rig.rig_id, rig.ref_sensor_id.id) for rig in rigs) == [(1, 1), (2, 2)]
        assert database.num_pose_priors() == 4
    finally:
        database.close()


def test_an_image_colmap_cannot_read_is_named(tmp_path: Path) -> None:
    cameras, images = _inputs(tmp_path / "images")
    (tmp_path / "images" / "a" / "1.png").write_bytes(b"not a png")
    with pytest.raises(ValueError, match=r"COLMAP could not read 1 image\(s\), e\.g\. a/1\.png"):
        build_database(tmp_path / "database.db", tmp_path / "images", cameras, images)


def test_an_image_of_an_unknown_camera_is_refused(tmp_path: Path) -> None:
    cameras, images = _inputs(tmp_path / "images")
    images.append(SfmImage("c/0.png", "c_trajectory", None))
    with pytest.raises(ValueError, match=r"image c/0\.png: unknown camera 'c_trajectory'"):
        build_database(tmp_path / "database.db", tmp_path / "images", cameras, images)


def test_feature_options_change_only_what_they_name() -> None:
    default = pycolmap.FeatureExtractionOptions()
    unchanged = FeatureOptions().pycolmap_options()
    assert (unchanged.max_image_size, unchanged.sift.peak_threshold) == (
        default.max_image_size,
        default.sift.peak_threshold,
    )
    chosen = FeatureOptions(max_num_features=512, max_image_size=800, peak_threshold=0.004, num_threads=1)
    options = chosen.pycolmap_options()
    assert (options.sift.max_num_features, options.max_image_size, options.sift.peak_threshold) == (512, 800, 0.004)
    assert options.num_threads == 1
    with pytest.raises(ValueError, match="peak_threshold must be positive"):
        FeatureOptions(peak_threshold=0.0)


def test_a_database_from_a_model_keeps_its_ids_and_takes_position_priors(tmp_path: Path) -> None:
    cameras, images = _inputs(tmp_path / "images")
    build_database(tmp_path / "built.db", tmp_path / "images", cameras, images)
    built = pycolmap.Database.open(str(tmp_path / "built.db"))
    model = pycolmap.Reconstruction()
    try:
        for camera in built.read_all_cameras():
            model.add_camera(camera)
        for rig in built.read_all_rigs():
            model.add_rig(rig)
        for frame in built.read_all_frames():
            model.add_frame(frame)
        for image in built.read_all_images():
            model.add_image(image)
    finally:
        built.close()
    database_from_model(tmp_path / "model.db", model)
    priors = [PositionPrior(image.data_id, np.array([image.image_id, 1.0, 2.0])) for image in model.images.values()]
    write_position_priors(tmp_path / "model.db", priors)
    write_position_priors(tmp_path / "model.db", priors)  # replaces, never a second prior per image
    database = pycolmap.Database.open(str(tmp_path / "model.db"))
    try:
        assert sorted((i.image_id, i.name, i.camera_id) for i in database.read_all_images()) == sorted(
            (i.image_id, i.name, i.camera_id) for i in model.images.values()
        )
        assert database.num_keypoints() == 0 and database.num_pose_priors() == len(priors)
        positions = sorted(tuple(p.position) for p in database.read_all_pose_priors())
        assert positions == sorted((float(i), 1.0, 2.0) for i in model.images)
    finally:
        database.close()
