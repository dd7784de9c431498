"""The oracle: a synthetic scene's own world, rendered through each evaluation camera as it is given.

It separates what a condition does to the cameras from what a reconstruction cannot do: `train` places the
true world where the condition's training cameras put it (`align_centres`, the inverse of BM2's reference
alignment), `render` ray-traces it (`synth.render`) at each evaluation camera's pose and intrinsics. It reads
the scene and its capture's `ground_truth.json` beyond the export; real scenes are refused. Why, and the
placement: docs/oracle.md.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pivot_testbed import jsonio
from pivot_testbed.bench.methods.builtin.training_views import read_model
from pivot_testbed.bench.methods.options import settings_from_options
from pivot_testbed.bench.methods.protocol import EvalCamera, write_render
from pivot_testbed.export.layout import IMAGES, MANIFEST
from pivot_testbed.export.manifest import ExportManifest, read_manifest
from pivot_testbed.export.split import FrameSplit
from pivot_testbed.fsutil import atomic_write_text, file_sha256
from pivot_testbed.geometry.alignment import Similarity
from pivot_testbed.geometry.camera_alignment import align_centres
from pivot_testbed.geometry.geodesy import reexpress_poses
from pivot_testbed.scene.io import load_scene, scene_file
from pivot_testbed.scene.model import GeodeticOrigin, Scene
from pivot_testbed.synth.ground_truth import GROUND_TRUTH_NAME, GroundTruth, read_ground_truth
from pivot_testbed.synth.render import RenderOptions, render
from pivot_testbed.synth.truth_in_scene import true_poses_in_scene
from pivot_testbed.synth.world import make_world

PLACEMENT_FILE = "oracle.json"
IMPLEMENTATION_VERSION = 2
"""Bump when a change alters results, so earlier runs are not mistaken for current ones."""


@dataclass(frozen=True)
class Placement:
    """Where the condition's training cameras put the true world: export -> scene ENU -> ground-truth ENU."""

    scene_from_export: Similarity
    scene_origin: GeodeticOrigin
    truth_origin: GeodeticOrigin
    """The scene's ENU world and the ground truth's are tangent at different points (re-expressed exactly)."""
    world_seed: int
    world_size_m: float
    render: RenderOptions

    def truth_from_cam(self, export_from_cam: NDArray[np.float64]) -> NDArray[np.float64]:
        """A camera pose of the export, in the ground truth's world (where `make_world` builds the scene)."""
        scene_from_cam = self.scene_from_export.apply_poses(export_from_cam)
        return reexpress_poses(scene_from_cam, self.scene_origin, self.truth_origin)[0]

    def document(self) -> dict[str, Any]:
        return {
            "scene_from_export": {
                "scale": self.scene_from_export.scale,
                "rotation": self.scene_from_export.rotation.tolist(),
                "translation": self.scene_from_export.translation.tolist(),
            },
            "scene_origin": self.scene_origin.model_dump(mode="json"),
            "truth_origin": self.truth_origin.model_dump(mode="json"),
            "world": {"seed": self.world_seed, "size_m": self.world_size_m},
            "render": {"supersampling": self.render.supersampling, "exposure_gain": self.render.exposure_gain},
        }

    @classmethod
    def from_document(cls, document: dict[str, Any]) -> Placement:
        similarity = document["scene_from_export"]
        return cls(
            Similarity(
                rotation=np.asarray(similarity["rotation"], dtype=np.float64),
                translation=np.asarray(similarity["translation"], dtype=np.float64),
                scale=float(similarity["scale"]),
            ),
            GeodeticOrigin.model_validate(document["scene_origin"]),
            GeodeticOrigin.model_validate(document["truth_origin"]),
            int(document["world"]["seed"]),
            float(document["world"]["size_m"]),
            RenderOptions(**document["render"]),
        )


def _manifest(export_dir: Path) -> ExportManifest:
    path = export_dir / MANIFEST
    if not path.is_file():
        raise FileNotFoundError(f"{path}: export manifest not found")
    return read_manifest(export_dir)


def _exported_scene(export_dir: Path, manifest: ExportManifest) -> Scene:
    """The scene the export was made from, refused when its scene.json changed since."""
    file = scene_file(Path(manifest.scene.path))
    if not file.is_file():
        raise FileNotFoundError(f"{file}: the scene {export_dir / MANIFEST} names is not there")
    digest = file_sha256(file)
    if digest != manifest.scene.scene_json_sha256:
        raise ValueError(f"{file}: changed since {export_dir} was exported from it (SHA-256 differs); export again")
    return load_scene(file)


