"""Render every camera of an export's `eval_cameras.json` from a trained nerfstudio model.

    python -m pivot_nerfstudio.render --config OUTPUT/config.yml --export EXPORT --out RENDERS [--ids IDS.json]

writes `RENDERS/<camera id>.png` for every camera, or for those whose ids the JSON list IDS.json holds
(8-bit RGB, exactly the camera's width x height; the id is `<trajectory>/<index>`, so one folder per
trajectory). The model is loaded with nerfstudio's own
`eval_setup`; each camera gets its pose (`transform_matrix`, OpenGL axes, the export's world), its
intrinsics, distortion and camera type, and is rendered with `model.get_outputs_for_camera`.

The render must show the captured camera, distortion included (the scoring protocol of
`eval_cameras.json`). Ray-based models (nerfacto) do that themselves: nerfstudio's ray generation
undistorts perspective (Brown) and fisheye (Kannala-Brandt) pixel coordinates. Splatfacto's rasterizer is
pinhole only and ignores distortion, so for a distorted camera it renders a pinhole canvas with the same
focal lengths that covers every pixel's undistorted direction (at most `MAX_CANVAS` times the image per
axis) and resamples it bilinearly at those directions (`--distortion warp`; `auto` picks it for splatfacto).

Before rendering, the model's training cameras are checked against the export's `train_filenames`
frames: equal poses prove that the model's world is the export's (a model trained with a dataparser that
re-normalized the poses is refused).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from nerfstudio.cameras import camera_utils
from nerfstudio.cameras.cameras import CameraType
from nerfstudio.engine.trainer import TrainerConfig
from nerfstudio.models.base_model import Model
from nerfstudio.models.splatfacto import SplatfactoModel
from nerfstudio.pipelines.base_pipeline import Pipeline
from nerfstudio.utils.eval_utils import eval_setup
from PIL import Image

from pivot_nerfstudio.cameras import CameraRecord, ExportError, from_colmap, to_cameras
from pivot_nerfstudio.dataparser import read_transforms, split_records
from pivot_nerfstudio.eval_cameras import EVAL_CAMERAS, EvalCamerasError, read_eval_cameras_document

MAX_CANVAS = 3.0
"""The pinhole canvas of a distorted camera spans at most this many times its image, per axis (centred)."""
MAX_FISHEYE_ANGLE = math.radians(85.0)
"""Directions further than this from the optical axis have no pinhole canvas pixel (they are left black)."""
POSE_TOLERANCE = 1e-4
"""Largest difference between the model's training poses and the export's (float32 round-off)."""
CHECKPOINT_GLOBALS = (np.core.multiarray.scalar, np.dtype, np.dtypes.Float64DType)
"""What nerfstudio 1.1.5 checkpoints hold besides tensors (numpy float64 learning rates of the optimizers and
schedulers). nerfstudio loads checkpoints with `torch.load`, whose default became `weights_only=True` in
torch 2.6, which refuses them; these are allowed for the load, nothing else."""

Renderer = Callable[[CameraRecord], np.ndarray]
"""Renders one undistorted-or-native camera to an (h, w, 3) float image in [0, 1]."""


def read_eval_cameras(export: Path) -> list[tuple[str, CameraRecord]]:
    """(id, camera) of every camera of `eval_cameras.json`, in file order (validated against its schema)."""
    try:
        document = read_eval_cameras_document(export)
    except EvalCamerasError as error:
        raise ExportError(str(error)) from None
    cameras = []
    for index, record in enumerate(document["cameras"]):
        where = f"{export / EVAL_CAMERAS}: $.cameras[{index}] ({record['id']})"
        cameras.append((record["id"], from_colmap(record["intrinsics"], record["transform_matrix"], where)))
    return cameras


def check_same_world(pipeline: Pipeline, export: Path) -> None:
    """Raise unless the model's training cameras have the export's training poses (matched by image name)."""
    document, _ = read_transforms(export)
    expected = {Path(name).name: record for name, record in split_records(document, "train", str(export))}
    outputs = pipeline.datamanager.train_dataparser_outputs
    poses = outputs.cameras.camera_to_worlds.cpu().numpy()
    for filename, pose in zip(outputs.image_filenames, poses, strict=True):
        record = expected.get(Path(filename).name)
        if record is None:
            raise ExportError(f"the model trained on {filename}, which is not a training frame of {export}")
        difference = float(np.abs(pose - np.asarray(record.camera_to_world)).max())
        if difference > POSE_TOLERANCE:
            raise ExportError(
                f"the model's pose of {Path(filename).name} differs from the export's by {difference:.2e}: it was "
                "trained in another world (a dataparser that re-normalizes poses?); train with `pivot-data`"
            )


def native_renderer(model: Model) -> Renderer:
    """Renders a camera as it is (nerfstudio applies its distortion and camera type)."""

    def render(record: CameraRecord) -> np.ndarray:
        camera = to_cameras([record]).to(model.device)
        with torch.no_grad():
            rgb = model.get_outputs_for_camera(camera)["rgb"]
        return rgb.detach().cpu().numpy().astype(np.float64)

    return render


def _undistorted_directions(record: CameraRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pinhole image-plane coordinates (x/z, y/z) of every pixel centre's ray, and which are valid, (h, w) each."""
    v, u = np.mgrid[0 : record.height, 0 : record.width].astype(np.float64) + 0.5
    distorted = torch.from_numpy(np.stack([(u - record.cx) / record.fx, (v - record.cy) / record.fy], axis=-1))
    params = torch.tensor(record.distortion, dtype=torch.float64).expand((*distorted.shape[:-1], 6))
    undistorted = camera_utils.radial_and_tangential_undistort(distorted, params).numpy()
    x, y = undistorted[..., 0], undistorted[..., 1]
    if record.camera_type is CameraType.FISHEYE:
        theta = np.hypot(x, y)  # equidistant coordinates: the radius is the angle from the optical axis
        valid = theta < MAX_FISHEYE_ANGLE
        scale = np.where(theta > 0, np.tan(np.minimum(theta, MAX_FISHEYE_ANGLE)) / np.maximum(theta, 1e-12), 1.0)
        x, y = x * scale, y * scale
    else:
        valid = np.ones_like(x, dtype=bool)
    return x, y, valid & np.isfinite(x) & np.isfinite(y)


