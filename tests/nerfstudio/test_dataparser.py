"""nerfstudio's own dataparser machinery, with the `pivot-data` plugin, builds the export's cameras.

`python -m pivot_nerfstudio.describe` runs in the nerfstudio environment, finds the dataparser through
nerfstudio's plugin discovery (the entry point `ns-train` uses), and reports the `Cameras` it builds for
each split, and those the renderer builds from `eval_cameras.json`. They must be the export's: poses as
written (no re-orienting, re-centring or re-scaling), per-frame camera types, intrinsics (divided by the
downscale factor), distortion, and the export's split lists.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pivot_testbed.bench.methods.nerfstudio import subprocess_environment
from pivot_testbed.bench.methods.protocol import read_eval_cameras
from pivot_testbed.export import ExportCondition, ExportFormat, ExportOptions, export_scene
from pivot_testbed.export.nerfstudio import nerfstudio_camera
from pivot_testbed.geometry.frames import opengl_from_opencv_pose
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.points import read_points_ply
from tests.export.scenes import write_scene
from tests.nerfstudio.conftest import DOWNSCALE, SHRINK, small_scene

NERFSTUDIO_TYPE = {"PINHOLE": "PERSPECTIVE", "OPENCV": "PERSPECTIVE", "OPENCV_FISHEYE": "FISHEYE"}
DISTORTION = ("k1", "k2", "k3", "k4", "p1", "p2")


def _describe(ns_env: Path, export: Path, out: Path, *options: str) -> dict[str, Any]:
    command = [str(ns_env / "bin/python"), "-m", "pivot_nerfstudio.describe", str(export), "--out", str(out), *options]
    done = subprocess.run(command, capture_output=True, text=True, env=subprocess_environment(), check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    document: dict[str, Any] = json.loads(out.read_text())
    return document


@pytest.fixture(scope="module")
def described(ns_env: Path, tiny_export: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("describe") / "cameras.json"
    return _describe(ns_env, tiny_export, out, "--downscale-factor", str(DOWNSCALE))


def _expected(frames: list[dict[str, Any]], factor: int) -> dict[str, Any]:
    """What the dataparser must build for these transforms.json frames, read straight from the file."""
    return {
        "camera_to_worlds": np.array([f["transform_matrix"][:3] for f in frames]),
        "fx": np.array([f["fl_x"] / factor for f in frames]),
        "fy": np.array([f["fl_y"] / factor for f in frames]),
        "cx": np.array([f["cx"] / factor for f in frames]),
        "cy": np.array([f["cy"] / factor for f in frames]),
        "width": [f["w"] // factor for f in frames],
        "height": [f["h"] // factor for f in frames],
        "camera_type": [NERFSTUDIO_TYPE[f["camera_model"]] for f in frames],
        "distortion_params": np.array([[f[k] for k in DISTORTION] for f in frames]),
    }


def _assert_cameras(actual: dict[str, Any], expected: dict[str, Any]) -> None:
    for key in ("camera_to_worlds", "fx", "fy", "cx", "cy", "distortion_params"):
        np.testing.assert_allclose(np.array(actual[key]), expected[key], rtol=1e-6, atol=1e-6, err_msg=key)
    for key in ("width", "height", "camera_type"):
        assert actual[key] == expected[key], key


def test_dataparser_builds_the_exported_cameras(described: dict[str, Any], tiny_export: Path) -> None:
    transforms = json.loads((tiny_export / "transforms.json").read_text())
    assert transforms["camera_model"] == "PER_FRAME"
    by_path = {f["file_path"]: f for f in transforms["frames"]}
    assert {f["camera_model"] for f in by_path.values()} == {"OPENCV", "OPENCV_FISHEYE"}
    for split, key in (("train", "train_filenames"), ("val", "val_filenames"), ("test", "test_filenames")):
        outputs = described["splits"][split]
        frames = [by_path[name] for name in transforms[key]]
        assert outputs["image_filenames"] == [f"images_{DOWNSCALE}/{Path(n).name}" for n in transforms[key]], split
        _assert_cameras(outputs["cameras"], _expected(frames, DOWNSCALE))
        assert set(outputs["cameras"]["camera_type"]) == {"PERSPECTIVE", "FISHEYE"}, split
        np.testing.assert_allclose(outputs["dataparser_transform"], transforms["applied_transform"], atol=1e-6)
        assert outputs["dataparser_scale"] == 1.0
        assert outputs["points"] == len(read_points_ply(tiny_export / transforms["ply_file_path"]).positions_m)
    assert described["splits"]["val"] == described["splits"]["test"]


def test_renderer_builds_the_evaluation_cameras(described: dict[str, Any], tiny_export: Path) -> None:
    """The renderer's cameras (from eval_cameras.json) are the captured cameras, and the dataparser's val
    cameras at full resolution: both readings of the export agree."""
    cameras = read_eval_cameras(tiny_export)
    rendered = described["eval_cameras"]
    assert rendered["ids"] == [c.id for c in cameras]
    records = []
    for camera in cameras:
        ns = nerfstudio_camera(camera.intrinsics)
        records.append(
            {
                "transform_matrix": opengl_from_opencv_pose(camera.world_from_cam).tolist(),
                "camera_model": ns.camera_model,
                **ns.fields(),
            }
        )
    _assert_cameras(rendered["cameras"], _expected(records, 1))
    transforms = json.loads((tiny_export / "transforms.json").read_text())
    by_path = {f["file_path"]: f for f in transforms["frames"]}
    val = {f["pivot_frame_id"]: f for f in (by_path[name] for name in transforms["val_filenames"])}
    _assert_cameras(rendered["cameras"], _expected([val[c.id] for c in cameras], 1))


def test_stock_nerfstudio_dataparser_reads_a_single_model_export(ns_env: Path, tmp_path: Path) -> None:
    """`ns-train ... nerfstudio-data --orientation-method none --center-method none --auto-scale-poses False
    --load-3D-points True` on an export with one camera model reads our poses, train list and points as written."""
    scene = write_scene(tmp_path / "scene", small_scene(example_scene(frames_per_trajectory=6), SHRINK))
    options = ExportOptions(format=ExportFormat.NERFSTUDIO, condition=ExportCondition.parse("OM", "optimized"))
    export = export_scene(scene, tmp_path / "export", options).out
    train = _describe(ns_env, export, tmp_path / "stock.json", "--dataparser", "nerfstudio-data")["splits"]["train"]
    transforms = json.loads((export / "transforms.json").read_text())
    shared = {
        k: v for k, v in transforms.items() if k in {"camera_model", "fl_x", "fl_y", "cx", "cy", "w", "h", *DISTORTION}
    }
    by_path = {f["file_path"]: {**shared, **f} for f in transforms["frames"]}  # file-level fields, frame overrides
    assert train["image_filenames"] == transforms["train_filenames"]
    _assert_cameras(train["cameras"], _expected([by_path[name] for name in transforms["train_filenames"]], 1))
    assert train["dataparser_scale"] == 1.0
    assert train["points"] == len(read_points_ply(export / transforms["ply_file_path"]).positions_m)
