"""Mapping with position priors, incremental or global; every model of at least `MIN_MODEL_FRAMES` images is kept."""

from __future__ import annotations

import shutil
from collections.abc import Collection
from dataclasses import asdict, dataclass, replace
from enum import StrEnum
from pathlib import Path
from types import ModuleType
from typing import Any, Protocol

import numpy as np
import pycolmap

from pivot_testbed.scene.enums import CameraModel
from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.sfm.colmap_log import quiet_colmap

MIN_MODEL_FRAMES = 10
"""Fewest registered images of a model that is kept (COLMAP's `min_model_size`, whose default this is, set
explicitly): the mapper drops smaller models itself, and ten frames are enough to place a model by its own
position priors (three non-collinear ones would do)."""


class Mapper(StrEnum):
    """Which COLMAP mapper builds the model (`pivot process --mapper`)."""

    INCREMENTAL = "incremental"
    """COLMAP's incremental pose-prior mapper: images registered one by one, with repeated global bundle
    adjustments, the position priors inside every one."""
    GLOBAL = "global"
    """COLMAP's global mapper (the GLOMAP approach, `pycolmap.global_mapping`): rotation averaging, then all
    positions and points at once, then bundle adjustment; it takes no priors, so each model is then moved onto
    the priors and refined by one bundle adjustment with them (`map_global`)."""
    HIERARCHICAL = "hierarchical"
    """COLMAP's hierarchical mapper (`pycolmap.hierarchical_mapping`): the view graph cut into overlapping
    clusters of at most `MappingOptions.cluster_images` images, each mapped by the incremental pose-prior
    mapper with these settings, then merged by their common images (`map_hierarchical`): mapping time grows
    with the number of clusters, not as about N^2."""


class RefineIntrinsics(StrEnum):
    """Which intrinsics COLMAP's mapper refines in its bundle adjustments (`pivot process --refine-intrinsics`).

    COLMAP frees or holds three groups of camera parameters for all cameras at once (focal length, principal
    point, the model's extra = distortion parameters: `ba_refine_focal_length`, `ba_refine_principal_point`,
    `ba_refine_extra_params`, and the same for registering an image, `abs_pose_refine_*`), or holds whole
    cameras constant (`constant_cameras`). It cannot hold single parameters, such as the k4-k6 of a
    `FULL_OPENCV` camera whose calibration has only k1-k3 (a v1 `OPENCV` file with k3 != 0, or DJI's
    DewarpData): freed, those take up anything (the issue that added this: k1 -0.42 -> +49, 3 of 32 frames
    registered). So:
    """

    AUTO = "auto"
    """COLMAP's default (focal length and distortion refined, principal point held), as before this setting
    existed; except that a `FULL_OPENCV` camera with k4 = k5 = k6 = 0 is held constant, its calibration kept
    whole (k3 kept, k4-k6 at 0)."""
    ALL = "all"
    """Focal length, principal point and distortion refined, for every camera (k4-k6 of such a FULL_OPENCV
    camera included)."""
    FOCAL = "focal"
    """Only the focal lengths; principal point and distortion held at the calibration."""
    NONE = "none"
    """Nothing: every camera held at its calibration (`constant_cameras`)."""


def holds_rational_terms_at_zero(intrinsics: Intrinsics) -> bool:
    """A FULL_OPENCV camera calibrated with k1-k3 only (k4-k6 exactly 0): `RefineIntrinsics.AUTO` holds it."""
    if intrinsics.model is not CameraModel.FULL_OPENCV:
        return False
    distortion = intrinsics.distortion
    return distortion["k4"] == distortion["k5"] == distortion["k6"] == 0.0


def constant_cameras(refine: RefineIntrinsics, intrinsics_by_camera_id: dict[int, Intrinsics]) -> set[int]:
    """The COLMAP camera ids `refine` holds constant."""
    if refine is RefineIntrinsics.NONE:
        return set(intrinsics_by_camera_id)
    if refine is RefineIntrinsics.AUTO:
        return {i for i, intrinsics in intrinsics_by_camera_id.items() if holds_rational_terms_at_zero(intrinsics)}
    return set()


