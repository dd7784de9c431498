"""The scene model validates what it stores and names the JSON path of every problem."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError

from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource, PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import SceneFileError, dump_scene, load_scene, save_scene, scene_json_schema
from pivot_testbed.scene.model import Intrinsics, Pose, Scene

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def document() -> dict[str, Any]:
    return json.loads(dump_scene(example_scene(frames_per_trajectory=6)))


def problems_of(tmp_path: Path, document: dict[str, Any]) -> list[str]:
    (tmp_path / "scene.json").write_text(json.dumps(document))
    with pytest.raises(SceneFileError) as caught:
        load_scene(tmp_path)
    assert str(tmp_path / "scene.json") in str(caught.value)
    return caught.value.problems


def test_round_trip_is_lossless(tmp_path: Path) -> None:
    scene = example_scene(frames_per_trajectory=6)
    save_scene(scene, tmp_path)
    loaded = load_scene(tmp_path / "scene.json")
    assert loaded == scene
    assert dump_scene(loaded) == (tmp_path / "scene.json").read_text()
    frame = loaded.trajectories[1].frames[3]
    assert not frame.registered and PoseSource.OPTIMIZED not in frame.poses


def test_schema_version_is_required(tmp_path: Path, document: dict[str, Any]) -> None:
    doc = copy.deepcopy(document)
    doc["schema_version"] = 7
    assert problems_of(tmp_path, doc) == ["$.schema_version: expected 2 (or an older 1), got 7"]


def test_rotation_that_is_not_orthonormal(tmp_path: Path, document: dict[str, Any]) -> None:
    doc = copy.deepcopy(document)
    doc["trajectories"][0]["frames"][2]["poses"]["measured"]["world_from_cam"][0][0] = 1.5
    (problem,) = problems_of(tmp_path, doc)
    assert problem.startswith(
        "$.trajectories[0].frames[2].poses.measured.world_from_cam (trajectory 'orbit_inward_low', "
        "frame 'orbit_inward_low/0002'): rotation is not orthonormal"
    )


def test_reflection_is_rejected() -> None:
    with pytest.raises(ValidationError, match="reflection"):
        Pose.from_matrix(np.diag([1.0, 1.0, -1.0, 1.0]))


def test_path_leaving_the_scene_folder(tmp_path: Path, document: dict[str, Any]) -> None:
    doc = copy.deepcopy(document)
    doc["trajectories"][0]["frames"][0]["image"] = "../elsewhere/0000.jpg"
    doc["trajectories"][0]["frames"][1]["image"] = "/abs/0001.jpg"
    found = problems_of(tmp_path, doc)
    assert any("frames[0].image" in p and "leaves the scene folder" in p for p in found)
    assert any("frames[1].image" in p and "must be relative" in p for p in found)


def test_frame_id_used_twice(tmp_path: Path, document: dict[str, Any]) -> None:
    doc = copy.deepcopy(document)
    doc["trajectories"][0]["frames"][1]["id"] = doc["trajectories"][0]["frames"][0]["id"]
    (problem,) = problems_of(tmp_path, doc)
    assert "$.trajectories[0].frames[1].id: frame id 'orbit_inward_low/0000' used twice" in problem
    assert "first at $.trajectories[0].frames[0].id" in problem


def test_optimized_pose_on_unregistered_frame(tmp_path: Path, document: dict[str, Any]) -> None:
    doc = copy.deepcopy(document)
    doc["trajectories"][0]["frames"][4]["registered"] = False
    (problem,) = problems_of(tmp_path, doc)
    assert "frames[4]" in problem and "optimized pose on a frame marked unregistered" in problem


def test_unknown_enumerated_value_names_trajectory_and_field(tmp_path: Path, document: dict[str, Any]) -> None:
    doc = copy.deepcopy(document)
    doc["trajectories"][2]["metadata"]["motion_type"] = "spiral"
    (problem,) = problems_of(tmp_path, doc)
    where = "$.trajectories[2].metadata.motion_type (trajectory 'orbit_outward_low')"
    assert problem.startswith(f"{where}: Input should be")
    assert "'orbit'" in problem and "(got 'spiral')" in problem


def test_frame_of_another_trajectory(tmp_path: Path, document: dict[str, Any]) -> None:
    doc = copy.deepcopy(document)
    doc["trajectories"][0]["frames"][0]["id"] = "elsewhere/0000"
    (problem,) = problems_of(tmp_path, doc)
    assert "does not start with 'orbit_inward_low/'" in problem


def test_unknown_key_is_an_error(tmp_path: Path, document: dict[str, Any]) -> None:
    doc = copy.deepcopy(document)
    doc["trajectories"][0]["colour"] = "red"
    (problem,) = problems_of(tmp_path, doc)
    assert problem.startswith("$.trajectories[0].colour (trajectory 'orbit_inward_low'): Extra inputs")


def test_every_problem_is_reported(tmp_path: Path, document: dict[str, Any]) -> None:
    doc = copy.deepcopy(document)
    doc["origin"]["latitude_deg"] = 123.0
    doc["trajectories"][0]["frames"][0]["image"] = "../x.jpg"
    doc["trajectories"][1]["intrinsics"]["calibrated"]["params"] = [1.0, 2.0]
    assert len(problems_of(tmp_path, doc)) == 3


def test_invalid_json_and_missing_file(tmp_path: Path) -> None:
    (tmp_path / "scene.json").write_text("{ not json")
    with pytest.raises(SceneFileError, match=r"not valid JSON.*line 1"):
        load_scene(tmp_path)
    with pytest.raises(SceneFileError, match="file not found"):
        load_scene(tmp_path / "missing")


def test_failed_save_keeps_the_previous_file(tmp_path: Path) -> None:
    scene = example_scene(frames_per_trajectory=4)
    save_scene(scene, tmp_path)
    before = (tmp_path / "scene.json").read_bytes()
    broken = scene.model_copy(deep=True)
    broken.trajectories[0].frames[0].registered = False  # no validation on assignment: caught at save
    with pytest.raises(ValidationError):
        save_scene(broken, tmp_path)
    assert (tmp_path / "scene.json").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.json"]


def test_intrinsics_accessors() -> None:
    intrinsics = Intrinsics(
        model=CameraModel.OPENCV_FISHEYE,
        width=400,
        height=300,
        params=[200.0, 201.0, 200.5, 150.5, 0.1, -0.01, 0.001, 0.0],
        source=IntrinsicsSource.CALIBRATED,
    )
    assert (intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy) == (200.0, 201.0, 200.5, 150.5)
    assert intrinsics.distortion == {"k1": 0.1, "k2": -0.01, "k3": 0.001, "k4": 0.0}
    assert intrinsics.field_of_view_deg()[0] == pytest.approx(90.0)
    with pytest.raises(ValidationError, match="OPENCV takes 8 params"):
        Intrinsics(model=CameraModel.OPENCV, width=4, height=4, params=[1.0] * 4, source=IntrinsicsSource.TRUE)


def test_published_schema_is_current() -> None:
    published = json.loads((REPO / "schemas" / "scene.schema.json").read_text())
    assert published == scene_json_schema(), "regenerate with: pivot schema > schemas/scene.schema.json"


def test_scene_lookup_errors_name_what_exists() -> None:
    scene: Scene = example_scene(frames_per_trajectory=4)
    with pytest.raises(KeyError, match=r"no trajectory 'nope'.*orbit_inward_low"):
        scene.trajectory("nope")
