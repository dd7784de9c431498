"""`pivot import-v1`: a PIVOT v1 processed scene (written by `v1_writer` from known poses) -> a scene folder."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from pivot_testbed.bench.plan import resolve
from pivot_testbed.bench.spec import preset_spec
from pivot_testbed.cli.main import app
from pivot_testbed.compat.v1_import import (
    PLACEHOLDER_ORIGIN,
    ImportResult,
    calibrated_intrinsics,
    import_v1_scene,
    optimized_intrinsics,
)
from pivot_testbed.compat.v1_scene import V1Camera, V1SceneError
from pivot_testbed.scene.enums import CameraModel, IntrinsicsSource, PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import load_scene
from pivot_testbed.scene.model import GeodeticOrigin, Scene
from pivot_testbed.scene.points import read_points_ply
from pivot_testbed.sfm.results import read_model
from pivot_testbed.viewer.loading import load_viewer_scene
from pivot_testbed.viewer.tables import distance_matrices
from tests.compat.v1_writer import v1_pose, write_v1_scene

runner = CliRunner()
FRAMES = 6


@pytest.fixture(scope="module")
def known() -> Scene:
    """The poses and intrinsics the v1 folder is written from (unregistered: mid/0003, outward/0000-0001)."""
    return example_scene(frames_per_trajectory=FRAMES)


@pytest.fixture(scope="module")
def v1_dir(known: Scene, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("v1") / "scene_a"
    write_v1_scene(known, folder, drop_colmap={"traversal_forward_low": {5}})
    return folder


@pytest.fixture(scope="module")
def imported(v1_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> ImportResult:
    return import_v1_scene(v1_dir, tmp_path_factory.mktemp("imported") / "scene")


@pytest.fixture()
def v1_copy(v1_dir: Path, tmp_path: Path) -> Path:
    """A private copy of the v1 folder that a test may damage."""
    return Path(shutil.copytree(v1_dir, tmp_path / "v1"))


def _edit(folder: Path, change: Any) -> None:
    file = folder / "scene_data.json"
    document = json.loads(file.read_text())
    change(document)
    file.write_text(json.dumps(document))


def test_writer_spells_the_v1_frames() -> None:
    # A camera at (east 1, north 2, up 3) looking north, level: OpenCV z = north, x = east, y = down.
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    pose[:3, 3] = [1.0, 2.0, 3.0]
    v1 = v1_pose(pose)
    np.testing.assert_array_equal(v1[:3, 3], [2.0, 1.0, -3.0])  # north, east, down
    np.testing.assert_array_equal(v1[:3, 2], [-1.0, 0.0, 0.0])  # OpenGL z looks backward: south
    np.testing.assert_array_equal(v1[:3, 1], [0.0, 0.0, -1.0])  # OpenGL y up: -down


def test_poses_match_the_known_ones(known: Scene, imported: ImportResult) -> None:
    scene = imported.scene
    assert scene.trajectory_names == known.trajectory_names and scene.world_frame == "ENU"
    for truth, frame in zip(known.frames(), scene.frames(), strict=True):
        assert frame.id == truth.id
        np.testing.assert_allclose(
            frame.poses[PoseSource.MEASURED].matrix, truth.poses[PoseSource.MEASURED].matrix, atol=1e-9
        )
        dropped = frame.id == "traversal_forward_low/0005"
        assert frame.registered is (truth.registered and not dropped)
        if frame.registered:
            optimized = frame.poses[PoseSource.OPTIMIZED].matrix
            np.testing.assert_allclose(optimized, truth.poses[PoseSource.OPTIMIZED].matrix, atol=1e-9)
        else:
            assert PoseSource.OPTIMIZED not in frame.poses
        assert PoseSource.TRUE not in frame.poses


def test_unregistered_frames(imported: ImportResult) -> None:
    scene = imported.scene
    unregistered = [f.id for f in scene.frames() if not f.registered]
    assert unregistered == ["orbit_inward_mid/0003", "orbit_outward_low/0000", "orbit_outward_low/0001",
                            "traversal_forward_low/0005"]  # fmt: skip
    assert scene.stats is not None and (scene.stats.frames, scene.stats.registered) == (24, 20)


def test_images_are_in_the_scene_layout(imported: ImportResult, v1_dir: Path) -> None:
    frame = imported.scene.trajectory("orbit_inward_mid").frames[2]
    assert frame.image == "images/orbit_inward_mid/frame_000002.JPG"
    assert frame.source_file == "trajectories/orbit_inward_mid/frame_000002.JPG" and frame.source_index == 2
    copied = imported.folder / frame.image
    assert copied.read_bytes() == (v1_dir / frame.source_file).read_bytes()


def test_intrinsics_strings_parsed_and_principal_points(known: Scene, imported: ImportResult) -> None:
    for truth, trajectory in zip(known.trajectories, imported.scene.trajectories, strict=True):
        calibrated = trajectory.intrinsics[IntrinsicsSource.CALIBRATED]
        optimized = trajectory.intrinsics[IntrinsicsSource.OPTIMIZED]
        expected = truth.intrinsics[IntrinsicsSource.CALIBRATED]
        assert calibrated.model is CameraModel.OPENCV and (calibrated.width, calibrated.height) == (320, 180)
        np.testing.assert_allclose(calibrated.params, expected.params, atol=1e-9)  # cx, cy back in COLMAP's terms
        assert optimized.params == truth.intrinsics[IntrinsicsSource.OPTIMIZED].params  # from strings, exactly
        assert set(trajectory.intrinsics) == {IntrinsicsSource.CALIBRATED, IntrinsicsSource.OPTIMIZED}


def test_metadata_statistics_and_recorded_fields(known: Scene, imported: ImportResult) -> None:
    scene = imported.scene
    for truth, trajectory in zip(known.trajectories, scene.trajectories, strict=True):
        assert trajectory.metadata == truth.metadata
        assert trajectory.stats is not None and trajectory.stats.frames == FRAMES
        assert trajectory.stats.translation_error_m is not None and trajectory.stats.rotation_error_deg is not None
        assert all(f.errors is not None for f in trajectory.frames if f.registered)
    assert scene.stats is not None
    assert scene.stats.sparse_points == 50 and scene.stats.mean_reprojection_error_px == 0.75
    assert scene.stats.mean_track_length == 4.0 and scene.stats.aabb_diagonal_m is not None
    v1 = scene.provenance["pivot_v1"]
    assert v1["scene"]["aabb_diagonal"] == pytest.approx(scene.stats.aabb_diagonal_m, abs=5e-4)
    assert "colmap_per_image_observation" not in v1["scene"]  # lists stay in pivot_v1/scene_data.json
    recorded = v1["trajectories"]["orbit_inward_low"]
    assert recorded["color_name"] == "colour_0" and recorded["sample_details"]["min_distance_m"] == 0.3
    assert recorded["missing_colmap_frames"] == 0 and "frames" not in recorded
    assert imported.warnings == ()


def test_recorded_chamfer_kept_beside_the_recomputed(v1_dir: Path, imported: ImportResult) -> None:
    scene = imported.scene
    ours = {(d.variant, d.pose_source): d for d in scene.distances if d.computed_by == "pivot_testbed"}
    theirs = {d.variant: d for d in scene.distances if d.computed_by == "pivot_v1"}
    assert set(ours) == {(v, s) for v in ("t", "r", "tr") for s in (PoseSource.OPTIMIZED, PoseSource.MEASURED)}
    assert set(theirs) == {"t", "r", "tr"}
    document = json.loads((v1_dir / "scene_data.json").read_text())
    names = sorted(document["trajectories"])
    for variant, record in theirs.items():
        key = f"directed_norm_chamfer_{variant}_distance"
        assert record.rows == names and record.pose_source is PoseSource.OPTIMIZED and record.k == 1
        assert record.values == [
            [document["trajectories"][a]["trajectory_metrics"][b][key] for b in names] for a in names
        ]
        mine = ours[(variant, PoseSource.OPTIMIZED)]
        index = [mine.rows.index(name) for name in names]
        recomputed = np.array(mine.values)[np.ix_(index, index)]
        np.testing.assert_allclose(record.values, recomputed, atol=5e-4 + 1e-9)  # v1 rounds to 3 decimals
    agreement = scene.provenance["pivot_v1"]["chamfer"]["max_abs_difference_from_recomputed"]
    assert set(agreement) == {"t", "r", "tr"} and max(agreement.values()) <= 5e-4 + 1e-9
    matrices, problem = distance_matrices(scene)  # the viewer shows ours
    assert problem is None and all(m.computed_by == "pivot_testbed" for m in matrices.values())


def test_points_and_model_in_the_enu_world(known: Scene, v1_dir: Path, imported: ImportResult) -> None:
    scene = imported.scene
    assert scene.points == "sfm/points3D.ply" and scene.sfm_model == "sfm/models/0"  # the model with most images
    v1_points = read_points_ply(v1_dir / "sparse_model.ply").positions_m  # north, east, down
    points = read_points_ply(imported.folder / scene.points).positions_m
    np.testing.assert_allclose(points, np.column_stack([v1_points[:, 1], v1_points[:, 0], -v1_points[:, 2]]))
    model = read_model(imported.folder / scene.sfm_model)
    registered = [f for f in known.frames() if f.registered and f.id != "traversal_forward_low/0005"]
    assert len(model.world_from_cam) == len(registered)
    for frame in registered:
        name = f"{frame.trajectory_name}/frame_{int(frame.id.rsplit('/', 1)[1]):06d}.JPG"
        np.testing.assert_allclose(model.world_from_cam[name], frame.poses[PoseSource.OPTIMIZED].matrix, atol=1e-9)
    check = scene.provenance["pivot_v1"]["sfm_model"]
    assert check["max_centre_difference_m"] < 1e-9 and check["registered_frames_not_in_model"] == 0
    for kept in ("scene_data.json", "sparse_model.ply", "PYCOLMAP_soft_prior/sparse/0/images.txt"):
        assert (imported.folder / "pivot_v1" / kept).read_bytes() == (v1_dir / kept).read_bytes()


def test_origin_placeholder_or_given(v1_dir: Path, imported: ImportResult, tmp_path: Path) -> None:
    assert imported.scene.origin == PLACEHOLDER_ORIGIN
    assert imported.scene.provenance["pivot_v1"]["origin_known"] is False
    origin = GeodeticOrigin(latitude_deg=46.5, longitude_deg=6.6, height_m=420.0)
    scene = import_v1_scene(v1_dir, tmp_path / "out", origin=origin, name="lausanne").scene
    assert scene.origin == origin and scene.name == "lausanne"
    assert scene.provenance["pivot_v1"]["origin_known"] is True


def test_the_other_commands_work_on_the_import(v1_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "scene"
    result = runner.invoke(app, ["import-v1", str(v1_dir), str(out), "--origin", "46.5,6.6,420"])
    assert result.exit_code == 0, result.output
    assert "4 trajectories, 24 frames (20 registered)" in result.output
    info = runner.invoke(app, ["info", str(out), "--json"])
    assert info.exit_code == 0, info.output
    summary = json.loads(info.stdout)
    assert summary["registered"] == 20 and summary["pose_sources"] == ["measured", "optimized"]
    assert summary["origin"]["latitude_deg"] == 46.5
    distance = runner.invoke(app, ["distance", str(out), "--json", "--variant", "tr"])
    assert distance.exit_code == 0, distance.output
    assert len(json.loads(distance.stdout)["matrices"]["tr"]) == 4
    export = runner.invoke(
        app, ["export", str(out), str(tmp_path / "export"), "--poses", "OO", "--intrinsics", "optimized"]
    )
    assert export.exit_code == 0, export.output
    transforms = json.loads((tmp_path / "export" / "transforms.json").read_text())
    assert len(transforms["frames"]) > 0 and transforms["ply_file_path"]
    viewer = load_viewer_scene(out)
    assert viewer.problems == [] and viewer.cloud is not None and len(viewer.cloud) == 50
    plan = resolve(preset_spec(), load_scene(out), tmp_path / "runs")
    assert any(run.benchmark == "BM2" for run in plan.runs)


def test_early_v1_file_names_relative_to_trajectories(v1_copy: Path, tmp_path: Path) -> None:
    def early(document: dict[str, Any]) -> None:
        for trajectory in document["trajectories"].values():
            for frame in trajectory["frames"]:
                frame["file_name"] = frame["file_name"].removeprefix("trajectories/")

    _edit(v1_copy, early)
    scene = import_v1_scene(v1_copy, tmp_path / "out").scene
    assert scene.trajectories[0].frames[0].source_file == "orbit_inward_low/frame_000000.JPG"


def _import_error(folder: Path, tmp_path: Path) -> str:
    with pytest.raises(V1SceneError) as caught:
        import_v1_scene(folder, tmp_path / "out")
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out.*"))  # nothing half-written
    return str(caught.value)


def test_a_pose_that_is_not_4x4(v1_copy: Path, tmp_path: Path) -> None:
    _edit(v1_copy, lambda d: d["trajectories"]["orbit_inward_mid"]["frames"][2]["colmap_pose_c2w"].pop())
    message = _import_error(v1_copy, tmp_path)
    assert (
        "scene_data.json: trajectory 'orbit_inward_mid', frames[2] (trajectories/orbit_inward_mid/frame_000002.JPG)"
        in message
    )
    assert "colmap_pose_c2w: expected a 4x4 matrix (a list of 4 rows of 4 numbers), got 3 rows" in message


def test_a_pose_that_is_not_rigid(v1_copy: Path, tmp_path: Path) -> None:
    def scale(document: dict[str, Any]) -> None:
        document["trajectories"]["orbit_inward_low"]["frames"][0]["measured_pose_c2w"][0][0] *= 2.0

    _edit(v1_copy, scale)
    message = _import_error(v1_copy, tmp_path)
    assert "frames[0] (trajectories/orbit_inward_low/frame_000000.JPG).measured_pose_c2w" in message
    assert "expected a rigid transform: rotation is not orthonormal" in message


def test_a_missing_image(v1_copy: Path, tmp_path: Path) -> None:
    (v1_copy / "trajectories" / "orbit_outward_low" / "frame_000004.JPG").unlink()
    message = _import_error(v1_copy, tmp_path)
    assert "trajectory 'orbit_outward_low', frames[4].file_name" in message
    assert "image 'trajectories/orbit_outward_low/frame_000004.JPG' not found" in message


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("fl_x", "2524.2x", "camera_intrinsic_colmap.fl_x: expected a number (or a string holding one), got '2524.2x'"),
        ("w", "wide", "camera_intrinsic_colmap.w: expected a number (or a string holding one), got 'wide'"),
        ("h", "180.5", "camera_intrinsic_colmap.h: expected a positive whole number of pixels, got '180.5'"),
        ("cx", "nan", "camera_intrinsic_colmap.cx: expected a finite number, got 'nan'"),
    ],
)
def test_string_fields_that_do_not_parse(v1_copy: Path, tmp_path: Path, field: str, value: str, expected: str) -> None:
    _edit(
        v1_copy, lambda d: d["trajectories"]["traversal_forward_low"]["camera_intrinsic_colmap"].update({field: value})
    )
    message = _import_error(v1_copy, tmp_path)
    assert "trajectory 'traversal_forward_low', " + expected in message


def test_bad_metadata_names_the_trajectory_and_field(v1_copy: Path, tmp_path: Path) -> None:
    _edit(v1_copy, lambda d: d["trajectories"]["orbit_inward_low"].update({"motion_type": "zigzag"}))
    with pytest.raises(
        ValueError, match=r"scene_data.json: trajectory 'orbit_inward_low': \$.motion_type: Input should be"
    ):
        import_v1_scene(v1_copy, tmp_path / "out")


def test_missing_scene_data_json(v1_copy: Path, tmp_path: Path) -> None:
    (v1_copy / "scene_data.json").unlink()
    with pytest.raises(FileNotFoundError, match=r"scene_data.json: not found \(a PIVOT v1 processed scene folder"):
        import_v1_scene(v1_copy, tmp_path / "out")
    result = runner.invoke(app, ["import-v1", str(v1_copy), str(tmp_path / "out")])
    assert result.exit_code == 2 and "error:" in result.output and "scene_data.json: not found" in result.output


def test_an_existing_scene_is_not_overwritten_unless_asked(v1_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "scene"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="pass --overwrite to replace it"):
        import_v1_scene(v1_dir, out)
    result = runner.invoke(app, ["import-v1", str(v1_dir), str(out)])
    assert result.exit_code == 2 and "output folder exists" in result.output
    assert (out / "keep.txt").read_text() == "mine"
    result = runner.invoke(app, ["import-v1", str(v1_dir), str(out), "--overwrite"])
    assert result.exit_code == 0, result.output
    assert not (out / "keep.txt").exists() and load_scene(out).stats is not None


def test_the_v1_folder_itself_is_refused_as_output(v1_copy: Path) -> None:
    with pytest.raises(ValueError, match="would replace or contain the v1 scene"):
        import_v1_scene(v1_copy, v1_copy, overwrite=True)
    assert (v1_copy / "scene_data.json").is_file()


def test_without_point_cloud_and_model(v1_copy: Path, tmp_path: Path) -> None:
    shutil.rmtree(v1_copy / "PYCOLMAP_soft_prior")
    (v1_copy / "sparse_model.ply").unlink()
    _edit(v1_copy, lambda d: d.pop("pointcloud"))
    scene = import_v1_scene(v1_copy, tmp_path / "out").scene
    assert scene.points is None and scene.sfm_model is None and "sfm_model" not in scene.provenance["pivot_v1"]


@pytest.mark.slow
def test_tiny_synthetic_scene_round_trip(tiny_scene: Path, tmp_path: Path) -> None:
    """The processed tiny scene (real images, COLMAP points, a fisheye trajectory) through v1 and back."""
    known = load_scene(tiny_scene)
    drop = {"orbit_inward_mid": {0, 7}, "scattered_mid": {3}}
    write_v1_scene(known, tmp_path / "v1", tiny_scene, drop_colmap=drop)
    result = import_v1_scene(tmp_path / "v1", tmp_path / "scene")
    scene = result.scene
    for truth, frame in zip(known.frames(), scene.frames(), strict=True):
        np.testing.assert_allclose(
            frame.poses[PoseSource.MEASURED].matrix, truth.poses[PoseSource.MEASURED].matrix, atol=1e-9
        )
        index = int(frame.id.rsplit("/", 1)[1])
        assert frame.registered is (index not in drop.get(frame.trajectory_name, set()))
        if frame.registered:
            np.testing.assert_allclose(
                frame.poses[PoseSource.OPTIMIZED].matrix, truth.poses[PoseSource.OPTIMIZED].matrix, atol=1e-9
            )
    fisheye = scene.trajectory("traversal_forward_low")
    truth = known.trajectory("traversal_forward_low")
    assert fisheye.intrinsics[IntrinsicsSource.OPTIMIZED].params == truth.intrinsics[IntrinsicsSource.OPTIMIZED].params
    calibrated = fisheye.intrinsics[IntrinsicsSource.CALIBRATED]
    assert calibrated.model is CameraModel.OPENCV_FISHEYE and calibrated.param("k4") == 0.0  # v1 dropped k4
    np.testing.assert_allclose(
        calibrated.params[:7], truth.intrinsics[IntrinsicsSource.CALIBRATED].params[:7], atol=1e-9
    )
    assert scene.stats is not None and known.stats is not None
    assert scene.stats.registered == 57 and scene.stats.sparse_points == known.stats.sparse_points
    points = read_points_ply(result.folder / "sfm" / "points3D.ply").positions_m
    np.testing.assert_allclose(points, read_points_ply(tiny_scene / "sfm" / "points3D.ply").positions_m, atol=1e-4)
    assert max(scene.provenance["pivot_v1"]["chamfer"]["max_abs_difference_from_recomputed"].values()) <= 5e-4 + 1e-9
    assert scene.provenance["pivot_v1"]["sfm_model"]["max_centre_difference_m"] < 1e-6
    export = runner.invoke(
        app,
        [
            "export",
            str(tmp_path / "scene"),
            str(tmp_path / "export"),
            *("--poses", "OM", "--intrinsics", "calibrated", "--mixed-models", "per-frame"),
        ],
    )
    assert export.exit_code == 0, export.output


def test_fisheye_intrinsics_as_v1_stored_them() -> None:
    # camera_intrinsic_colmap of a fisheye: v1's cameras.txt reader put COLMAP's k3, k4 under p1, p2.
    colmap = V1Camera("OPENCV_FISHEYE", 320, 180, 250.0, 251.0, 160.2, 90.1, {"k1": 0.1, "k2": 0.2, "k3": 0.0,
                      "p1": 0.3, "p2": 0.4})  # fmt: skip
    optimized = optimized_intrinsics(colmap, "here")
    assert optimized.model is CameraModel.OPENCV_FISHEYE and optimized.params == [
        250.0,
        251.0,
        160.2,
        90.1,
        0.1,
        0.2,
        0.3,
        0.4,
    ]
    # camera_intrinsic_calibration of a fisheye: k1 k2 k3 kept, k4 lost by v1 (set to 0), principal point + 0.5.
    calibration = V1Camera("OPENCV_FISHEYE", 320, 180, 250.0, 251.0, 159.5, 89.5, {"k1": 0.1, "k2": 0.2, "k3": 0.3,
                           "p1": 0.0, "p2": 0.0})  # fmt: skip
    calibrated = calibrated_intrinsics(calibration, "here")
    assert calibrated.params == [250.0, 251.0, 160.0, 90.0, 0.1, 0.2, 0.3, 0.0]
    with pytest.raises(V1SceneError, match=r"here.camera_type: 'SIMPLE_RADIAL' is not a model v1 wrote"):
        optimized_intrinsics(V1Camera("SIMPLE_RADIAL", 320, 180, 250.0, 250.0, 160.0, 90.0, {}), "here")


def test_non_finite_recorded_chamfer_entries_are_skipped(v1_copy: Path, tmp_path: Path) -> None:
    def nan(document: dict[str, Any]) -> None:
        metrics = document["trajectories"]["orbit_outward_low"]["trajectory_metrics"]
        metrics["orbit_inward_low"]["directed_norm_chamfer_t_distance"] = float("nan")

    _edit(v1_copy, nan)
    scene = import_v1_scene(v1_copy, tmp_path / "out").scene
    recorded = {d.variant: d for d in scene.distances if d.computed_by == "pivot_v1"}
    assert set(recorded["t"].skipped) == {"orbit_inward_low", "orbit_outward_low"}
    assert recorded["t"].rows == ["orbit_inward_mid", "traversal_forward_low"] and len(recorded["tr"].rows) == 4
    assert load_scene(tmp_path / "out").distances == scene.distances  # NaN never reaches scene.json


def test_a_bad_origin_option_is_one_line(v1_dir: Path, tmp_path: Path) -> None:
    result = runner.invoke(app, ["import-v1", str(v1_dir), str(tmp_path / "out"), "--origin", "46.5,6.6"])
    assert result.exit_code == 2 and "--origin '46.5,6.6': expected LAT,LON,HEIGHT" in result.output
    assert not (tmp_path / "out").exists()