def _set_refined_intrinsics(options: Any, refine: RefineIntrinsics) -> None:
    """`refine`'s groups on COLMAP bundle adjustment options (`refine_focal_length`, `refine_principal_point`,
    `refine_extra_params`; COLMAP's default, focal and distortion, is `AUTO`'s)."""
    options.refine_focal_length = refine is not RefineIntrinsics.NONE
    options.refine_principal_point = refine is RefineIntrinsics.ALL
    options.refine_extra_params = refine in (RefineIntrinsics.AUTO, RefineIntrinsics.ALL)


LARGE_SCENE_IMAGES = 500
"""Above this many images the incremental mapper's global bundle adjustments are its bottleneck: on the
scaling captures (docs/scaling.md) they took 78% of the profiled mapping time at 992 frames, mapping grew as
about N^1.9, and the reduced camera system they factorize grows dense (every trajectory sees the same
place). At or below it (the demo, the tests) the mapper runs exactly as before the schedule existed."""

LARGE_SCENE_SCHEDULE: dict[str, float] = {"global_ba_ratio": 3.0, "global_ba_function_tolerance": 1e-6}
"""The global bundle adjustment schedule above `LARGE_SCENE_IMAGES` images, each setting applied where it is
lighter than the scene's own: a global bundle adjustment after 3x growth (COLMAP's 1.1, the demo's 1.7; the
position priors hold the model in place between them, and COLMAP still runs one every 500 images and at the
end), each stopped once an iteration gains less than 1e-6 of the cost (Ceres' own default; COLMAP's 0 runs
every iteration up to the cap). Chosen by runs on copies of one 519-frame database (docs/scaling.md), with
the same registration and accuracy; the mapping time after / before: 0.94x at 519 frames, 0.77x at 992 (one
pair of runs each, within this machine's 20% run-to-run noise: a modest gain, since COLMAP's whole-model
adjustments every 500 images and at the end remain)."""


