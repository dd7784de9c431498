"""Incremental mapping with position priors; every model is kept, the largest is used."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import pycolmap

from pivot_testbed.sfm.colmap_log import quiet_colmap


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


def map_incremental(
    database_path: Path, image_root: Path, models_dir: Path, use_priors: bool = True, seed: int = 0
) -> MappingResult:
    """Run COLMAP's incremental mapper (with priors: the pose-prior mapper) into `models_dir`."""
    quiet_colmap()
    if models_dir.exists():
        shutil.rmtree(models_dir)
    models_dir.mkdir(parents=True)
    options = pycolmap.IncrementalPipelineOptions()
    options.use_prior_position = use_priors
    options.use_robust_loss_on_prior_position = use_priors
    options.random_seed = seed
    models = pycolmap.incremental_mapping(str(database_path), str(image_root), str(models_dir), options=options)
    if not models:
        raise ValueError(
            f"COLMAP registered no images ({database_path}): too few features or matches; "
            "check the images, or try --matching exhaustive"
        )
    registered = {index: model.num_reg_images() for index, model in models.items()}
    best = max(registered, key=lambda index: (registered[index], -index))
    return MappingResult(models_dir, best, registered)
