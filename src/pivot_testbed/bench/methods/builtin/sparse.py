"""Sparse points by COLMAP at the FIXED training poses: SIFT, matching, triangulation, no pose refinement.

COLMAP's `point_triangulator` on a database made from the export's model (`sfm.database`): wrong poses or
intrinsics cannot be corrected here, so their points come out fewer and misplaced. Exhaustive or sequential +
spatial matching; each step's result is cached in `$PIVOT_CACHE_DIR/builtin-sparse/` by what it depends on.
The matching plan and the cache's keys: docs/builtin-method.md.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pycolmap
from numpy.typing import NDArray

from pivot_testbed.fsutil import atomic_open, cache_dir, file_sha256
from pivot_testbed.geometry.frames import invert_pose
from pivot_testbed.sfm.database import FeatureOptions, PositionPrior, database_from_model, write_position_priors
from pivot_testbed.sfm.matching import MATCHER_THREADS, MatchingOptions, MatchingPlan, match

CACHE_SUBDIR = "builtin-sparse"
EXTRACTION_OPTIONS = ("max_num_features", "peak_threshold")
MATCHING_OPTIONS = (
    "exhaustive_max_images",
    "sequential_overlap",
    "spatial_neighbors",
)
"""With `EXTRACTION_OPTIONS`, the `SparseOptions` fields that change the database after matching (the rest act
on triangulation)."""


@dataclass(frozen=True)
class SparseOptions:
    """Feature extraction, matching and triangulation settings."""

    max_num_features: int = 8192
    """SIFT features per image at most."""
    peak_threshold: float = 0.004
    """SIFT detection threshold (COLMAP's default is 0.0067); lower finds more features on low-contrast
    texture, which aerial ground often is."""
    exhaustive_max_images: int = 80
    """Match every pair up to this many training images; beyond, sequential + spatial. Exhaustive pairs do
    not depend on the poses, so every pose condition of a benchmark reuses one matching (the cache)."""
    sequential_overlap: int = 10
    """Neighbours in capture order matched with each image (sequential matching)."""
    spatial_neighbors: int = 12
    """Nearest fixed camera centres matched with each image (spatial matching)."""
    min_triangulation_angle_deg: float = 1.0
    """Smallest ray angle to create and keep a point (COLMAP's default is 1.5)."""
    keep_two_view_tracks: bool = True
    """Triangulate points seen in only two images (COLMAP's mapper ignores them; with fixed poses they are
    as trustworthy as longer tracks and double the points of sparse captures)."""
    max_reprojection_error_px: float = 4.0
    """Points whose track reprojects worse than this after refinement are removed (COLMAP's default)."""
    cache: bool = True
    """Reuse the features and matches of an earlier run with the same key (see the module docstring)."""

    def __post_init__(self) -> None:
        if self.max_num_features < 64 or self.exhaustive_max_images < 2:
            raise ValueError("sparse options: max_num_features >= 64, exhaustive_max_images >= 2")
        if self.sequential_overlap < 1 or self.spatial_neighbors < 1:
            raise ValueError("sparse options: sequential_overlap and spatial_neighbors must be at least 1")
        if self.peak_threshold <= 0 or self.min_triangulation_angle_deg <= 0 or self.max_reprojection_error_px <= 0:
            raise ValueError("sparse options: thresholds and angles must be positive")


@dataclass(frozen=True)
class SparsePoints:
    """Triangulated points in the export's world."""

    xyz: NDArray[np.float64] = field(repr=False)
    rgb: NDArray[np.uint8] = field(repr=False)
    error_px: NDArray[np.float64] = field(repr=False)
    """Mean reprojection error of each point's track (pixels)."""
    track_length: NDArray[np.int64] = field(repr=False)
    summary: dict[str, Any]
    """Counts and timings: images, keypoints, verified pairs, matching plan, seconds per step."""


def _write_position_priors(path: Path, model: pycolmap.Reconstruction) -> float:
    """Each image's fixed camera centre as a Cartesian position prior, replacing any a cached database already
    holds; returns the centres' extent."""
    priors = []
    for image in model.images.values():
        cam_from_world = np.eye(4)
        cam_from_world[:3, :4] = image.cam_from_world().matrix()
        priors.append(PositionPrior(image.data_id, invert_pose(cam_from_world)[:3, 3]))
    write_position_priors(path, priors)
    points = np.asarray([prior.position_m for prior in priors])
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def _match(path: Path, model: pycolmap.Reconstruction, options: SparseOptions, seed: int) -> None:
    """Verified matches in the database: exhaustive, or sequential + spatial for many images."""
    if model.num_images() <= options.exhaustive_max_images:
        match(path, MatchingPlan.EXHAUSTIVE, seed=seed)
        return
    spatial_reach = 2.0 * _write_position_priors(path, model) + 1e-9
    plan_options = MatchingOptions(
        sequential_overlap=options.sequential_overlap,
        spatial_neighbors=options.spatial_neighbors,
        spatial_max_distance=spatial_reach,
    )
    match(path, MatchingPlan.SEQUENTIAL_SPATIAL, plan_options, seed=seed)


def _centres(model: pycolmap.Reconstruction) -> dict[int, list[float]]:
    return {i: model.images[i].projection_center().tolist() for i in sorted(model.images)}


def _digest(document: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(document, sort_keys=True).encode()).hexdigest()


def image_digests(model: pycolmap.Reconstruction, image_dir: Path) -> dict[int, str]:
    """SHA-256 of each image file of `model`, by image id."""
    return {i: file_sha256(image_dir / model.images[i].name) for i in model.images}


def _extraction(options: SparseOptions) -> dict[str, Any]:
    return {"pycolmap": pycolmap.__version__, **{name: getattr(options, name) for name in EXTRACTION_OPTIONS}}


def features_key(model: pycolmap.Reconstruction, digests: dict[int, str], options: SparseOptions) -> str:
    """What the database after extraction depends on: the images (ids, names, cameras, `image_digests`),
    the SIFT options and pycolmap."""
    images = [[i, model.images[i].name, model.images[i].camera_id, digests[i]] for i in sorted(model.images)]
    return _digest({"images": images, "options": _extraction(options)})


def image_features_key(digest: str, options: SparseOptions) -> str:
    """What one image's features depend on: its bytes (their SHA-256), the SIFT options and pycolmap."""
    return _digest({"image": digest, "options": _extraction(options)})


def matches_key(model: pycolmap.Reconstruction, features: str, options: SparseOptions) -> str:
    """What the descriptor matches depend on: the features (their `features_key`), the matching options
    (and `MATCHER_THREADS`), and the camera centres when spatial matching uses them (not the cameras: SIFT
    matching without guidance compares descriptors only)."""
    document: dict[str, Any] = {
        "features": features,
        "options": {name: getattr(options, name) for name in MATCHING_OPTIONS},
        "matcher_threads": MATCHER_THREADS,
    }
    if model.num_images() > options.exhaustive_max_images:
        document["centres"] = _centres(model)
    return _digest(document)


def matching_key(model: pycolmap.Reconstruction, matches: str, seed: int) -> str:
    """What the database after verification depends on: the descriptor matches (their `matches_key`), the
    cameras (verification uses them) and the seed (RANSAC's)."""
    cameras = [
        [i, c.model.name, c.width, c.height, c.params.tolist(), c.has_prior_focal_length]
        for i, c in sorted(model.cameras.items())
    ]
    return _digest({"matches": matches, "cameras": cameras, "seed": seed})


def _use_cameras(database: Path, model: pycolmap.Reconstruction) -> None:
    """Give a database (copied from a run with other intrinsics) the model's cameras."""
    handle = pycolmap.Database.open(str(database))
    try:
        for camera in model.cameras.values():
            handle.update_camera(camera)
    finally:
        handle.close()


def _store_in_cache(database: Path, cached: Path) -> None:
    """Copy `database` to `cached` atomically (two runs may store the same key at once: either copy wins)."""
    with database.open("rb") as source, atomic_open(cached, "wb", encoding=None) as target:
        shutil.copyfileobj(source, target)


def _store_unverified(database: Path, cached: Path) -> None:
    """Store a copy of the matched `database` without its verified geometries (its descriptor matches)."""
    unverified = database.with_name("matches.db")
    shutil.copyfile(database, unverified)
    handle = pycolmap.Database.open(str(unverified))
    try:
        handle.clear_two_view_geometries()
    finally:
        handle.close()
    _store_in_cache(unverified, cached)
    unverified.unlink()


def _write_stored_features(database: Path, entries: dict[int, Path]) -> None:
    """Write each image's stored keypoints and descriptors (`entries`: image id -> `.npz`) into `database`."""
    handle = pycolmap.Database.open(str(database))
    try:
        for image_id, entry in entries.items():
            with np.load(entry) as stored:
                kind = pycolmap.FeatureExtractorType.__members__[str(stored["type"])]
                handle.write_keypoints(image_id, stored["keypoints"])
                handle.write_descriptors(image_id, pycolmap.FeatureDescriptors(kind, stored["descriptors"]))
    finally:
        handle.close()


def _store_features(database: Path, entries: dict[int, Path]) -> None:
    """Keep the keypoints and descriptors of the `entries`' images (id -> `.npz`), each file atomically."""
    handle = pycolmap.Database.open(str(database))
    try:
        for image_id, entry in entries.items():
            descriptors = handle.read_descriptors(image_id)
            with atomic_open(entry, "wb", encoding=None) as target:
                np.savez(
                    target,
                    keypoints=handle.read_keypoints(image_id),
                    descriptors=descriptors.data,
                    type=descriptors.type.name,
                )
    finally:
        handle.close()


def _extract(
    database: Path, model: pycolmap.Reconstruction, image_dir: Path, options: SparseOptions, store: dict[int, Path]
) -> int:
    """A new `database` with the model's images and their SIFT features; returns how many were extracted.

    `store` names each image's features file in the cache (empty: no cache): images that have one get
    its features, SIFT runs on the others (COLMAP's extractor reads only the images it is given), and their
    features are stored.
    """
    database_from_model(database, model)
    stored = {i: entry for i, entry in store.items() if entry.is_file()}
    _write_stored_features(database, stored)
    missing = [i for i in sorted(model.images) if i not in stored]
    if missing:
        features = FeatureOptions(max_num_features=options.max_num_features, peak_threshold=options.peak_threshold)
        extraction = features.pycolmap_options()
        pycolmap.extract_features(
            str(database),
            str(image_dir),
            image_names=[model.images[i].name for i in missing],
            extraction_options=extraction,
            device=pycolmap.Device.cpu,
        )
        _store_features(database, {i: store[i] for i in missing if i in store})
    return len(missing)


def _triangulation_options(options: SparseOptions, seed: int) -> pycolmap.IncrementalPipelineOptions:
    pipeline = pycolmap.IncrementalPipelineOptions()
    pipeline.random_seed = seed
    pipeline.triangulation.ignore_two_view_tracks = not options.keep_two_view_tracks
    pipeline.triangulation.min_angle = options.min_triangulation_angle_deg
    pipeline.triangulation.random_seed = seed
    pipeline.mapper.filter_min_tri_angle = options.min_triangulation_angle_deg
    pipeline.mapper.filter_max_reproj_error = options.max_reprojection_error_px
    pipeline.mapper.random_seed = seed
    return pipeline


def triangulate_fixed(
    model: pycolmap.Reconstruction, image_dir: Path, work_dir: Path, options: SparseOptions, seed: int
) -> SparsePoints:
    """Sparse points of the images of `model` (files in `image_dir`) at their fixed poses and intrinsics.

    Writes `work_dir/database.db` and the triangulated model in `work_dir/sparse/`; `model` itself is
    not changed (pycolmap triangulates a copy).
    """
    pycolmap.logging.logtostderr = True
    pycolmap.logging.minloglevel = 2
    pycolmap.set_random_seed(seed)
    work_dir.mkdir(parents=True, exist_ok=True)
    database = work_dir / "database.db"
    folder = cache_dir() / CACHE_SUBDIR
    verified = unverified = None
    store: dict[int, Path] = {}
    if options.cache:
        digests = image_digests(model, image_dir)
        matches = matches_key(model, features_key(model, digests, options), options)
        unverified = folder / f"matches-{matches}.db"
        verified = folder / f"{matching_key(model, matches, seed)}.db"
        store = {i: folder / "images" / f"{image_features_key(d, options)}.npz" for i, d in digests.items()}
    timings: dict[str, Any] = {"features_s": 0.0, "matching_s": 0.0, "features_extracted": 0}
    if verified is not None and verified.is_file():
        shutil.copyfile(verified, database)
        timings["cache"] = "hit"
    else:
        mark = time.perf_counter()
        if unverified is not None and unverified.is_file():
            shutil.copyfile(unverified, database)
            _use_cameras(database, model)
            timings["cache"] = "matches"
        else:
            extracted = _extract(database, model, image_dir, options, store)
            timings["features_extracted"] = extracted
            timings["cache"] = "off" if not options.cache else "stored" if extracted else "features"
        timings["features_s"] = time.perf_counter() - mark
        mark = time.perf_counter()
        _match(database, model, options, seed)  # only verifies the pairs a "matches" copy holds
        timings["matching_s"] = time.perf_counter() - mark
        if unverified is not None and not unverified.is_file():
            _store_unverified(database, unverified)
        if verified is not None:
            _store_in_cache(database, verified)
    exhaustive = model.num_images() <= options.exhaustive_max_images
    timings["matching"] = "exhaustive" if exhaustive else "sequential+spatial"
    mark = time.perf_counter()
    output = work_dir / "sparse"
    output.mkdir(exist_ok=True)
    triangulated = pycolmap.triangulate_points(
        pycolmap.Reconstruction(model),  # a copy: triangulation fills in the images' observations
        str(database),
        str(image_dir),
        str(output),
        clear_points=True,
        options=_triangulation_options(options, seed),
        refine_intrinsics=False,
    )
    timings["triangulation_s"] = time.perf_counter() - mark
    handle = pycolmap.Database.open(str(database))
    try:
        keypoints, pairs = handle.num_keypoints(), handle.num_verified_image_pairs()
    finally:
        handle.close()
    ids = sorted(triangulated.points3D)
    points = [triangulated.points3D[i] for i in ids]
    summary = {
        "images": model.num_images(),
        "keypoints": int(keypoints),
        "verified_pairs": int(pairs),
        "points": len(points),
        "options": asdict(options),
        **timings,
    }
    return SparsePoints(
        xyz=np.array([p.xyz for p in points], dtype=np.float64).reshape(-1, 3),
        rgb=np.array([p.color for p in points], dtype=np.uint8).reshape(-1, 3),
        error_px=np.array([p.error for p in points], dtype=np.float64),
        track_length=np.array([p.track.length() for p in points], dtype=np.int64),
        summary=summary,
    )