@dataclass(frozen=True)
class MappingOptions:
    """The incremental mapper's settings that decide its speed (COLMAP names in brackets).

    Most of the mapper's time goes to global bundle adjustments: COLMAP runs one whenever the model has
    grown by `global_ba_ratio` in registered frames or in points since the last one. COLMAP's 1.1 means
    about 60 of them for 250 images; with position priors holding the model in place between them, 1.4
    (about 20) gives the same registration and accuracy in a third of the time (README, processing).
    """

    global_ba_ratio: float = 1.4
    """Growth in registered frames or points between global bundle adjustments
    [`ba_global_frames_ratio`, `ba_global_points_ratio`; COLMAP's default 1.1]."""
    global_ba_max_refinements: int = 5
    """Bundle adjust / re-triangulate rounds per global refinement [`ba_global_max_refinements`]."""
    global_ba_max_iterations: int = 50
    """Most solver iterations of one global bundle adjustment [`ba_global_max_num_iterations`; COLMAP's 50]."""
    global_ba_function_tolerance: float = 0.0
    """A global bundle adjustment stops once an iteration lowers the cost by less than this fraction of it
    [`ba_global_function_tolerance`; COLMAP's 0: only the iteration cap and the gradient and step tolerances
    stop it]."""
    cluster_images: int = 500
    """`--mapper hierarchical`: most images in one cluster [`clustering_options.leaf_max_num_images`, COLMAP's
    500]; neighbouring clusters share COLMAP's 50 images."""
    large_scene_images: int | None = LARGE_SCENE_IMAGES
    """Databases of more images than this map with the lighter global bundle adjustment schedule of
    `LARGE_SCENE_SCHEDULE` (`for_images`); None: never."""
    ignore_redundant_points: bool = True
    """Solve global bundle adjustments on a reduced, still covering set of points, then the rest with
    the cameras fixed [`mapper.ba_global_ignore_redundant_points3D`; COLMAP's default False]."""
    local_ba_images: int = 6
    """Images in each local bundle adjustment [`mapper.ba_local_num_images`]."""
    multiple_models: bool = True
    """Start further models when the first leaves images unregistered [`multiple_models`]; every model of
    at least `MIN_MODEL_FRAMES` images is kept, each placed by its own priors. Off, a first model that stops
    early (a weak initial pair) is all there is."""
    extract_colors: bool = True
    """Colour the sparse points from the images [`extract_colors`]."""
    num_threads: int = 1
    """Threads for COLMAP's mapper (-1: all cores) [`num_threads`]. One by default: with several, its
    bundle adjustments come out slightly different each run (the demo: 41,053 against 41,054 points,
    focal lengths 0.03 px apart), with one the same capture processes to the same scene.json, and on these
    2 cores the mapper took 74 s on one thread against 62 s on two."""

    def __post_init__(self) -> None:
        if not self.global_ba_ratio > 1.0:
            raise ValueError(f"MappingOptions.global_ba_ratio must be > 1, got {self.global_ba_ratio!r}")
        if self.global_ba_max_refinements < 1:
            raise ValueError(
                f"MappingOptions.global_ba_max_refinements must be >= 1, got {self.global_ba_max_refinements!r}"
            )
        if self.global_ba_max_iterations < 1:
            raise ValueError(
                f"MappingOptions.global_ba_max_iterations must be >= 1, got {self.global_ba_max_iterations!r}"
            )
        if not 0.0 <= self.global_ba_function_tolerance < 1.0:
            raise ValueError(
                "MappingOptions.global_ba_function_tolerance must be in [0, 1), got "
                f"{self.global_ba_function_tolerance!r}"
            )
        if self.large_scene_images is not None and self.large_scene_images < 1:
            raise ValueError(f"MappingOptions.large_scene_images must be >= 1 or None, got {self.large_scene_images!r}")
        if self.cluster_images < MIN_MODEL_FRAMES:
            raise ValueError(
                f"MappingOptions.cluster_images must be >= {MIN_MODEL_FRAMES}, got {self.cluster_images!r}"
            )
        if self.local_ba_images < 2:
            raise ValueError(f"MappingOptions.local_ba_images must be >= 2, got {self.local_ba_images!r}")
        if self.num_threads == 0 or self.num_threads < -1:
            raise ValueError(f"MappingOptions.num_threads must be -1 or >= 1, got {self.num_threads!r}")

    refine_intrinsics: RefineIntrinsics = RefineIntrinsics.AUTO
    """Which intrinsics the bundle adjustments refine (`RefineIntrinsics`)."""

    def for_images(self, images: int) -> MappingOptions:
        """These settings for a database of `images` images: above `large_scene_images`, the global bundle
        adjustments follow `LARGE_SCENE_SCHEDULE` wherever it is lighter than these settings."""
        if self.large_scene_images is None or images <= self.large_scene_images:
            return self
        schedule = LARGE_SCENE_SCHEDULE
        return replace(
            self,
            global_ba_ratio=max(self.global_ba_ratio, schedule["global_ba_ratio"]),
            global_ba_function_tolerance=max(
                self.global_ba_function_tolerance, schedule["global_ba_function_tolerance"]
            ),
        )

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        for name in _SETTINGS_ADDED_LATER:  # at their defaults, as before they existed: old scenes resume
            if out[name] == _DEFAULTS[name]:
                del out[name]
        if self.refine_intrinsics is RefineIntrinsics.AUTO:  # as before the setting existed: old scenes resume
            del out["refine_intrinsics"]
        else:
            out["refine_intrinsics"] = self.refine_intrinsics.value
        return out

    def pipeline_options(
        self, use_priors: bool, seed: int, constant_camera_ids: Collection[int] = ()
    ) -> pycolmap.IncrementalPipelineOptions:
        """COLMAP's options for these settings (with priors: the pose-prior mapper's); `constant_camera_ids` are
        held constant (from `constant_cameras`)."""
        options = pycolmap.IncrementalPipelineOptions()
        options.min_model_size = MIN_MODEL_FRAMES
        options.use_prior_position = use_priors
        options.use_robust_loss_on_prior_position = use_priors
        options.random_seed = seed
        options.ba_global_frames_ratio = self.global_ba_ratio
        options.ba_global_points_ratio = self.global_ba_ratio
        options.ba_global_max_refinements = self.global_ba_max_refinements
        options.ba_global_max_num_iterations = self.global_ba_max_iterations
        options.ba_global_function_tolerance = self.global_ba_function_tolerance
        options.mapper.ba_global_ignore_redundant_points3D = self.ignore_redundant_points
        options.mapper.ba_local_num_images = self.local_ba_images
        options.multiple_models = self.multiple_models
        options.extract_colors = self.extract_colors
        options.num_threads = self.num_threads
        refine = self.refine_intrinsics
        if refine is RefineIntrinsics.ALL:
            options.ba_refine_principal_point = True
        elif refine in (RefineIntrinsics.FOCAL, RefineIntrinsics.NONE):
            options.ba_refine_extra_params = False
            options.mapper.abs_pose_refine_extra_params = False
        if refine is RefineIntrinsics.NONE:
            options.ba_refine_focal_length = False
            options.mapper.abs_pose_refine_focal_length = False
        options.constant_cameras = set(constant_camera_ids)
        return options


