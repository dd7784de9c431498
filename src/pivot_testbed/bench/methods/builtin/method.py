"""The built-in reconstruction method: fixed-pose COLMAP triangulation + plane-sweep stereo, splatted.

`train`: sparse points at the fixed poses (`sparse`), dense plane-sweep points (`dense`), floaters dropped, disc
radii from the point spacing, the background by direction (`environment`), kept as `cloud`; `render`: `splat`.
Why it exists and how it reacts to the conditions: docs/builtin-method.md.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pivot_testbed import jsonio
from pivot_testbed.bench.methods.builtin.cloud import PointStage, TrainedCloud, load_cloud, save_cloud
from pivot_testbed.bench.methods.builtin.dense import DenseOptions, dense_points
from pivot_testbed.bench.methods.builtin.environment import EnvironmentOptions, learn_environment
from pivot_testbed.bench.methods.builtin.sparse import SparseOptions, SparsePoints, triangulate_fixed
from pivot_testbed.bench.methods.builtin.splat import SplatCloud, SplatOptions, local_spacing, render_splats
from pivot_testbed.bench.methods.builtin.training_views import TrainingView, read_model, read_training_views
from pivot_testbed.bench.methods.options import settings_from_options
from pivot_testbed.bench.methods.protocol import EvalCamera, write_render
from pivot_testbed.export.layout import IMAGES
from pivot_testbed.fsutil import atomic_write_text

TRAIN_SUMMARY = "train.json"
IMPLEMENTATION_VERSION = 6
"""Bump when a change alters results, so earlier runs are not mistaken for current ones."""


@dataclass(frozen=True)
class BuiltinSettings:
    """Everything that shapes the built-in method's results (recorded with every run)."""

    sparse: SparseOptions = field(default_factory=SparseOptions)
    dense: DenseOptions | None = field(default_factory=DenseOptions)
    """Plane-sweep densification; None renders the sparse COLMAP points alone."""
    splat: SplatOptions = field(default_factory=SplatOptions)
    environment: EnvironmentOptions | None = field(default_factory=EnvironmentOptions)
    """The background map by direction (sky, far terrain); None fills the background from the pyramid."""
    spacing_neighbours: int = 8
    """Neighbours whose median distance is a point's local spacing."""
    radius_scale: float = 1.0
    """Disc radius = this x the local spacing (1: discs reach their neighbours, so surfaces close)."""
    radius_cap: float = 1.5
    """... but at most this x the cloud's median spacing, so an isolated (often wrong) point stays small."""
    isolated_spacing: float | None = 4.0
    """Points whose local spacing exceeds this x the cloud's median spacing are dropped before the background
    map and the discs are made (None keeps every point). Such isolated points are mostly wrong matches
    floating in free space, the blobs in a render's sky: what 3DGS prunes and COLMAP's fusion filters."""

    def __post_init__(self) -> None:
        if self.spacing_neighbours < 1 or self.radius_scale <= 0 or self.radius_cap <= 0:
            raise ValueError("builtin settings: spacing_neighbours >= 1, radius_scale and radius_cap positive")
        if self.isolated_spacing is not None and self.isolated_spacing < 1:
            raise ValueError(
                f"builtin settings: isolated_spacing must be at least 1 (or None), got {self.isolated_spacing}"
            )


def _radii(xyz: NDArray[np.float64], settings: BuiltinSettings) -> NDArray[np.float64]:
    spacing = local_spacing(xyz, settings.spacing_neighbours)
    if len(spacing) == 0:
        return spacing
    return settings.radius_scale * np.minimum(spacing, settings.radius_cap * float(np.median(spacing)))


def _not_isolated(xyz: NDArray[np.float64], settings: BuiltinSettings) -> NDArray[np.bool_]:
    """True for the points `isolated_spacing` keeps."""
    if settings.isolated_spacing is None or len(xyz) < 2:
        return np.ones(len(xyz), dtype=bool)
    spacing = local_spacing(xyz, settings.spacing_neighbours)
    return np.asarray(spacing <= settings.isolated_spacing * float(np.median(spacing)))


def _mean_colour(views: Sequence[TrainingView]) -> NDArray[np.float32]:
    if not views:
        return np.full(3, 0.5, np.float32)
    means = [view.image.reshape(-1, 3).mean(axis=0) for view in views]
    return (np.mean(means, axis=0) / 255.0).astype(np.float32)


