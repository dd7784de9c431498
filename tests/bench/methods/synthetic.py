"""A small COLMAP-format export of a synthetic world, written with the export's own writers.

An inward orbit (radius 40 m, 35 m up) of 20 frames: every 5th is held out ("seen"), the other 16 train.
A lower, closer orbit (34 m, 14 m up, looking at the tower) gives 4 "unseen" frames far from the training
poses. Images are rendered at the true poses; the training poses written into `sparse/0` are the true ones,
or the true ones rotated and shifted (an MM-like condition: the pixels no longer agree with the poses).
Evaluation cameras keep the true poses in every variant, so the scores compare like with like. Poses are
normalized like an export's (centre = mean training camera centre, largest coordinate 1).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image
from scipy.spatial.transform import Rotation

from pivot_testbed.documents import dump_document
from pivot_testbed.export.colmap import write_colmap_model
from pivot_testbed.export.condition import ExportCondition
from pivot_testbed.export.eval_cameras import eval_cameras_document
from pivot_testbed.export.layout import COLMAP_MODEL, EVAL_CAMERAS, IMAGES, MANIFEST, ExportedFrame
from pivot_testbed.export.normalization import Normalization
from pivot_testbed.export.split import FrameSplit
from pivot_testbed.geometry.frames import look_at, make_pose
from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource, PoseSource
from pivot_testbed.scene.model import Intrinsics
from pivot_testbed.synth.render import render
from pivot_testbed.synth.world import World

WIDTH, HEIGHT = 320, 180
CAMERA = Intrinsics(
    model=CameraModel.PINHOLE, width=WIDTH, height=HEIGHT, params=[220.8, 220.8, 160.0, 90.0], source="true"
)
"""About 72 degrees across (the Mini 4 Pro's 24 mm-equivalent lens) at 320x180."""
ORBIT = "orbit_inward_high"
LOW = "orbit_inward_low"
ORBIT_FRAMES = 20
HOLDOUT_EVERY = 5
LOW_FRAMES = 4


@dataclass(frozen=True)
class SyntheticFrame:
    id: str
    trajectory: str
    split: FrameSplit
    world_from_cam: NDArray[np.float64]
    """True pose, ENU metres, OpenCV axes."""
    image: NDArray[np.uint8]


def render_frames(world: World) -> list[SyntheticFrame]:
    """Render the orbit and the low trajectory at their true poses."""
    frames = []
    for index in range(ORBIT_FRAMES):
        angle = 2.0 * np.pi * index / ORBIT_FRAMES
        pose = look_at([40.0 * np.cos(angle), 40.0 * np.sin(angle), 35.0], [0.0, 0.0, 2.0])
        split = FrameSplit.SEEN if index % HOLDOUT_EVERY == HOLDOUT_EVERY - 1 else FrameSplit.TRAIN
        frames.append(SyntheticFrame(f"{ORBIT}/{index:04d}", ORBIT, split, pose, render(world, pose, CAMERA)))
    for index in range(LOW_FRAMES):
        angle = 2.0 * np.pi * (index + 0.3) / LOW_FRAMES
        pose = look_at([34.0 * np.cos(angle), 34.0 * np.sin(angle), 14.0], [0.0, 0.0, 5.0])
        frames.append(SyntheticFrame(f"{LOW}/{index:04d}", LOW, FrameSplit.UNSEEN, pose, render(world, pose, CAMERA)))
    return frames


def perturbed(pose: NDArray[np.float64], rng: np.random.Generator, rotation_deg: float, shift_m: float) -> NDArray:
    """`pose` rotated by `rotation_deg` about a random axis and moved `shift_m` in a random direction."""
    axis, direction = rng.normal(size=3), rng.normal(size=3)
    rotation = Rotation.from_rotvec(np.radians(rotation_deg) * axis / np.linalg.norm(axis)).as_matrix()
    return make_pose(pose[:3, :3] @ rotation, pose[:3, 3] + shift_m * direction / np.linalg.norm(direction))


def write_export(
    out: Path, frames: list[SyntheticFrame], rotation_deg: float = 0.0, shift_m: float = 0.0, seed: int = 0
) -> Path:
    """Write the export folder `out`; training poses perturbed by `rotation_deg` / `shift_m` when non-zero."""
    rng = np.random.default_rng(seed)
    centres = np.array([f.world_from_cam[:3, 3] for f in frames if f.split is FrameSplit.TRAIN])
    centre = centres.mean(axis=0)
    normalization = Normalization(
        centre_m=(float(centre[0]), float(centre[1]), float(centre[2])),
        scale=float(1.0 / np.abs(centres - centre).max()),
    )
    perturb = rotation_deg > 0 or shift_m > 0
    exported = []
    for frame in frames:
        pose = frame.world_from_cam
        if perturb and frame.split is FrameSplit.TRAIN:
            pose = perturbed(pose, rng, rotation_deg, shift_m)
        image = f"{IMAGES}/{frame.trajectory}__{frame.id.rsplit('/', 1)[1]}.png"
        (out / image).parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(frame.image).save(out / image)
        source = PoseSource.MEASURED if perturb and frame.split is FrameSplit.TRAIN else PoseSource.TRUE
        exported.append(
            ExportedFrame(
                id=frame.id,
                trajectory=frame.trajectory,
                split=frame.split,
                image=image,
                captured_image=image,
                source_image=image,
                export_from_cam=normalization.pose_to_export(pose),
                translation_source=source,
                rotation_source=source,
                fell_back=False,
                intrinsics=CAMERA,
                image_intrinsics=CAMERA,
                undistorted=False,
            )
        )
    write_colmap_model(out / COLMAP_MODEL, exported, None)
    condition = ExportCondition.parse("MM" if perturb else "TT", IntrinsicsSource.TRUE.value, eval_poses="TT")
    header = {"scene": "synthetic", "condition": condition.as_dict()}
    (out / EVAL_CAMERAS).write_text(
        dump_document(eval_cameras_document(exported, (), "synthetic", header["condition"]), EVAL_CAMERAS)
    )
    manifest = {"schema_version": 1, "kind": "pivot-export", "format": "colmap", **header}
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1))
    return out