_SETTINGS_ADDED_LATER = (
    "global_ba_max_iterations",
    "global_ba_function_tolerance",
    "cluster_images",
    "large_scene_images",
)
"""`MappingOptions` fields left out of its dict (and so of the processing fingerprint) at their defaults."""
_DEFAULTS = {name: MappingOptions.__dataclass_fields__[name].default for name in _SETTINGS_ADDED_LATER}


@dataclass(frozen=True)
class MappingResult:
    models_dir: Path
    """Folder holding every model COLMAP produced, as `<index>/` binary models."""
    best_index: int
    """Index of the model with the most registered images."""
    registered_per_model: dict[int, int]

    @property
    def best_dir(self) -> Path:
        return self.models_dir / str(self.best_index)

    def model_dir(self, index: int) -> Path:
        return self.models_dir / str(index)

    def by_size(self) -> list[int]:
        """Model indices, most registered images first (ties: lower index first)."""
        return sorted(self.registered_per_model, key=lambda index: (-self.registered_per_model[index], index))


def _empty_folder(folder: Path) -> None:
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)


def _mapping_result(models_dir: Path, models: dict[int, pycolmap.Reconstruction], write: bool) -> MappingResult:
    """The result of `models` in `models_dir`, each written to `models_dir/<index>` first when `write` (for a
    mapper whose own output is not what is kept)."""
    for index, model in models.items() if write else ():
        out = models_dir / str(index)
        out.mkdir(exist_ok=True)
        model.write(str(out))
    registered = {index: model.num_reg_images() for index, model in models.items()}
    best = max(registered, key=lambda index: (registered[index], -index))
    return MappingResult(models_dir, best, registered)


def map_incremental(
    database_path: Path,
    image_root: Path,
    models_dir: Path,
    use_priors: bool = True,
    seed: int = 0,
    options: MappingOptions | None = None,
    constant_camera_ids: Collection[int] = (),
) -> MappingResult:
    """Run COLMAP's incremental mapper (with priors: the pose-prior mapper) into `models_dir`; the cameras of
    `constant_camera_ids` keep their intrinsics."""
    quiet_colmap()
    _empty_folder(models_dir)
    pipeline = (options or MappingOptions()).pipeline_options(use_priors, seed, constant_camera_ids)
    models = pycolmap.incremental_mapping(str(database_path), str(image_root), str(models_dir), options=pipeline)
    if not models:
        raise ValueError(
            f"COLMAP registered no images ({database_path}): too few features or matches; "
            "check the images, or try --matching exhaustive"
        )
    return _mapping_result(models_dir, models, write=False)


class GlobalMappingApi(Protocol):
    def __call__(
        self, database_path: str, image_path: str, output_path: str, options: Any
    ) -> dict[int, pycolmap.Reconstruction]: ...


