"""The nerfstudio writer: `transforms.json` in nerfstudio's format.

- Poses: `transform_matrix` is camera-to-world with OpenGL camera axes (x right, y up, z back) in the
  export's normalized world (see `normalization`).
- Intrinsics are per frame (`fl_x fl_y cx cy w h` and distortion `k1 k2 k3 k4 p1 p2`, zeros where a model
  has none), in pixels of the full-resolution image; nerfstudio divides them by its `downscale_factor`
  when it reads `images_<n>/`. COLMAP and nerfstudio share the pixel-centre convention (0.5, 0.5).
- `camera_model`: stock nerfstudio takes one per file, and its value only picks the camera type:
  `PINHOLE` / `OPENCV` are perspective (Brown distortion from the per-frame coefficients),
  `OPENCV_FISHEYE` is fisheye. A selection that needs both types is refused unless `MixedModels` says
  otherwise; with `per-frame`, each frame carries its own `camera_model` and the file-level value is
  `PER_FRAME`, which stock nerfstudio rejects loudly instead of misreading fisheye frames; with
  `undistort`, every distorted image the file lists (training and evaluation) is an undistorted PINHOLE
  copy, so the stock parser reads one camera type. Its validation images are then copies for nerfstudio's
  own loop only: the ground truth stays the captured images with their models in `eval_cameras.json`.
- Splits: `train_filenames` are the training frames; `val_filenames` and `test_filenames` both list every
  evaluation frame (seen and unseen).
- Normalization: the poses are already normalized. `applied_transform` holds the whole similarity
  export_from_world (3x4, scale included) and `applied_scale` is 1, so nerfstudio's
  `dataparser_transforms.json` maps the scene's ENU world into its own. The scale is not put in
  `applied_scale` because nerfstudio 1.x multiplies the `ply_file_path` points (which are stored in the
  saved, already scaled frame, like the poses) by `applied_scale` a second time.
- Its dataparser's own orientation, centring and scaling must be off (`NERFSTUDIO_FLAGS`); the file also
  sets `orientation_override: none`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

from pivot_testbed.export.condition import MixedModels
from pivot_testbed.export.layout import ExportedFrame
from pivot_testbed.export.normalization import Normalization
from pivot_testbed.export.split import FrameSplit, SplitPlan
from pivot_testbed.geometry.frames import opengl_from_opencv_pose
from pivot_testbed.scene.enums import CameraModel
from pivot_testbed.scene.model import Intrinsics

SCHEMA_VERSION = 1
NERFSTUDIO_FLAGS = (
    "--pipeline.datamanager.dataparser.orientation-method none",
    "--pipeline.datamanager.dataparser.center-method none",
    "--pipeline.datamanager.dataparser.auto-scale-poses False",
)
"""ns-train flags that switch off the nerfstudio dataparser's own normalization (NerfstudioDataParserConfig's
`orientation_method`, `center_method`, `auto_scale_poses`; keep `scale_factor` at its default 1.0)."""
PER_FRAME_MODEL = "PER_FRAME"
_PINHOLE_MODELS = (CameraModel.SIMPLE_PINHOLE, CameraModel.PINHOLE)


@dataclass(frozen=True)
class NerfstudioCamera:
    """One frame's intrinsics under nerfstudio's names (pixels)."""

    camera_model: str
    fl_x: float
    fl_y: float
    cx: float
    cy: float
    w: int
    h: int
    k1: float = 0.0
    k2: float = 0.0
    k3: float = 0.0
    k4: float = 0.0
    p1: float = 0.0
    p2: float = 0.0

    def fields(self) -> dict[str, Any]:
        """The per-frame keys of transforms.json (everything but `camera_model`)."""
        out = asdict(self)
        del out["camera_model"]
        return out


def nerfstudio_camera(intrinsics: Intrinsics) -> NerfstudioCamera:
    """Map COLMAP intrinsics to nerfstudio's; raise ValueError for distortion nerfstudio cannot express.

    nerfstudio's perspective distortion is k1 r^2 + k2 r^4 + k3 r^6 + k4 r^8 with OpenCV's tangential
    p1, p2; its fisheye distortion is OpenCV's k1..k4. FULL_OPENCV's rational terms (k4, k5, k6) have no
    equivalent.
    """
    d = intrinsics.distortion
    model = intrinsics.model
    distortion: dict[str, float]
    if model in _PINHOLE_MODELS:
        camera_model, distortion = "PINHOLE", {}
    elif model is CameraModel.OPENCV_FISHEYE:
        camera_model, distortion = "OPENCV_FISHEYE", {name: d[name] for name in ("k1", "k2", "k3", "k4")}
    elif model is CameraModel.SIMPLE_RADIAL:
        camera_model, distortion = "OPENCV", {"k1": d["k"]}
    elif model is CameraModel.RADIAL:
        camera_model, distortion = "OPENCV", {"k1": d["k1"], "k2": d["k2"]}
    elif model is CameraModel.FULL_OPENCV and any(d[name] != 0.0 for name in ("k4", "k5", "k6")):
        raise ValueError(
            "FULL_OPENCV with rational coefficients k4, k5, k6 has no nerfstudio equivalent; export --format colmap"
        )
    else:
        camera_model = "OPENCV"
        distortion = {"k1": d["k1"], "k2": d["k2"], "k3": d.get("k3", 0.0), "p1": d["p1"], "p2": d["p2"]}
    return NerfstudioCamera(
        camera_model,
        fl_x=intrinsics.fx,
        fl_y=intrinsics.fy,
        cx=intrinsics.cx,
        cy=intrinsics.cy,
        w=intrinsics.width,
        h=intrinsics.height,
        **distortion,
    )


def _file_model(models: Sequence[CameraModel]) -> str:
    if models and all(m.is_fisheye for m in models):
        return "OPENCV_FISHEYE"
    return "PINHOLE" if all(m in _PINHOLE_MODELS for m in models) else "OPENCV"


@dataclass(frozen=True)
class CameraModelPlan:
    """How transforms.json holds the cameras' models."""

    file_camera_model: str
    per_frame: bool
    """Each frame carries its own `camera_model` (`--mixed-models per-frame`)."""
    undistort: bool
    """Every distorted image transforms.json lists is an undistorted PINHOLE copy (`--mixed-models undistort`)."""
    policy: MixedModels
    models: dict[str, tuple[str, ...]]
    """COLMAP model name -> trajectories using it."""

    @property
    def mixed(self) -> bool:
        return self.per_frame or self.undistort

    def as_dict(self) -> dict[str, Any]:
        return {
            "policy": self.policy.value,
            "mixed": self.mixed,
            "file_camera_model": self.file_camera_model,
            "per_frame_camera_model": self.per_frame,
            "undistorted_to_pinhole": self.undistort,
            "models": {model: list(names) for model, names in self.models.items()},
        }