def _ground_truth_path(scene: Scene, given: str | None) -> Path:
    if given is not None:
        path = Path(given)
    else:
        raw = scene.provenance.get("raw")
        if not isinstance(raw, str):
            raise ValueError(
                f"scene {scene.name!r}: its provenance names no capture folder, so the oracle cannot find a "
                "ground truth; pass oracle.ground_truth=PATH"
            )
        path = Path(raw)
    path = path / GROUND_TRUTH_NAME if path.is_dir() or path.suffix != ".json" else path
    if not path.is_file():
        raise ValueError(
            f"{path}: no ground truth; the oracle needs a synthetic scene (pivot synth), not a real capture "
            "(pass oracle.ground_truth=PATH if the capture folder moved)"
        )
    return path


def _training_frame_ids(export_dir: Path, manifest: ExportManifest) -> dict[str, str]:
    """Exported image file name (under `images/`) -> frame id, for the training frames."""
    prefix = f"{IMAGES}/"
    ids = {}
    for record in manifest.frames:
        image = record.image
        if record.split is FrameSplit.TRAIN and image is not None and image.startswith(prefix):
            ids[image[len(prefix) :]] = record.id
    if not ids:
        raise ValueError(f"{export_dir / MANIFEST}: no training frames with images")
    return ids


def _place(
    export_dir: Path, manifest: ExportManifest, scene: Scene, truth: GroundTruth
) -> tuple[Placement, NDArray[np.float64]]:
    """The placement, and each training camera's distance (m) from its true centre once placed."""
    ids = _training_frame_ids(export_dir, manifest)
    model = read_model(export_dir)
    true_world_from_cam = true_poses_in_scene(scene, truth)
    export_centres, true_centres = [], []
    for image in model.images.values():
        if image.name not in ids:
            raise ValueError(f"{export_dir / MANIFEST}: training image {image.name} of the COLMAP model is not listed")
        export_centres.append(image.projection_center())
        true_centres.append(true_world_from_cam[ids[image.name]][:3, 3])
    source, target = np.asarray(export_centres), np.asarray(true_centres)
    similarity = align_centres(source, target)
    residual_m = np.linalg.norm(similarity.apply_points(source) - target, axis=1)
    render_settings, world = truth.document.generator.render, truth.document.world
    options = RenderOptions(
        supersampling=render_settings.supersampling, exposure_gain=render_settings.exposure_gain
    )  # no sensor noise: a reconstruction averages it away
    placement = Placement(similarity, scene.origin, truth.origin, world.seed, world.size_m, options)
    return placement, residual_m


@dataclass(frozen=True)
class OracleOptions:
    """The oracle's one option (it changes where the truth is read from, not the results)."""

    ground_truth: str | None = None
    """The capture's `ground_truth.json` or its folder; None: the capture the scene's provenance names."""

    def __post_init__(self) -> None:
        if self.ground_truth is not None and not isinstance(self.ground_truth, str):
            raise ValueError(f"oracle option 'ground_truth': expected a path, got {self.ground_truth!r}")


class OracleMethod:
    """The true world rendered through the condition's cameras (see the module docstring)."""

    name = "oracle"

    def __init__(self, ground_truth: str | None = None) -> None:
        self.ground_truth = ground_truth

    @classmethod
    def from_options(cls, **options: Any) -> OracleMethod:
        """`ground_truth`: the capture's `ground_truth.json` or its folder (default: the scene's capture)."""
        return cls(settings_from_options(OracleOptions, options, "oracle").ground_truth)

    def settings(self) -> dict[str, Any]:
        return {"implementation_version": IMPLEMENTATION_VERSION, "sensor_noise": False}

    def train(self, export_dir: Path, work_dir: Path, seed: int) -> None:
        """Place the true world where the export's training cameras put it (`oracle.json` in `work_dir`)."""
        export_dir, work_dir = Path(export_dir), Path(work_dir)
        start = time.perf_counter()
        manifest = _manifest(export_dir)
        scene = _exported_scene(export_dir, manifest)
        truth_path = _ground_truth_path(scene, self.ground_truth)
        placement, residual_m = _place(export_dir, manifest, scene, read_ground_truth(truth_path))
        document = {
            "seed": seed,
            "ground_truth": str(truth_path),
            **placement.document(),
            "training_frames": len(residual_m),
            "placement_rmse_m": float(np.sqrt(np.mean(residual_m**2))),
            "train_s": time.perf_counter() - start,
            "settings": self.settings(),
        }
        work_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(work_dir / PLACEMENT_FILE, jsonio.dumps(document, PLACEMENT_FILE, indent=1) + "\n")

    def render(self, export_dir: Path, work_dir: Path, cameras: Sequence[EvalCamera], out_dir: Path) -> None:
        """Write `out_dir/<camera.id>.png` for every camera: the true world at the camera's pose and intrinsics."""
        path = Path(work_dir) / PLACEMENT_FILE
        if not path.is_file():
            raise FileNotFoundError(f"{path}: not found; train the oracle first")
        placement = Placement.from_document(jsonio.read_json(path))
        world = make_world(placement.world_seed, placement.world_size_m)
        for camera in cameras:
            pose = placement.truth_from_cam(camera.world_from_cam)
            write_render(out_dir, camera.id, render(world, pose, camera.intrinsics, placement.render))