class GlobalMapperUnavailableError(ValueError):
    """`--mapper global` with a pycolmap that has no global mapper."""


def global_mapping_api(module: ModuleType) -> GlobalMappingApi:
    """`module.global_mapping` (pycolmap's global mapper, pycolmap >= 4); an error naming the module's version
    when it lacks it or its options."""
    api = getattr(module, "global_mapping", None)
    if api is None or not hasattr(module, "GlobalPipelineOptions"):
        version = getattr(module, "__version__", "of unknown version")
        raise GlobalMapperUnavailableError(
            f"--mapper global needs pycolmap's global mapper (pycolmap.global_mapping, pycolmap 4 or newer); the "
            f"installed pycolmap {version} lacks it: use --mapper incremental, or install pycolmap 4"
        )
    return api


def check_mapper_available(mapper: Mapper) -> None:
    """Fail before any work when `mapper` is global and the installed pycolmap has no global mapper."""
    if mapper is Mapper.GLOBAL:
        global_mapping_api(pycolmap)


def global_pipeline_options(
    options: MappingOptions, seed: int, constant_camera_ids: Collection[int] = ()
) -> pycolmap.GlobalPipelineOptions:
    """COLMAP's global mapper options for these settings, on the CPU with `options.num_threads` threads.

    The global mapper's own bundle adjustments cannot hold single cameras: with `constant_camera_ids`, they hold
    every camera's intrinsics, and the prior-aware bundle adjustment after it (`map_global`) frees the others."""
    pipeline = pycolmap.GlobalPipelineOptions()
    pipeline.min_model_size = MIN_MODEL_FRAMES
    pipeline.multiple_models = options.multiple_models
    pipeline.random_seed = seed
    pipeline.num_threads = options.num_threads
    mapper = pipeline.mapper
    mapper.random_seed = seed
    mapper.num_threads = options.num_threads
    mapper.rotation_averaging.random_seed = seed
    mapper.global_positioning.random_seed = seed
    mapper.global_positioning.use_gpu = False
    mapper.retriangulation.random_seed = seed
    bundle = mapper.bundle_adjustment
    bundle.ceres.use_gpu = False
    bundle.ceres.solver_options.num_threads = options.num_threads
    _set_refined_intrinsics(bundle, RefineIntrinsics.NONE if constant_camera_ids else options.refine_intrinsics)
    return pipeline


def _prior_positions(database_path: Path) -> tuple[dict[int, np.ndarray], list[pycolmap.PosePrior]]:
    """Measured positions by COLMAP image id, and the database's pose priors as they are."""
    database = pycolmap.Database.open(str(database_path))
    try:
        priors = [p for p in database.read_all_pose_priors() if p.has_position()]
        by_data = {image.data_id.id: image.image_id for image in database.read_all_images()}
    finally:
        database.close()
    return {by_data[p.corr_data_id.id]: np.asarray(p.position, dtype=np.float64) for p in priors}, priors


PRIOR_ALIGNMENT_SIGMAS = 3.0
"""The prior alignment's RANSAC inlier threshold, in prior sigmas (the median of the priors' stated 1-sigma
radii, `sqrt(trace(covariance))`; 1 without one, COLMAP's fallback)."""


def _alignment_threshold(priors: list[pycolmap.PosePrior]) -> float:
    radii = [float(np.sqrt(np.trace(p.position_covariance))) if p.has_position_cov() else 1.0 for p in priors] or [1.0]
    return PRIOR_ALIGNMENT_SIGMAS * float(np.median(radii))


