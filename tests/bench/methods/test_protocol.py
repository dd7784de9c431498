"""`read_eval_cameras`: the real export's file parses; every malformed one is refused naming file, camera, field."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pivot_testbed.bench.methods import EvalCamerasError, read_eval_cameras
from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource


def test_reads_the_cameras_of_a_real_export(example_export: Path) -> None:
    document = json.loads((example_export / "eval_cameras.json").read_text())
    cameras = read_eval_cameras(example_export)
    assert [c.id for c in cameras] == [c["id"] for c in document["cameras"]]
    assert {c.role for c in cameras} == {"seen", "unseen"}
    first, record = cameras[0], document["cameras"][0]
    assert first.trajectory == record["trajectory"] and first.image == record["image"]
    assert (example_export / first.image).is_file()
    assert first.intrinsics.model is CameraModel.OPENCV and first.intrinsics.source is IntrinsicsSource.OPTIMIZED
    assert (first.intrinsics.width, first.intrinsics.height) == (record["intrinsics"]["width"], 180)
    np.testing.assert_array_equal(first.world_from_cam, np.asarray(record["world_from_cam"]))


def _write(folder: Path, document: Any) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "eval_cameras.json").write_text(document if isinstance(document, str) else json.dumps(document))
    return folder


@pytest.fixture
def valid_document(example_export: Path) -> dict[str, Any]:
    document: dict[str, Any] = json.loads((example_export / "eval_cameras.json").read_text())
    return document


def test_missing_file_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(EvalCamerasError, match=r"eval_cameras\.json: 1 problem:\n  evaluation cameras not found"):
        read_eval_cameras(tmp_path)


def test_invalid_json_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(EvalCamerasError, match=r"eval_cameras\.json: 1 problem:\n  not valid JSON"):
        read_eval_cameras(_write(tmp_path, "{"))


def _broken(document: dict[str, Any], change: Any) -> dict[str, Any]:
    broken = copy.deepcopy(document)
    change(broken["cameras"][1])
    return broken


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda c: c.pop("world_from_cam"), r"\$\.cameras\[1\]\.world_from_cam \(camera '.+'\): Field required"),
        (
            lambda c: c["intrinsics"].pop("params"),
            r"\$\.cameras\[1\]\.intrinsics\.params \(camera '.+'\): Field required",
        ),
        (
            lambda c: c.update(world_from_cam=c["world_from_cam"][:3]),
            r"\$\.cameras\[1\]\.world_from_cam .*: expected a 4x4 matrix",
        ),
        (
            lambda c: c.update(world_from_cam=[[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
            r"\$\.cameras\[1\]\.world_from_cam .*: rotation is not orthonormal",
        ),
        (
            lambda c: c["world_from_cam"][3].__setitem__(0, 0.5),
            r"\$\.cameras\[1\]\.world_from_cam .*: last row must be \[0, 0, 0, 1\]",
        ),
        (
            lambda c: c["world_from_cam"][0].__setitem__(3, "x"),
            r"\$\.cameras\[1\]\.world_from_cam\[0\]\[3\] .*: Input should be a valid number",
        ),
        (lambda c: c["intrinsics"].update(model="BROWN"), r"\$\.cameras\[1\]\.intrinsics\.model .*\(got 'BROWN'\)"),
        (lambda c: c["intrinsics"]["params"].pop(), r"\$\.cameras\[1\]\.intrinsics .*: OPENCV takes 8 params"),
        (
            lambda c: c.update(role="train"),
            r"\$\.cameras\[1\]\.role .*: Input should be 'seen' or 'unseen' \(got 'train'\)",
        ),
        (lambda c: c.update(id="../escape/1"), r"\$\.cameras\[1\]\.id .*: expected '<trajectory>/<index>'"),
        (lambda c: c.update(trajectory="other"), r"\$\.cameras\[1\]\.trajectory .*: 'other' does not match the id"),
        (
            lambda c: c.update(image="/etc/passwd"),
            r"\$\.cameras\[1\]\.image .*: must be a path inside the export folder",
        ),
    ],
)
def test_a_broken_camera_is_refused_with_its_field(
    tmp_path: Path, valid_document: dict[str, Any], change: Any, message: str
) -> None:
    with pytest.raises(EvalCamerasError, match=message) as raised:
        read_eval_cameras(_write(tmp_path, _broken(valid_document, change)))
    assert "eval_cameras.json" in str(raised.value)


def test_a_repeated_id_is_refused(tmp_path: Path, valid_document: dict[str, Any]) -> None:
    valid_document["cameras"].append(copy.deepcopy(valid_document["cameras"][0]))
    with pytest.raises(EvalCamerasError, match="appears twice"):
        read_eval_cameras(_write(tmp_path, valid_document))


def test_cameras_must_be_a_list(tmp_path: Path) -> None:
    with pytest.raises(EvalCamerasError, match=r"\$\.cameras: Input should be a valid list"):
        read_eval_cameras(_write(tmp_path, {"schema_version": 1, "cameras": {}}))
    with pytest.raises(EvalCamerasError, match=r"\$\.cameras: Field required"):
        read_eval_cameras(_write(tmp_path, {"schema_version": 1}))
