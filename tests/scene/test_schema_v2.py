"""Schema 2: per-frame SfM models, tilt / heading errors, the registration check; version-1 files still read."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from pivot_testbed.process.stats_stage import run_stats_stage
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import SceneFileError, dump_scene, load_scene
from pivot_testbed.scene.model import SCHEMA_VERSION, Scene


@pytest.fixture(scope="module")
def scene() -> Scene:
    return run_stats_stage(example_scene(frames_per_trajectory=6))


def _as_version_1(scene: Scene) -> dict[str, Any]:
    """What schema 1 wrote for this scene: no tilt / heading, no models, no registration check."""
    document = json.loads(dump_scene(scene))
    document["schema_version"] = 1
    del document["stats"]["registration_health"]
    for trajectory in document["trajectories"]:
        for frame in trajectory["frames"]:
            if "errors" in frame:
                del frame["errors"]["tilt_deg"]
                frame["errors"].pop("heading_deg", None)
    return document


def test_version_1_file_is_read_with_tilt_and_heading_computed_from_its_poses(tmp_path: Path, scene: Scene) -> None:
    (tmp_path / "scene.json").write_text(json.dumps(_as_version_1(scene)))
    loaded = load_scene(tmp_path)
    assert loaded.schema_version == SCHEMA_VERSION == 2
    pairs = [(a.errors, b.errors) for a, b in zip(loaded.frames(), scene.frames(), strict=True) if b.errors]
    assert len(pairs) > 10
    for read, written in pairs:
        assert read is not None and written is not None
        assert read.tilt_deg == pytest.approx(written.tilt_deg, abs=1e-9)
        assert read.heading_deg == pytest.approx(written.heading_deg, abs=1e-9)
        assert read.tilt_deg is not None and 0.0 < read.tilt_deg <= read.rotation_deg + 1e-9
    assert loaded.stats is not None and loaded.stats.registration_health is None
    assert all(f.sfm_model is None for f in loaded.frames()) and loaded.sfm_models == {}


def test_frame_model_must_be_a_kept_model_and_only_on_registered_frames(tmp_path: Path, scene: Scene) -> None:
    document = json.loads(dump_scene(scene))
    document["sfm_models"] = {"0": "sfm/models/0"}
    frames = document["trajectories"][1]["frames"]
    registered = next(i for i, f in enumerate(frames) if f["registered"])
    unregistered = next(i for i, f in enumerate(frames) if not f["registered"])
    frames[registered]["sfm_model"] = 3
    frames[unregistered]["sfm_model"] = 0
    (tmp_path / "scene.json").write_text(json.dumps(document))
    with pytest.raises(SceneFileError) as caught:
        load_scene(tmp_path)
    text = "\n".join(caught.value.problems)
    assert f"$.trajectories[1].frames[{unregistered}]" in text and "SfM model 0 on a frame marked unregistered" in text
    frames[unregistered].pop("sfm_model")
    (tmp_path / "scene.json").write_text(json.dumps(document))
    with pytest.raises(SceneFileError) as caught:
        load_scene(tmp_path)
    assert caught.value.problems == [
        f"$.trajectories[1].frames[{registered}].sfm_model: model 3 of frame {frames[registered]['id']!r} "
        "is not in sfm_models (it has: [0])"
    ]
    frames[registered]["sfm_model"] = 0
    (tmp_path / "scene.json").write_text(json.dumps(document))
    assert load_scene(tmp_path).trajectories[1].frames[registered].sfm_model == 0


def test_registration_check_names_trajectories_under_the_share(scene: Scene) -> None:
    health = run_stats_stage(scene, min_trajectory_registration=0.9, min_scene_registration=0.95).stats
    assert health is not None and health.registration_health is not None
    check = health.registration_health
    rates = {t.name: len(t.registered_frames()) / len(t.frames) for t in scene.trajectories}
    assert check.trajectories_below == {name: rate for name, rate in rates.items() if rate < 0.9}
    assert check.trajectories_below and not check.ok
    assert any(p.startswith("scene: ") for p in check.problems()) == (check.scene_rate < 0.95)
    relaxed = run_stats_stage(scene, min_trajectory_registration=0.0, min_scene_registration=0.0).stats
    assert relaxed is not None and relaxed.registration_health is not None and relaxed.registration_health.ok


def test_info_names_the_models_each_trajectory_is_placed_in(tmp_path: Path, scene: Scene) -> None:
    from typer.testing import CliRunner

    from pivot_testbed.cli.main import app
    from pivot_testbed.scene.io import save_scene

    split = scene.model_copy(deep=True)
    split.sfm_model = "sfm/models/0"
    split.sfm_models = {0: "sfm/models/0", 3: "sfm/models/3"}
    for trajectory in split.trajectories:
        for frame in trajectory.frames:
            if frame.registered:
                frame.sfm_model = 3 if trajectory.name == "orbit_outward_low" else 0
    save_scene(Scene.model_validate(split.model_dump()), tmp_path)
    result = CliRunner().invoke(app, ["info", str(tmp_path)])
    assert result.exit_code == 0, result.output
    registered = len(split.trajectory("orbit_outward_low").registered_frames())
    assert f"sfm/models/3: {registered} frames of orbit_outward_low" in " ".join(result.output.split())
    summary = json.loads(CliRunner().invoke(app, ["info", str(tmp_path), "--json"]).stdout)
    by_name = {t["name"]: t for t in summary["trajectories"]}
    assert by_name["orbit_outward_low"]["sfm_models"] == [3] and summary["sfm_models"] == {
        "0": "sfm/models/0",
        "3": "sfm/models/3",
    }
    medians = by_name["orbit_outward_low"]["error_medians"]
    assert medians["frames"] == registered and medians["tilt_deg"] is not None and medians["tilt_deg"] > 0