def refine_with_priors(
    reconstruction: pycolmap.Reconstruction,
    priors: list[pycolmap.PosePrior],
    positions_by_image_id: dict[int, np.ndarray],
    options: MappingOptions,
    constant_camera_ids: Collection[int],
) -> None:
    """Move a model from the global mapper onto the position priors (a RANSAC Sim3 of its camera centres),
    then refine it in one bundle adjustment with the priors (COLMAP's pose-prior bundle adjuster, the robust
    prior loss the incremental mapper uses); in place. An error when too few of its images have priors."""
    image_ids = [i for i in reconstruction.reg_image_ids() if i in positions_by_image_id]
    if len(image_ids) < 3:
        raise ValueError(f"a global model has {len(image_ids)} images with position priors; 3 are needed to place it")
    ransac = pycolmap.RANSACOptions()
    ransac.max_error = _alignment_threshold(priors)
    ransac.random_seed = 0
    names = [reconstruction.image(i).name for i in image_ids]
    locations = np.array([positions_by_image_id[i] for i in image_ids])
    model_from_priors = pycolmap.align_reconstruction_to_locations(
        reconstruction, names, locations, min_common_images=3, ransac_options=ransac
    )
    if model_from_priors is None:
        raise ValueError("a global model could not be aligned to its position priors (RANSAC found no similarity)")
    reconstruction.transform(model_from_priors)

    bundle = pycolmap.BundleAdjustmentOptions()
    _set_refined_intrinsics(bundle, options.refine_intrinsics)
    bundle.ceres.use_gpu = False
    bundle.ceres.solver_options.num_threads = options.num_threads
    prior_options = pycolmap.PosePriorBundleAdjustmentOptions()
    prior_options.alignment_ransac = ransac
    prior_options.ceres.prior_position_loss_function_type = pycolmap.LossFunctionType.CAUCHY
    config = pycolmap.BundleAdjustmentConfig()
    for image_id in reconstruction.reg_image_ids():
        config.add_image(image_id)
    for camera_id in constant_camera_ids:
        if reconstruction.exists_camera(camera_id):
            config.set_constant_cam_intrinsics(camera_id)
    pycolmap.create_pose_prior_bundle_adjuster(bundle, prior_options, config, priors, reconstruction).solve()


def map_global(
    database_path: Path,
    image_root: Path,
    models_dir: Path,
    seed: int = 0,
    options: MappingOptions | None = None,
    constant_camera_ids: Collection[int] = (),
) -> MappingResult:
    """Run COLMAP's global mapper into `models_dir`, then place and refine each model by the position priors
    (`refine_with_priors`); `options` gives the threads, models and intrinsics (its incremental bundle
    adjustment schedule does not apply). An error naming the version when pycolmap has no global mapper."""
    api = global_mapping_api(pycolmap)
    options = options or MappingOptions()
    quiet_colmap()
    _empty_folder(models_dir)
    pipeline = global_pipeline_options(options, seed, constant_camera_ids)
    models = api(str(database_path), str(image_root), str(models_dir), options=pipeline)
    models = {index: model for index, model in models.items() if model.num_reg_images() > 0}
    if not models:
        raise ValueError(
            f"COLMAP's global mapper registered no images ({database_path}): too few features or matches; "
            "check the images, or try --mapper incremental"
        )
    positions, priors = _prior_positions(database_path)
    for model in models.values():
        refine_with_priors(model, priors, positions, options, constant_camera_ids)
        if options.extract_colors:
            model.extract_colors_for_all_images(str(image_root))
    return _mapping_result(models_dir, models, write=True)


