"""Incremental mapping with position priors; every model of at least `MIN_MODEL_FRAMES` images is kept."""

from __future__ import annotations

import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import pycolmap

from pivot_testbed.sfm.colmap_log import quiet_colmap

MIN_MODEL_FRAMES = 10
"""Fewest registered images of a model that is kept (COLMAP's `min_model_size`, whose default this is, set
explicitly): the mapper drops smaller models itself, and ten frames are enough to place a model by its own
position priors (three non-collinear ones would do)."""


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

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    def pipeline_options(
        self, use_priors: bool, seed: int, image_names: list[str] | None = None
    ) -> pycolmap.IncrementalPipelineOptions:
        """COLMAP's options for these settings (with priors: the pose-prior mapper's), optionally mapping only
        `image_names` (names below the image root)."""
        options = pycolmap.IncrementalPipelineOptions()
        options.min_model_size = MIN_MODEL_FRAMES
        if image_names:
            options.image_names = list(image_names)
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
    image_names: list[str] | None = None,
) -> MappingResult:
    """Run COLMAP's incremental mapper (with priors: the pose-prior mapper) into `models_dir`, on every image
    of the database or only on `image_names`."""
    quiet_colmap()
    if models_dir.exists():
        shutil.rmtree(models_dir)
    models_dir.mkdir(parents=True)
    pipeline = (options or MappingOptions()).pipeline_options(use_priors, seed, image_names)
    models = pycolmap.incremental_mapping(str(database_path), str(image_root), str(models_dir), options=pipeline)
    if not models:
        raise ValueError(
            f"COLMAP registered no images ({database_path}): too few features or matches; "
            "check the images, or try --matching exhaustive"
        )
    registered = {index: model.num_reg_images() for index, model in models.items()}
    best = max(registered, key=lambda index: (registered[index], -index))
    return MappingResult(models_dir, best, registered)
