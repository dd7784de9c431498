"""The built-in method end to end on a synthetic export: real renders that respond to the condition."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pycolmap
import pytest
from PIL import Image

from pivot_testbed.bench.methods import BuiltinMethod, EvalCamera, read_eval_cameras
from pivot_testbed.bench.methods.builtin.cloud import PointStage, load_cloud
from pivot_testbed.bench.methods.builtin.method import TRAIN_SUMMARY, BuiltinSettings
from pivot_testbed.bench.methods.builtin.sparse import (
    SparseOptions,
    features_key,
    image_digests,
    image_features_key,
    matches_key,
    matching_key,
)
from pivot_testbed.bench.methods.builtin.training_views import read_model
from pivot_testbed.export.layout import COLMAP_MODEL, IMAGES
from pivot_testbed.metrics import psnr
from pivot_testbed.scene.points import read_points_ply
from tests.bench.methods.conftest import TrainedRun
from tests.bench.methods.synthetic import HEIGHT, WIDTH

pytestmark = pytest.mark.slow

MIN_GAIN_DB = 2.5
"""How far (on average) the clean renders of held-out views must beat a constant image of the training mean."""


def _image(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"), dtype=np.float32) / 255.0


def _psnr(run: TrainedRun, camera: EvalCamera) -> float:
    return psnr(_image(run.renders / f"{camera.id}.png"), _image(run.export / camera.image))


def _mean_psnr(run: TrainedRun, role: str) -> float:
    return float(np.mean([_psnr(run, c) for c in run.cameras if c.role == role]))


def test_renders_every_camera_at_its_size_without_holes(clean_run: TrainedRun) -> None:
    background = np.rint(load_cloud(clean_run.work).background_rgb * 255).astype(np.uint8)
    for camera in clean_run.cameras:
        path = clean_run.renders / f"{camera.id}.png"  # id "<trajectory>/<index>": one folder per trajectory
        assert path.parent.name == camera.trajectory
        with Image.open(path) as image:
            assert image.mode == "RGB" and image.size == (WIDTH, HEIGHT)
            pixels = np.asarray(image)
        # Push-pull gives every pixel a colour from nearby points: no black holes, no bare background.
        assert not (pixels == 0).all(axis=2).any()
        assert (pixels == background).all(axis=2).mean() < 0.01


def test_keeps_coloured_sparse_and_dense_points_at_the_fixed_poses(clean_run: TrainedRun) -> None:
    cloud = load_cloud(clean_run.work)
    sparse, dense = cloud.stage == PointStage.SPARSE, cloud.stage == PointStage.DENSE
    assert sparse.sum() > 500 and dense.sum() > 20 * sparse.sum()
    assert (cloud.track_length[sparse] >= 2).all() and np.nanmax(cloud.error_px[sparse]) <= 4.0
    assert np.isnan(cloud.error_px[dense]).all() and (cloud.radius > 0).all()
    assert len(read_points_ply(clean_run.work / "points.ply")) == len(cloud)
    summary = json.loads((clean_run.work / "train.json").read_text())
    assert summary["sparse"]["matching"] == "exhaustive" and summary["dense"]["depth_maps"] == 16
    # Triangulation changed no pose and no intrinsic.
    given = pycolmap.Reconstruction(str(clean_run.export / "sparse" / "0"))
    triangulated = pycolmap.Reconstruction(str(clean_run.work / "sparse"))
    for image_id, image in given.images.items():
        np.testing.assert_array_equal(
            triangulated.images[image_id].cam_from_world().matrix(), image.cam_from_world().matrix()
        )
    np.testing.assert_array_equal(triangulated.cameras[1].params, given.cameras[1].params)


def test_held_out_views_beat_a_constant_image(clean_run: TrainedRun) -> None:
    """The trivial method: every pixel the mean colour of the training images (measured: 18.1 dB vs 21.7 dB)."""
    background = load_cloud(clean_run.work).background_rgb
    gains = []
    for camera in clean_run.cameras:
        if camera.role != "seen":
            continue
        target = _image(clean_run.export / camera.image)
        constant = psnr(np.broadcast_to(background, target.shape).astype(np.float32).copy(), target)
        gains.append(_psnr(clean_run, camera) - constant)
    assert min(gains) > 1.0 and float(np.mean(gains)) > MIN_GAIN_DB, gains


def test_unseen_views_far_from_the_training_poses_score_lower(clean_run: TrainedRun) -> None:
    assert _mean_psnr(clean_run, "unseen") < _mean_psnr(clean_run, "seen") - 3.0


def test_wrong_training_poses_give_fewer_points_and_worse_renders(
    clean_run: TrainedRun, perturbed_run: TrainedRun
) -> None:
    assert len(load_cloud(perturbed_run.work)) < 0.5 * len(load_cloud(clean_run.work))
    assert _mean_psnr(perturbed_run, "seen") < _mean_psnr(clean_run, "seen") - 2.0


def _sparse_summary(work: Path) -> dict[str, Any]:
    return dict(json.loads((work / TRAIN_SUMMARY).read_text())["sparse"])


def test_same_seed_same_bytes_computed_afresh_or_from_the_cache(
    clean_run: TrainedRun, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PIVOT_CACHE_DIR", str(tmp_path / "cache"))  # an empty cache: features computed again
    method = BuiltinMethod()
    for work in ("fresh", "cached"):
        method.train(clean_run.export, tmp_path / work, seed=0)
        method.render(clean_run.export, tmp_path / work, clean_run.cameras, tmp_path / work / "renders")
        for camera in clean_run.cameras:
            again = (tmp_path / work / "renders" / f"{camera.id}.png").read_bytes()
            assert again == (clean_run.renders / f"{camera.id}.png").read_bytes(), (work, camera.id)
    assert _sparse_summary(tmp_path / "fresh")["cache"] == "stored"
    assert _sparse_summary(tmp_path / "cached")["cache"] == "hit"
    assert _sparse_summary(tmp_path / "cached")["features_s"] == 0.0


def test_the_cache_key_follows_images_cameras_options_and_seed(clean_run: TrainedRun, tmp_path: Path) -> None:
    model = read_model(clean_run.export)
    images = clean_run.export / IMAGES
    digests = image_digests(model, images)
    features = features_key(model, digests, SparseOptions())
    matches = matches_key(model, features, SparseOptions())
    key = matching_key(model, matches, seed=0)
    triangulation_only = SparseOptions(max_reprojection_error_px=2.0)
    assert features_key(model, digests, triangulation_only) == features
    assert matches_key(model, features, triangulation_only) == matches
    assert features_key(model, digests, SparseOptions(max_num_features=1024)) != features
    one = next(iter(digests.values()))
    assert image_features_key(one, SparseOptions(max_num_features=1024)) != image_features_key(one, SparseOptions())
    assert matches_key(model, features, SparseOptions(exhaustive_max_images=4)) != matches
    assert matching_key(model, matches, seed=1) != key
    camera = next(iter(model.cameras.values()))
    camera.params = camera.params * 1.01  # other intrinsics: other verified geometries, the same matches
    assert matching_key(model, matches, seed=0) != key
    assert matches_key(model, features, SparseOptions()) == matches
    assert features_key(model, digests, SparseOptions()) == features
    shutil.copytree(images, tmp_path / "images")
    first = sorted((tmp_path / "images").iterdir())[0]
    first.write_bytes(first.read_bytes() + b"\0")  # another image
    camera.params = camera.params / 1.01
    other = image_digests(model, tmp_path / "images")
    assert features_key(model, other, SparseOptions()) != features
    assert sum(other[i] != digests[i] for i in digests) == 1  # only that image's features are extracted again


def test_cached_features_matched_with_other_intrinsics_equal_a_fresh_run(
    clean_run: TrainedRun, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """BM3's case: the same images under other intrinsics reuse the descriptor matches and verify them with
    their own cameras, which gives what a run from scratch gives."""
    export = tmp_path / "other-intrinsics"
    shutil.copytree(clean_run.export, export, symlinks=True)
    model = read_model(export)
    for camera in model.cameras.values():
        camera.params = camera.params * 1.02
    model.write(str(export / COLMAP_MODEL))
    method = BuiltinMethod(BuiltinSettings(dense=None, environment=None))
    monkeypatch.setenv("PIVOT_CACHE_DIR", str(tmp_path / "shared"))
    method.train(clean_run.export, tmp_path / "first", seed=0)
    method.train(export, tmp_path / "reused", seed=0)
    other_pairs = SparseOptions(exhaustive_max_images=2)  # sequential + spatial: other matches, same features
    BuiltinMethod(BuiltinSettings(sparse=other_pairs, dense=None, environment=None)).train(
        export, tmp_path / "other-pairs", seed=0
    )
    assert _sparse_summary(tmp_path / "other-pairs")["cache"] == "features"
    monkeypatch.setenv("PIVOT_CACHE_DIR", str(tmp_path / "empty"))
    method.train(export, tmp_path / "fresh", seed=0)
    assert _sparse_summary(tmp_path / "reused")["cache"] == "matches"
    assert _sparse_summary(tmp_path / "fresh")["cache"] == "stored"
    reused, fresh = load_cloud(tmp_path / "reused"), load_cloud(tmp_path / "fresh")
    np.testing.assert_array_equal(reused.xyz, fresh.xyz)
    assert (
        _sparse_summary(tmp_path / "reused")["verified_pairs"] == _sparse_summary(tmp_path / "fresh")["verified_pairs"]
    )


def test_another_seed_reuses_sequential_spatial_matches(
    clean_run: TrainedRun, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """BM1's case with two seeds: a copied matches database already holds the position priors spatial matching
    wrote; verifying it again must not write them twice (COLMAP refused that)."""
    monkeypatch.setenv("PIVOT_CACHE_DIR", str(tmp_path / "shared"))
    method = BuiltinMethod(BuiltinSettings(sparse=SparseOptions(exhaustive_max_images=2), dense=None, environment=None))
    method.train(clean_run.export, tmp_path / "seed-0", seed=0)
    method.train(clean_run.export, tmp_path / "seed-1", seed=1)
    assert _sparse_summary(tmp_path / "seed-0")["matching"] == "sequential+spatial"
    assert _sparse_summary(tmp_path / "seed-1")["cache"] == "matches"
    assert len(load_cloud(tmp_path / "seed-1")) > 0.9 * len(load_cloud(tmp_path / "seed-0"))


def test_other_images_reuse_the_stored_features_of_those_they_share(
    clean_run: TrainedRun, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """BM1's case: a training set holding another run's images extracts only its own and equals a fresh run."""
    export = tmp_path / "one-image-changed"
    shutil.copytree(clean_run.export, export, symlinks=True)
    first = sorted((export / IMAGES).iterdir())[0]
    with Image.open(first) as image:
        pixels = np.array(image)
    first.unlink()  # the copy may be a link to the original
    pixels[0, 0] = 255 - pixels[0, 0]
    Image.fromarray(pixels).save(first)
    method = BuiltinMethod(BuiltinSettings(dense=None, environment=None))
    monkeypatch.setenv("PIVOT_CACHE_DIR", str(tmp_path / "shared"))
    method.train(clean_run.export, tmp_path / "first", seed=0)
    method.train(export, tmp_path / "reused", seed=0)
    monkeypatch.setenv("PIVOT_CACHE_DIR", str(tmp_path / "empty"))
    method.train(export, tmp_path / "fresh", seed=0)
    images = len(read_model(export).images)
    assert _sparse_summary(tmp_path / "first")["features_extracted"] == images
    assert _sparse_summary(tmp_path / "reused")["features_extracted"] == 1
    assert _sparse_summary(tmp_path / "reused")["cache"] == "stored"
    reused, fresh = load_cloud(tmp_path / "reused"), load_cloud(tmp_path / "fresh")
    np.testing.assert_array_equal(reused.xyz, fresh.xyz)
    np.testing.assert_array_equal(reused.rgb, fresh.rgb)


@pytest.mark.usefixtures("colmap")
def test_an_export_with_nothing_to_reconstruct_still_renders(example_export: Path, tmp_path: Path) -> None:
    """Noise images of a real `export_scene` export (OPENCV cameras): no point, yet every render is written."""
    method = BuiltinMethod()
    method.train(example_export, tmp_path / "work", seed=0)
    cameras = read_eval_cameras(example_export)
    method.render(example_export, tmp_path / "work", cameras, tmp_path / "renders")
    assert len(load_cloud(tmp_path / "work")) < 100
    for camera in cameras:
        with Image.open(tmp_path / "renders" / f"{camera.id}.png") as image:
            assert image.size == (camera.intrinsics.width, camera.intrinsics.height)


def test_isolated_points_are_dropped_and_surfaces_kept() -> None:
    """A dense grid (a surface) and five points far from anything (floaters): only the floaters go."""
    from pivot_testbed.bench.methods.builtin.method import _not_isolated

    grid = np.stack(np.meshgrid(np.arange(30.0), np.arange(30.0), [0.0]), axis=-1).reshape(-1, 3) * 0.1
    floaters = np.array([[5.0, 5.0, 5.0], [-4.0, 1.0, 3.0], [1.0, 9.0, -2.0], [8.0, -6.0, 4.0], [0.0, 0.0, 7.0]])
    keep = _not_isolated(np.concatenate([grid, floaters]), BuiltinSettings())
    assert keep[: len(grid)].all() and not keep[len(grid) :].any()
    assert _not_isolated(np.concatenate([grid, floaters]), BuiltinSettings(isolated_spacing=None)).all()
    with pytest.raises(ValueError, match="isolated_spacing must be at least 1"):
        BuiltinSettings(isolated_spacing=0.5)


def test_the_training_summary_counts_the_dropped_points(clean_run: TrainedRun) -> None:
    summary = json.loads((clean_run.work / TRAIN_SUMMARY).read_text())
    assert summary["isolated_dropped"] > 0 and summary["settings"]["isolated_spacing"] == 4.0
    assert summary["points"] == len(load_cloud(clean_run.work))