def _combine(
    sparse: SparsePoints, dense_xyz: NDArray[np.float64], dense_rgb: NDArray[np.uint8], support: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.uint8], NDArray[np.uint8], NDArray[np.float64], NDArray[np.int64]]:
    xyz = np.concatenate([sparse.xyz, dense_xyz])
    rgb = np.concatenate([sparse.rgb, dense_rgb])
    stage = np.concatenate(
        [np.full(len(sparse.xyz), PointStage.SPARSE, np.uint8), np.full(len(dense_xyz), PointStage.DENSE, np.uint8)]
    )
    error = np.concatenate([sparse.error_px, np.full(len(dense_xyz), np.nan)])
    track = np.concatenate([sparse.track_length, support])
    return xyz, rgb, stage, error, track


class BuiltinMethod:
    """Fixed-pose triangulation + plane-sweep stereo + point splatting (see the module docstring)."""

    name = "builtin"

    def __init__(self, settings: BuiltinSettings | None = None) -> None:
        self.config = settings or BuiltinSettings()

    @classmethod
    def from_options(cls, **options: Any) -> BuiltinMethod:
        """Build from keyword options: `sparse`, `dense` and `environment` (None to switch either off) and `splat`
        as dicts of their fields, and the other `BuiltinSettings` fields as values. ValueError for an unknown
        option."""
        return cls(settings_from_options(BuiltinSettings, options, "builtin"))

    def settings(self) -> dict[str, Any]:
        return {"implementation_version": IMPLEMENTATION_VERSION, **asdict(self.config)}

    def train(self, export_dir: Path, work_dir: Path, seed: int) -> None:
        """Reconstruct the coloured points of the export's training images into `work_dir`."""
        export_dir, work_dir = Path(export_dir), Path(work_dir)
        work_dir.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        model = read_model(export_dir)
        views = read_training_views(export_dir, model)
        sparse = triangulate_fixed(model, export_dir / IMAGES, work_dir, self.config.sparse, seed)
        summary: dict[str, Any] = {"seed": seed, "training_images": len(views), "sparse": sparse.summary}
        dense_xyz, dense_rgb, support = np.zeros((0, 3)), np.zeros((0, 3), np.uint8), np.zeros(0, np.int64)
        if self.config.dense is not None:
            mark = time.perf_counter()
            dense = dense_points(views, sparse.xyz, self.config.dense)
            dense_xyz, dense_rgb, support = dense.xyz, dense.rgb, dense.support
            summary["dense"] = {
                "depth_maps": dense.depth_maps,
                "points": len(dense.xyz),
                "seconds": time.perf_counter() - mark,
            }
        xyz, rgb, stage, error, track = _combine(sparse, dense_xyz, dense_rgb, support)
        keep = _not_isolated(xyz, self.config)
        xyz, rgb, stage, error, track = xyz[keep], rgb[keep], stage[keep], error[keep], track[keep]
        summary["isolated_dropped"] = int(np.count_nonzero(~keep))
        environment = None
        if self.config.environment is not None:
            mark = time.perf_counter()
            environment = learn_environment(views, xyz, self.config.environment)
            summary["environment"] = {
                "known_bins": int((environment.weight > 0).sum()),
                "bins": int(environment.weight.size),
                "seconds": time.perf_counter() - mark,
            }
        radius = _radii(xyz, self.config)
        cloud = TrainedCloud(xyz, rgb, radius, stage, error, track, _mean_colour(views), environment)
        save_cloud(work_dir, cloud)
        summary["points"] = len(cloud)
        summary["train_s"] = time.perf_counter() - start
        summary["settings"] = self.settings()
        atomic_write_text(work_dir / TRAIN_SUMMARY, jsonio.dumps(summary, TRAIN_SUMMARY, indent=1, default=str) + "\n")

    def render(self, export_dir: Path, work_dir: Path, cameras: Sequence[EvalCamera], out_dir: Path) -> None:
        """Write `out_dir/<camera.id>.png` for every camera from the points `train` kept in `work_dir`."""
        trained = load_cloud(Path(work_dir))
        splats = SplatCloud(trained.xyz, trained.rgb, trained.radius)
        for camera in cameras:
            image = render_splats(
                splats,
                camera.intrinsics,
                camera.world_from_cam,
                trained.background_rgb,
                self.config.splat,
                trained.environment,
            )
            write_render(out_dir, camera.id, image)
