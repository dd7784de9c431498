"""`pivot-data`: a nerfstudio dataparser that reads a `pivot export` folder as written.

What differs from nerfstudio's own `nerfstudio-data` parser, and why:

- Camera models per frame. A pivot export with `--mixed-models per-frame` writes `camera_model: PER_FRAME`
  and a `camera_model` on every frame (PIVOT v1's wide-FOV fisheye traversals beside standard perspective
  orbits); the stock parser takes one model per file. Each frame's model (`PINHOLE`, `OPENCV`,
  `OPENCV_FISHEYE`; a file-level model where the frame has none) gives its `CameraType`, and its own
  `fl_x fl_y cx cy w h` and `k1 k2 k3 k4 p1 p2` its intrinsics and distortion.
- No normalization. The export is already normalized, with one transform shared by every condition of a
  benchmark (see the export's manifest). The stock parser re-orients, re-centres and re-scales over train
  AND evaluation frames, which would give each condition its own world and let evaluation poses leak into
  it. Here the poses are `transform_matrix` as written (OpenGL camera axes), scale 1; there is nothing to
  switch off.
- The export's split. `train` is `train_filenames`; `val` and `test` are `val_filenames` / `test_filenames`
  (both: every evaluation frame, seen and unseen), in the order listed. A missing list is an error, never a
  fraction or interval split of our own.
- Exact downscales. `downscale_factor` n reads `images_<n>/` (`pivot export --downscale n`:
  floor(w/n) x floor(h/n), box average) with fx, fy, cx, cy divided by n; it is never guessed from the image
  size, and missing images are an error naming the export option.
- Points. `ply_file_path` (the scene's sparse points, already in the export's world) becomes
  `points3D_xyz` / `points3D_rgb` for splatfacto's initialisation, read with open3d as the stock parser
  reads it (colours rounded back to 8 bits rather than truncated).

`dataparser_transform` is the export's `applied_transform` (the similarity ENU world -> export world, scale
folded in) and `dataparser_scale` its `applied_scale` (1), as the stock parser would give with its
normalization off, so nerfstudio's `dataparser_transforms.json` still maps the scene's world into the model's.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from nerfstudio.data.dataparsers.base_dataparser import DataParser, DataParserConfig, DataparserOutputs
from nerfstudio.data.scene_box import SceneBox
from nerfstudio.plugins.registry_dataparser import DataParserSpecification

from pivot_nerfstudio.cameras import CameraRecord, ExportError, from_transforms_frame, to_cameras

TRANSFORMS = "transforms.json"
SPLIT_LISTS = {"train": "train_filenames", "val": "val_filenames", "test": "test_filenames"}


@dataclass
class PivotDataParserConfig(DataParserConfig):
    """A `pivot export` folder (nerfstudio format), read as written: per-frame camera models and intrinsics,
    the export's own normalization (no re-orienting, re-centring or re-scaling) and its train / evaluation lists."""

    _target: type = field(default_factory=lambda: PivotDataParser)
    data: Path = Path()
    """The export folder, or its transforms.json."""
    downscale_factor: int = 1
    """Read images_<n>/ (written by `pivot export --downscale n`), intrinsics divided by n; 1: full resolution."""
    scene_scale: float = 1.0
    """Half side of the scene box, in export units (the training camera centres lie in [-1, 1])."""
    load_points: bool = True
    """Load the export's `ply_file_path` points (splatfacto's initialisation), if it has any."""


def _data_paths(data: Path) -> tuple[Path, Path]:
    """(transforms.json, the folder its paths are relative to)."""
    if data.suffix == ".json":
        return data, data.parent
    return data / TRANSFORMS, data


