"""No NaN or infinity in any JSON the package writes; camera centres beyond the sanity bound are refused."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import pytest

from pivot_testbed import jsonio
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import SCENE_FILE, save_scene
from pivot_testbed.scene.model import MAX_POSITION_M, ErrorSummary, Pose, Scene, SceneStats, TrajectoryStats
from tests.hostile.conftest import EXPORT_ARGS, assert_user_error, pivot, snapshot


def _strict(text: str) -> Any:
    """Parse as strict JSON: `NaN`, `Infinity` and `-Infinity` are errors."""

    def refuse(word: str) -> None:
        raise ValueError(f"not JSON: {word}")

    return json.loads(text, parse_constant=refuse)


NON_FINITE_DOCUMENTS = {
    "nan-top": (float("nan"), "$ (nan)"),
    "inf-in-list": ([1.0, math.inf], "$[1] (inf)"),
    "minus-inf-in-object": ({"a": {"b": -math.inf}}, "$.a.b (-inf)"),
    "nan-deep": ({"rows": [[0.0, 1.0], [2.0, math.nan]]}, "$.rows[1][1] (nan)"),
    "nan-in-tuple": ({"centre_m": (0.0, math.nan, 0.0)}, "$.centre_m[1] (nan)"),
}


@pytest.mark.parametrize("case", list(NON_FINITE_DOCUMENTS), ids=list(NON_FINITE_DOCUMENTS))
def test_json_writer_refuses_non_finite_numbers_naming_the_path(case: str) -> None:
    document, where = NON_FINITE_DOCUMENTS[case]
    with pytest.raises(ValueError, match=r"out.json: not written: " + re.escape(where)):
        jsonio.dumps(document, "out.json")


def _scene_with_centre(folder: Path, centre: tuple[float, float, float]) -> Path:
    """The example scene (no images needed) with the first frame's measured camera centre at `centre`."""
    document = example_scene(frames_per_trajectory=4).model_dump(mode="json")
    pose = document["trajectories"][0]["frames"][1]["poses"]["measured"]["world_from_cam"]
    for row, value in zip(pose[:3], centre, strict=True):
        row[3] = value
    folder.mkdir(parents=True, exist_ok=True)
    (folder / SCENE_FILE).write_text(json.dumps(document))
    return folder


FAR_CENTRES = {
    "1e308-east": (1e308, 0.0, 0.0),
    "minus-1e308-up": (0.0, 0.0, -1e308),
    "just-beyond-the-bound": (MAX_POSITION_M * 1.0001, 0.0, 0.0),
    "beyond-by-its-norm": (6e6, 6e6, 6e6),
    "1e20-north": (0.0, 1e20, 0.0),
}


@pytest.mark.parametrize("case", list(FAR_CENTRES), ids=list(FAR_CENTRES))
def test_a_camera_centre_beyond_the_bound_is_a_validation_error_naming_the_frame(case: str, tmp_path: Path) -> None:
    folder = _scene_with_centre(tmp_path / "scene", FAR_CENTRES[case])
    where = "$.trajectories[0].frames[1].poses.measured.world_from_cam"
    commands: list[list[str | Path]] = [
        ["distance", folder, "--json", "--source", "measured"],
        ["info", folder, "--json"],
    ]
    for args in commands:
        outcome = pivot(*args)
        assert_user_error(outcome, str(folder / SCENE_FILE), where, "orbit_inward_low/0001", "from the world's origin")
        assert "Infinity" not in outcome.output and "NaN" not in outcome.output


def test_a_camera_centre_inside_the_bound_is_fine(tmp_path: Path) -> None:
    folder = _scene_with_centre(tmp_path / "scene", (MAX_POSITION_M * 0.99, 0.0, 0.0))
    outcome = pivot("distance", folder, "--json", "--source", "measured")
    assert outcome.exit_code == 0, outcome.output
    document = _strict(outcome.output)
    assert all(math.isfinite(v) for row in document["matrices"]["t"] for v in row)


def test_the_pose_model_itself_refuses_a_far_centre() -> None:
    matrix = [[1.0, 0.0, 0.0, 1e308], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    with pytest.raises(ValueError, match="from the world's origin"):
        Pose(world_from_cam=matrix)


def _with_trajectory_stats(scene: Scene, stats: TrajectoryStats) -> Scene:
    first = scene.trajectories[0].model_copy(update={"stats": stats})
    return scene.model_copy(update={"trajectories": [first, *scene.trajectories[1:]]})


def _summary(value: float) -> ErrorSummary:
    return ErrorSummary(count=3, mean=value, median=0.1, rmse=0.2)


NON_FINITE_SCENES = {
    "nan-error-mean": (
        lambda s: _with_trajectory_stats(
            s, TrajectoryStats(frames=4, registered=4, registration_rate=1.0, translation_error_m=_summary(math.nan))
        ),
        "$.trajectories[0].stats.translation_error_m.mean (nan)",
    ),
    "inf-field-of-view": (
        lambda s: _with_trajectory_stats(
            s, TrajectoryStats(frames=4, registered=4, registration_rate=1.0, field_of_view_deg=(math.inf, 40.0))
        ),
        "$.trajectories[0].stats.field_of_view_deg[0] (inf)",
    ),
    "nan-in-provenance": (
        lambda s: s.model_copy(update={"provenance": {"process": {"threshold": math.nan}}}),
        "$.provenance.process.threshold (nan)",
    ),
    "nan-reprojection-error": (
        lambda s: s.model_copy(
            update={
                "stats": SceneStats(frames=4, registered=4, registration_rate=1.0, mean_reprojection_error_px=math.nan)
            }
        ),
        "$.stats.mean_reprojection_error_px (nan)",
    ),
}


@pytest.mark.parametrize("case", list(NON_FINITE_SCENES), ids=list(NON_FINITE_SCENES))
def test_a_scene_with_a_non_finite_number_is_not_written(case: str, tmp_path: Path) -> None:
    make, where = NON_FINITE_SCENES[case]
    scene = example_scene(frames_per_trajectory=4)
    save_scene(scene, tmp_path)
    before = snapshot(tmp_path)
    broken = make(scene)
    with pytest.raises(ValueError, match=re.escape(f"{tmp_path / SCENE_FILE}: not written: {where}")):
        save_scene(broken, tmp_path)
    assert snapshot(tmp_path) == before


def test_an_export_with_a_non_finite_normalization_writes_nothing(pristine_scene: Path, tmp_path: Path) -> None:
    first = tmp_path / "first"
    assert pivot("export", pristine_scene, first, *EXPORT_ARGS).exit_code == 0
    manifest = json.loads((first / "manifest.json").read_text())
    manifest["normalization"]["scale"] = 1e400  # json writes inf as Infinity: the file other tools would hand over
    (tmp_path / "given.json").write_text(json.dumps(manifest))
    before = snapshot(tmp_path)
    outcome = pivot(
        "export", pristine_scene, tmp_path / "second", *EXPORT_ARGS, "--normalization", tmp_path / "given.json"
    )
    assert_user_error(outcome, "scale")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("command", ["info", "distance", "schema"])
def test_machine_output_is_strict_json(command: str, pristine_scene: Path) -> None:
    args = ["schema"] if command == "schema" else [command, pristine_scene, "--json"]
    outcome = pivot(*args)
    assert outcome.exit_code == 0, outcome.output
    assert isinstance(_strict(outcome.output), dict)