def register_left_out(
    reconstruction: pycolmap.Reconstruction,
    database_path: Path,
    options: MappingOptions,
    seed: int = 0,
    constant_camera_ids: Collection[int] = (),
) -> int:
    """Register into `reconstruction` (in place) the database's images it left out, as COLMAP's incremental
    mapper registers its next image (absolute pose against the model's points, then its structure-less
    fallback; each image tried at most `max_reg_trials` times; triangulated, then locally refined), but with no
    global bundle adjustment: that is the step whose cost grows as about N^2. Returns the images added.

    COLMAP's hierarchical merge keeps what some cluster registered; images that no cluster could register
    (frames of a panorama station, whose matches are nearly all within the station) can register against the
    merged model: at 1,963 frames this took the merged model from 1,933 to 1,950 images in 19 s, where
    continuing COLMAP's incremental mapper from it (with its global refinements) ran over 20 CPU-minutes."""
    pipeline = options.pipeline_options(True, seed, constant_camera_ids)
    mapper_options = pipeline.get_mapper()
    triangulation = pipeline.get_triangulation()
    local_bundle = pipeline.get_local_bundle_adjustment()
    database = pycolmap.Database.open(str(database_path))
    try:
        cache_options = pycolmap.DatabaseCacheOptions()
        cache_options.min_num_matches = pipeline.min_num_matches
        cache = pycolmap.DatabaseCache.create(database, cache_options)
    finally:
        database.close()
    mapper = pycolmap.IncrementalMapper(cache)
    mapper.begin_reconstruction(reconstruction)
    before = reconstruction.num_reg_images()
    trials: dict[int, int] = {}

    def register_next(structure_less: bool) -> bool:
        for image_id in mapper.find_next_images(mapper_options, structure_less):
            if trials.get(image_id, 0) >= mapper_options.max_reg_trials:
                continue
            trials[image_id] = trials.get(image_id, 0) + 1
            register = mapper.register_next_structure_less_image if structure_less else mapper.register_next_image
            if register(mapper_options, image_id):
                mapper.triangulate_image(triangulation, image_id)
                mapper.iterative_local_refinement(
                    pipeline.ba_local_max_refinements, pipeline.ba_local_max_refinement_change, mapper_options,
                    local_bundle, triangulation, image_id,
                )  # fmt: skip
                return True
        return False

    while register_next(structure_less=False) or register_next(structure_less=True):
        pass
    mapper.end_reconstruction(False)
    return reconstruction.num_reg_images() - before


def map_hierarchical(
    database_path: Path,
    image_root: Path,
    models_dir: Path,
    seed: int = 0,
    options: MappingOptions | None = None,
    constant_camera_ids: Collection[int] = (),
) -> MappingResult:
    """Run COLMAP's hierarchical mapper into `models_dir`: clusters of at most `options.cluster_images` images,
    each mapped by the incremental pose-prior mapper with `options` (`pipeline_options`), then merged; with
    `options.num_threads` threads, and as many clusters mapped at once. The largest merged model then takes the
    images it left out (`register_left_out`)."""
    options = options or MappingOptions()
    quiet_colmap()
    _empty_folder(models_dir)
    pipeline = pycolmap.HierarchicalPipelineOptions()
    pipeline.incremental_options = options.pipeline_options(True, seed, constant_camera_ids)
    pipeline.clustering_options.leaf_max_num_images = options.cluster_images
    pipeline.num_workers = options.num_threads
    pipeline.num_threads = options.num_threads
    models = pycolmap.hierarchical_mapping(str(database_path), str(image_root), str(models_dir), options=pipeline)
    models = {index: model for index, model in models.items() if model.num_reg_images() >= MIN_MODEL_FRAMES}
    if not models:
        raise ValueError(
            f"COLMAP's hierarchical mapper registered no model of {MIN_MODEL_FRAMES} images ({database_path}): "
            "too few features or matches; check the images, or try --mapper incremental"
        )
    largest = max(models, key=lambda index: (models[index].num_reg_images(), -index))
    register_left_out(models[largest], database_path, options, seed, constant_camera_ids)
    if options.extract_colors:
        models[largest].extract_colors_for_all_images(str(image_root))
    _empty_folder(models_dir)  # whatever COLMAP wrote there: only the merged models below are kept
    return _mapping_result(models_dir, models, write=True)


def run_mapper(
    mapper: Mapper,
    database_path: Path,
    image_root: Path,
    models_dir: Path,
    seed: int = 0,
    options: MappingOptions | None = None,
    constant_camera_ids: Collection[int] = (),
) -> MappingResult:
    """`map_incremental` (with priors), `map_global` or `map_hierarchical`."""
    if mapper is Mapper.GLOBAL:
        return map_global(database_path, image_root, models_dir, seed, options, constant_camera_ids)
    if mapper is Mapper.HIERARCHICAL:
        return map_hierarchical(database_path, image_root, models_dir, seed, options, constant_camera_ids)
    return map_incremental(
        database_path, image_root, models_dir, seed=seed, options=options, constant_camera_ids=constant_camera_ids
    )