def read_transforms(data: Path) -> tuple[dict[str, Any], Path]:
    """The transforms.json document of an export (folder or file), and the folder its paths are relative to."""
    path, folder = _data_paths(data)
    if not path.is_file():
        raise ExportError(f"{path}: not found (is {data} a `pivot export --format nerfstudio` folder?)")
    document = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(document, dict) or not isinstance(document.get("frames"), list):
        raise ExportError(f"{path}: expected an object with a 'frames' list")
    return document, folder


def split_records(document: dict[str, Any], split: str, where: str) -> list[tuple[str, CameraRecord]]:
    """(file_path, camera) of the frames of `split`, in the order of its filename list."""
    key = SPLIT_LISTS.get(split)
    if key is None:
        raise ExportError(f"{where}: unknown split {split!r} (expected {', '.join(SPLIT_LISTS)})")
    if key not in document:
        raise ExportError(f"{where}: no {key} (a pivot export lists its train and evaluation frames)")
    by_path = {frame.get("file_path"): (index, frame) for index, frame in enumerate(document["frames"])}
    file_model = document.get("camera_model", "PER_FRAME")
    records = []
    for name in document[key]:
        if name not in by_path:
            raise ExportError(f"{where}: {key} lists {name!r}, which no frame has as file_path")
        index, frame = by_path[name]
        records.append((name, from_transforms_frame(frame, file_model, f"{where}: frames[{index}] ({name})")))
    if not records:
        raise ExportError(f"{where}: {key} is empty")
    return records


def _points(ply: Path) -> dict[str, torch.Tensor]:
    """`points3D_xyz` (float32) and `points3D_rgb` (uint8) of a PLY point cloud, as nerfstudio's parser reads them."""
    import open3d as o3d  # slow to import: only when there are points to read

    if not ply.is_file():
        raise ExportError(f"{ply}: ply_file_path points to a missing file")
    cloud = o3d.io.read_point_cloud(str(ply))
    if len(cloud.points) == 0:
        return {}
    return {
        "points3D_xyz": torch.from_numpy(np.asarray(cloud.points, dtype=np.float32)),
        "points3D_rgb": torch.from_numpy(np.rint(np.asarray(cloud.colors) * 255).astype(np.uint8)),
    }


@dataclass
class PivotDataParser(DataParser):
    """Reads a `pivot export` as written (see the module docstring)."""

    config: PivotDataParserConfig

    def _generate_dataparser_outputs(self, split: str = "train", **kwargs: Any) -> DataparserOutputs:
        document, folder = read_transforms(self.config.data)
        where = str(_data_paths(self.config.data)[0])
        factor = self.config.downscale_factor
        if factor < 1:
            raise ExportError(f"downscale_factor must be at least 1, got {factor}")
        records = split_records(document, split, where)
        images = [
            folder / name if factor == 1 else folder / f"images_{factor}" / Path(name).name for name, _ in records
        ]
        missing = [str(path) for path in images if not path.is_file()]
        if missing:
            hint = f" (export with `pivot export --downscale {factor}`)" if factor > 1 else ""
            raise ExportError(f"{where}: {len(missing)} {split} images missing{hint}, e.g. {missing[0]}")
        cameras = to_cameras([record.downscaled(factor) for _, record in records])
        metadata: dict[str, Any] = {}
        if self.config.load_points and "ply_file_path" in document:
            metadata.update(_points(folder / document["ply_file_path"]))
        applied = torch.tensor(document.get("applied_transform", torch.eye(4)[:3].tolist()), dtype=torch.float32)
        s = self.config.scene_scale
        return DataparserOutputs(
            image_filenames=images,
            cameras=cameras,
            scene_box=SceneBox(aabb=torch.tensor([[-s, -s, -s], [s, s, s]], dtype=torch.float32)),
            dataparser_transform=applied[:3],
            dataparser_scale=float(document.get("applied_scale", 1.0)),
            metadata=metadata,
        )


pivot_dataparser = DataParserSpecification(
    config=PivotDataParserConfig(),
    description="A pivot-testbed export as written: per-frame camera models, no re-normalization, its own split.",
)
