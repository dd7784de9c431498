"""Incremental mapping with position priors; every model of at least `MIN_MODEL_FRAMES` images is kept."""

from __future__ import annotations

import shutil
from collections.abc import Collection
from dataclasses import asdict, dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

import pycolmap

from pivot_testbed.scene.enums import CameraModel
from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.sfm.colmap_log import quiet_colmap

MIN_MODEL_FRAMES = 10
"""Fewest registered images of a model that is kept (COLMAP's `min_model_size`, whose default this is, set
explicitly): the mapper drops smaller models itself, and ten frames are enough to place a model by its own
position priors (three non-collinear ones would do)."""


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
        if self.local_ba_images < 2:
            raise ValueError(f"MappingOptions.local_ba_images must be >= 2, got {self.local_ba_images!r}")
        if self.num_threads == 0 or self.num_threads < -1:
            raise ValueError(f"MappingOptions.num_threads must be -1 or >= 1, got {self.num_threads!r}")

    refine_intrinsics: RefineIntrinsics = RefineIntrinsics.AUTO
    """Which intrinsics the bundle adjustments refine (`RefineIntrinsics`)."""

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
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
    if models_dir.exists():
        shutil.rmtree(models_dir)
    models_dir.mkdir(parents=True)
    pipeline = (options or MappingOptions()).pipeline_options(use_priors, seed, constant_camera_ids)
    models = pycolmap.incremental_mapping(str(database_path), str(image_root), str(models_dir), options=pipeline)
    if not models:
        raise ValueError(
            f"COLMAP registered no images ({database_path}): too few features or matches; "
            "check the images, or try --matching exhaustive"
        )
    registered = {index: model.num_reg_images() for index, model in models.items()}
    best = max(registered, key=lambda index: (registered[index], -index))
    return MappingResult(models_dir, best, registered)