def _canvas_span(coords: np.ndarray, size: int) -> tuple[int, int]:
    """The canvas pixel range covering `coords` with a pixel to spare for bilinear sampling, at most
    `MAX_CANVAS` times `size` (centred on the image)."""
    margin = (MAX_CANVAS - 1.0) / 2.0 * size
    low = max(math.floor(float(coords.min())) - 1, math.floor(-margin))
    high = min(math.ceil(float(coords.max())) + 1, math.ceil(size + margin))
    return low, high


def warp_renderer(pinhole: Renderer) -> Renderer:
    """Renders a distorted camera through a pinhole canvas resampled at every pixel's undistorted direction."""

    def render(record: CameraRecord) -> np.ndarray:
        if record.camera_type is CameraType.PERSPECTIVE and not any(record.distortion):
            return pinhole(record)
        x, y, valid = _undistorted_directions(record)
        u, v = record.fx * x + record.cx, record.fy * y + record.cy  # canvas pixel coordinates, before cropping
        if not valid.any():
            raise ExportError(f"a {record.width}x{record.height} camera with no pixel inside a pinhole's field of view")
        x0, x1 = _canvas_span(u[valid], record.width)
        y0, y1 = _canvas_span(v[valid], record.height)
        canvas = CameraRecord(
            record.camera_to_world,
            CameraType.PERSPECTIVE,
            record.fx,
            record.fy,
            record.cx - x0,
            record.cy - y0,
            x1 - x0,
            y1 - y0,
            (0.0,) * 6,
        )
        image = pinhole(canvas).astype(np.float32)
        # cv2.remap samples at integer coordinates = pixel centres, which sit at +0.5 in our convention.
        map_x = np.where(valid, u - x0 - 0.5, -1e6).astype(np.float32)
        map_y = np.where(valid, v - y0 - 0.5, -1e6).astype(np.float32)
        warped = cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        return warped.astype(np.float64)

    return render


def write_png(path: Path, rgb: np.ndarray, width: int, height: int) -> None:
    """Write an (h, w, 3) image in [0, 1] as 8-bit RGB, checking its size."""
    if rgb.shape != (height, width, 3):
        raise RuntimeError(f"{path}: rendered {rgb.shape}, expected ({height}, {width}, 3)")
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)).save(path)


def render_export(
    config: Path, export: Path, out: Path, distortion: str = "auto", ids: Sequence[str] | None = None
) -> tuple[list[Path], str]:
    """Render the evaluation cameras of `export` (all, or those of `ids`) with the model of `config` into `out`.

    Returns the files written and the distortion mode used (`native` or `warp`)."""
    cameras = read_eval_cameras(export)
    if ids is not None:
        unknown = sorted(set(ids) - {camera_id for camera_id, _ in cameras})
        if unknown:
            raise ExportError(f"{export / EVAL_CAMERAS}: no camera {', '.join(unknown[:5])}")
        cameras = [(camera_id, record) for camera_id, record in cameras if camera_id in set(ids)]

    def relocate(trainer: TrainerConfig) -> TrainerConfig:
        # Read the checkpoint beside config.yml and the data from `export`, wherever they were at training time.
        trainer.output_dir = config.resolve().parents[3]  # <output_dir>/<experiment>/<method>/<timestamp>/config.yml
        trainer.pipeline.datamanager.data = export
        return trainer

    with torch.serialization.safe_globals(list(CHECKPOINT_GLOBALS)):
        _, pipeline, _, _ = eval_setup(config, test_mode="inference", update_config_callback=relocate)
    check_same_world(pipeline, export)
    model = pipeline.model
    if distortion == "auto":
        distortion = "warp" if isinstance(model, SplatfactoModel) else "native"
    render = warp_renderer(native_renderer(model)) if distortion == "warp" else native_renderer(model)
    written = []
    for camera_id, record in cameras:
        path = out / f"{camera_id}.png"
        write_png(path, render(record), record.width, record.height)
        written.append(path)
    return written, distortion


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m pivot_nerfstudio.render", description=__doc__.split("\n")[0])
    parser.add_argument("--config", type=Path, required=True, help="config.yml of the ns-train run")
    parser.add_argument("--export", type=Path, required=True, help="the export it trained on (eval_cameras.json)")
    parser.add_argument("--out", type=Path, required=True, help="folder for <camera id>.png")
    parser.add_argument(
        "--distortion",
        choices=("auto", "native", "warp"),
        default="auto",
        help="native: the model applies the camera's distortion; warp: render pinhole, then distort; "
        "auto: warp for splatfacto, else native",
    )
    parser.add_argument("--ids", type=Path, help="a JSON list of the camera ids to render (default: all)")
    args = parser.parse_args(argv)
    ids = None if args.ids is None else json.loads(args.ids.read_text(encoding="utf-8"))
    written, mode = render_export(args.config, args.export, args.out, args.distortion, ids)
    summary: dict[str, Any] = {"rendered": len(written), "out": str(args.out), "distortion": mode}
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
