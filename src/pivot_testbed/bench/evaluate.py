"""Score a folder of renders against the ground truth of `eval_cameras.json`: one row per frame.

A render is `<renders>/<frame id>.png` (the id is `<trajectory>/<index>`), RGB, exactly the evaluation
camera's width x height. It is compared with the captured image pixel to pixel; every pixel counts
(a method that leaves pixels unrendered is scored on whatever it wrote there, as nerfstudio does).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from pivot_testbed.bench.methods.protocol import EvalCamera
from pivot_testbed.metrics import ImageMetrics

RENDER_SUFFIX = ".png"


@dataclass(frozen=True)
class FrameScore:
    frame_id: str
    trajectory: str
    role: str
    psnr: float
    ssim: float
    lpips: float


def render_path(renders_dir: Path, camera: EvalCamera) -> Path:
    return renders_dir / f"{camera.id}{RENDER_SUFFIX}"


def _load_rgb(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"), dtype=np.float32) / 255.0


def check_renders(renders_dir: Path, cameras: Sequence[EvalCamera]) -> None:
    """Every camera has a render of its size; otherwise one error listing what is wrong."""
    missing = [c.id for c in cameras if not render_path(renders_dir, c).is_file()]
    if missing:
        shown = ", ".join(missing[:5]) + (" ..." if len(missing) > 5 else "")
        raise ValueError(f"{renders_dir}: {len(missing)} of {len(cameras)} renders missing ({shown})")
    for camera in cameras:
        with Image.open(render_path(renders_dir, camera)) as image:
            size = image.size
        expected = (camera.intrinsics.width, camera.intrinsics.height)
        if size != expected:
            raise ValueError(
                f"{render_path(renders_dir, camera)}: render is {size[0]}x{size[1]}, "
                f"camera {camera.id} is {expected[0]}x{expected[1]}"
            )


def score_renders(
    export_dir: Path,
    renders_dir: Path,
    cameras: Sequence[EvalCamera],
    metrics: ImageMetrics,
    batch_size: int = 8,
    progress: Callable[[int, int], None] | None = None,
) -> list[FrameScore]:
    """PSNR, SSIM and LPIPS of every render against its captured image, in camera order."""
    check_renders(renders_dir, cameras)
    scores: list[FrameScore] = []
    for start in range(0, len(cameras), batch_size):
        chunk = cameras[start : start + batch_size]
        by_size: dict[tuple[int, int], list[EvalCamera]] = {}
        for camera in chunk:
            by_size.setdefault((camera.intrinsics.width, camera.intrinsics.height), []).append(camera)
        results = {}
        for group in by_size.values():
            predictions = np.stack([_load_rgb(render_path(renders_dir, c)) for c in group])
            targets = np.stack([_load_rgb(export_dir / c.image) for c in group])
            if targets.shape != predictions.shape:
                raise ValueError(
                    f"ground truth of {group[0].id} is {targets.shape[1:3]}, expected {predictions.shape[1:3]}"
                )
            for camera, frame in zip(group, metrics.compute(predictions, targets), strict=True):
                results[camera.id] = frame
        for camera in chunk:
            frame = results[camera.id]
            scores.append(FrameScore(camera.id, camera.trajectory, camera.role, frame.psnr, frame.ssim, frame.lpips))
        if progress:
            progress(len(scores), len(cameras))
    return scores
