"""What every export holds (manifest, evaluation cameras, same ground-truth pixels) and how it is written."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from pivot_testbed import __version__
from pivot_testbed.export import (
    ExportCondition,
    ExportFormat,
    ExportOptions,
    ExportResult,
    Holdout,
    Normalization,
    Roles,
    compute_normalization,
    export_scene,
)
from pivot_testbed.geometry.frames import opengl_from_opencv_pose
from pivot_testbed.scene.io import load_scene, save_scene
from tests.export.roundtrip import expected_poses, read_json, undo_similarity


def _export(
    scene_dir: Path,
    out: Path,
    poses: str = "OM",
    intrinsics: str = "optimized",
    eval_poses: str | None = None,
    normalization: Normalization | None = None,
    overwrite: bool = False,
) -> ExportResult:
    options = ExportOptions(
        format=ExportFormat.NERFSTUDIO,
        condition=ExportCondition.parse(poses, intrinsics, eval_poses=eval_poses),
        roles=Roles(holdout=Holdout(fraction=0.25), seed=11),
    )
    return export_scene(scene_dir, out, options, normalization=normalization, overwrite=overwrite)


def test_manifest_is_complete(tmp_path: Path, scene_dir: Path) -> None:
    result = _export(scene_dir, tmp_path / "out", eval_poses="OO")
    manifest = read_json(tmp_path / "out" / "manifest.json")
    assert manifest == result.manifest
    assert manifest["schema_version"] == 1 and manifest["package"]["version"] == __version__
    assert manifest["scene"]["name"] == "example"
    assert manifest["scene"]["scene_json_sha256"] == hashlib.sha256((scene_dir / "scene.json").read_bytes()).hexdigest()
    assert manifest["condition"]["train_poses"] == {"code": "OM", "translation": "optimized", "rotation": "measured"}
    assert manifest["condition"]["eval_poses"]["code"] == "OO" and manifest["condition"]["intrinsics"] == "optimized"
    assert manifest["condition"]["unregistered"] == "drop"
    assert manifest["roles"]["train"] == ["orbit_inward_low", "orbit_inward_mid", "traversal_forward_low"]
    assert manifest["roles"]["train_chosen_by"].startswith("default")
    assert manifest["split"] == {
        "holdout": {"mode": "fraction", "fraction": 0.25},
        "seed": 11,
        "max_frames": None,
        "max_unseen_frames": None,
        "drawn_over": "the frames usable under the condition (after max_frames)",
    }
    counts = manifest["counts"]
    assert counts["orbit_inward_mid"] == {
        "role": "train",
        "frames": 8,
        "train": 5,
        "seen": 2,
        "unseen": 0,
        "dropped": 1,
        "skipped": 0,
        "fallback": 0,
    }
    assert counts["orbit_outward_low"]["unseen"] == 6 and counts["orbit_outward_low"]["dropped"] == 2
    assert manifest["totals"]["frames"] == 32 and manifest["totals"]["train"] == 17
    assert len(manifest["frames"]) == 32
    record = next(r for r in manifest["frames"] if r["id"] == "orbit_inward_mid/0003")
    assert record["split"] == "dropped" and record["image"] is None and record["pose_sources"] is None
    seen = next(r for r in manifest["frames"] if r["split"] == "seen")
    assert seen["pose_condition"] == "OO" and seen["pose_sources"] == {
        "translation": "optimized",
        "rotation": "optimized",
    }
    assert seen["source_image"].startswith("images/") and seen["image"] == seen["captured_image"]
    assert (
        manifest["normalization"]["origin"] == "computed" and manifest["normalization"]["reference_condition"] == "OO"
    )
    assert manifest["nerfstudio"]["dataparser_flags"][0] == "--pipeline.datamanager.dataparser.orientation-method none"
    assert "pixel-to-pixel" in manifest["comparison"]
    assert manifest["files"]["transforms"] == "transforms.json"
    assert manifest["points"] == {"source": "sfm/points.ply", "count": 64, "file": "sparse_pc.ply"}


def test_eval_cameras_list_every_evaluation_frame(tmp_path: Path, scene_dir: Path) -> None:
    out = tmp_path / "out"
    _export(scene_dir, out, eval_poses="OO")
    document, manifest = read_json(out / "eval_cameras.json"), read_json(out / "manifest.json")
    assert document["schema_version"] == 1 and "pixel-to-pixel" in document["comparison"]
    evaluation = [r for r in manifest["frames"] if r["split"] in ("seen", "unseen")]
    assert [c["id"] for c in document["cameras"]] == [r["id"] for r in evaluation]
    expected = expected_poses(load_scene(scene_dir), manifest)
    similarity = manifest["normalization"]["export_from_world"][:3]
    for camera in document["cameras"]:
        world_from_cam = np.asarray(camera["world_from_cam"])
        np.testing.assert_allclose(undo_similarity(similarity, world_from_cam), expected[camera["id"]], atol=1e-9)
        np.testing.assert_allclose(camera["transform_matrix"], opengl_from_opencv_pose(world_from_cam))
        assert camera["role"] in ("seen", "unseen") and camera["trajectory"] == camera["id"].split("/")[0]
        assert camera["intrinsics"]["model"] == "OPENCV" and len(camera["intrinsics"]["params"]) == 8
        assert (camera["intrinsics"]["width"], camera["intrinsics"]["height"]) == (320, 180)
        assert camera["pose_sources"] == {"translation": "optimized", "rotation": "optimized"}


def test_ground_truth_is_the_same_pixels_in_every_condition(tmp_path: Path, scene_dir: Path) -> None:
    pixels: dict[str, dict[str, bytes]] = {}
    for intrinsics in ("optimized", "calibrated", "true"):
        out = tmp_path / intrinsics
        _export(scene_dir, out, "MM", intrinsics)
        cameras = read_json(out / "eval_cameras.json")["cameras"]
        pixels[intrinsics] = {c["id"]: (out / c["image"]).read_bytes() for c in cameras}
    assert pixels["optimized"] == pixels["calibrated"] == pixels["true"]
    manifest = read_json(tmp_path / "true" / "manifest.json")
    for record in manifest["frames"]:
        if record["id"] in pixels["true"]:
            assert pixels["true"][record["id"]] == (scene_dir / record["source_image"]).read_bytes()


def test_normalization_is_shared_by_conditions_and_reused_when_given(tmp_path: Path, scene_dir: Path) -> None:
    first = _export(scene_dir, tmp_path / "mm", "MM", "calibrated")
    second = _export(scene_dir, tmp_path / "oo", "OO", "optimized")
    assert first.normalization == second.normalization
    assert first.normalization == compute_normalization(load_scene(scene_dir), first.plan.roles.train)
    given = _export(scene_dir, tmp_path / "given", "OM", normalization=first.normalization)
    assert given.normalization_origin == "given" and given.normalization == first.normalization
    assert read_json(tmp_path / "given" / "manifest.json")["normalization"]["origin"] == "given"


def test_split_and_seed_are_reproducible(tmp_path: Path, scene_dir: Path) -> None:
    a = _export(scene_dir, tmp_path / "a")
    b = _export(scene_dir, tmp_path / "b")
    assert a.manifest["frames"] == b.manifest["frames"] and a.manifest["counts"] == b.manifest["counts"]
    assert (tmp_path / "a" / "transforms.json").read_bytes() == (tmp_path / "b" / "transforms.json").read_bytes()


def test_existing_output_needs_overwrite(tmp_path: Path, scene_dir: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("previous")
    with pytest.raises(FileExistsError, match=r"output folder exists.*--overwrite"):
        _export(scene_dir, out)
    # --overwrite replaces an earlier export only, never a folder of other files (issue 21).
    with pytest.raises(FileExistsError, match=r"not an earlier `pivot export` output \(it has no manifest.json\)"):
        _export(scene_dir, out, overwrite=True)
    assert sorted(p.name for p in out.iterdir()) == ["old.txt"]
    (out / "old.txt").unlink()
    out.rmdir()
    _export(scene_dir, out)
    (out / "old.txt").write_text("previous")
    _export(scene_dir, out, overwrite=True)
    assert not (out / "old.txt").exists() and (out / "manifest.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # nothing left beside it
    (tmp_path / "file").write_text("x")
    with pytest.raises(NotADirectoryError, match="not a folder"):
        _export(scene_dir, tmp_path / "file", overwrite=True)
    with pytest.raises(ValueError, match="output folder is the scene folder"):
        _export(scene_dir, scene_dir, overwrite=True)
    with pytest.raises(ValueError, match="output folder holds the scene folder"):
        _export(scene_dir, scene_dir.parent, overwrite=True)


def test_a_cut_off_export_leaves_nothing(tmp_path: Path, scene_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(*args: object) -> None:
        raise KeyboardInterrupt  # an interruption half-way through writing

    monkeypatch.setattr("pivot_testbed.export.api.eval_cameras_document", fail)
    with pytest.raises(KeyboardInterrupt):
        _export(scene_dir, tmp_path / "out")
    assert list(tmp_path.iterdir()) == []
    # An existing export is left as it was.
    monkeypatch.undo()
    _export(scene_dir, tmp_path / "out")
    before = (tmp_path / "out" / "manifest.json").read_bytes()
    monkeypatch.setattr("pivot_testbed.export.api.eval_cameras_document", fail)
    with pytest.raises(KeyboardInterrupt):
        _export(scene_dir, tmp_path / "out", "MM", overwrite=True)
    assert (tmp_path / "out" / "manifest.json").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_image_size_must_match_the_intrinsics(tmp_path: Path, scene_dir: Path) -> None:
    scene = load_scene(scene_dir)
    trajectory = scene.trajectories[0]
    small = {s: i.model_copy(update={"width": 300}) for s, i in trajectory.intrinsics.items()}
    broken = scene.model_copy(update={"trajectories": [trajectory.model_copy(update={"intrinsics": small})]})
    folder = tmp_path / "scene"
    for frame in trajectory.frames:
        (folder / frame.image).parent.mkdir(parents=True, exist_ok=True)
        (folder / frame.image).write_bytes((scene_dir / frame.image).read_bytes())
    save_scene(broken, folder)
    with pytest.raises(ValueError, match=r"frame orbit_inward_low/0000: image .* is 320x180 but its optimized"):
        _export(folder, tmp_path / "out")
    (folder / trajectory.frames[0].image).unlink()
    with pytest.raises(FileNotFoundError, match="image not found"):
        _export(folder, tmp_path / "out")