def plan_camera_models(plan: SplitPlan, policy: MixedModels) -> CameraModelPlan:
    """Decide the file's `camera_model`, applying `policy` where perspective and fisheye cameras mix."""
    used = list(dict.fromkeys(f.frame.trajectory_name for f in plan.exported))
    models: dict[str, tuple[str, ...]] = {}
    for name in used:
        key = plan.intrinsics[name].model.value
        models[key] = (*models.get(key, ()), name)
    fisheye = {name for name in used if plan.intrinsics[name].model.is_fisheye}
    if not fisheye or fisheye == set(used):
        model = _file_model([plan.intrinsics[name].model for name in used])
        return CameraModelPlan(model, per_frame=False, undistort=False, policy=policy, models=models)
    if policy is MixedModels.ERROR:
        described = " and ".join(f"{model} ({', '.join(names)})" for model, names in models.items())
        raise ValueError(
            f"nerfstudio's transforms.json holds one camera_model, but this selection mixes {described}: "
            "choose --mixed-models per-frame (a camera_model on every frame, for the PIVOT dataparser) or "
            "--mixed-models undistort (images undistorted to PINHOLE for the stock parser)"
        )
    if policy is MixedModels.PER_FRAME:
        return CameraModelPlan(PER_FRAME_MODEL, per_frame=True, undistort=False, policy=policy, models=models)
    return CameraModelPlan("PINHOLE", per_frame=False, undistort=True, policy=policy, models=models)


def transforms_document(
    frames: Sequence[ExportedFrame],
    normalization: Normalization,
    camera_models: CameraModelPlan,
    ply_file_path: str | None,
) -> dict[str, Any]:
    """The transforms.json document of the exported frames (training and evaluation)."""
    entries = []
    for frame in frames:
        camera = nerfstudio_camera(frame.image_intrinsics)
        entry: dict[str, Any] = {
            "file_path": frame.image,
            "transform_matrix": opengl_from_opencv_pose(frame.export_from_cam).tolist(),
            **camera.fields(),
        }
        if camera_models.per_frame:
            entry["camera_model"] = camera.camera_model
        entry["pivot_frame_id"] = frame.id
        entries.append(entry)
    evaluation = [f.image for f in frames if f.split.is_eval]
    document: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "camera_model": camera_models.file_camera_model,
        "orientation_override": "none",
        "applied_transform": normalization.export_from_world[:3].tolist(),
        "applied_scale": 1.0,
        "frames": entries,
        "train_filenames": [f.image for f in frames if f.split is FrameSplit.TRAIN],
        "val_filenames": evaluation,
        "test_filenames": list(evaluation),
    }
    if ply_file_path is not None:
        document["ply_file_path"] = ply_file_path
    return document
