"""Paths read from documents stay inside their folder, symlinks resolved; names of only dots are refused."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from pivot_testbed.bench.methods.protocol import EvalCamerasError, read_eval_cameras
from pivot_testbed.export.layout import EVAL_CAMERAS
from pivot_testbed.fsutil import link_or_copy, resolve_inside
from pivot_testbed.scene.io import SceneFileError, load_scene, scene_file_path
from pivot_testbed.viewer.loading import contained_image
from pivot_testbed.viewer.thumbnails import ThumbnailCache
from tests.hostile.conftest import EXPORT_ARGS, assert_user_error, pivot, snapshot

FIRST_IMAGE = "images/orbit_inward_low/0000.jpg"
FIRST_IMAGE_PATH = "$.trajectories[0].frames[0].image"


def _replace_with_link(path: Path, target: Path | str) -> None:
    path.unlink()
    path.symlink_to(target)


def _image_to_outside_absolute(scene: Path, outside: Path) -> None:
    _replace_with_link(scene / FIRST_IMAGE, outside)


def _image_to_outside_relative(scene: Path, outside: Path) -> None:
    _replace_with_link(scene / FIRST_IMAGE, os.path.relpath(outside, (scene / FIRST_IMAGE).parent))


def _image_through_a_chain(scene: Path, outside: Path) -> None:
    hop = scene / "images" / "hop.jpg"
    hop.symlink_to(outside)
    _replace_with_link(scene / FIRST_IMAGE, hop)


def _trajectory_folder_to_outside(scene: Path, outside: Path) -> None:
    folder = scene / "images" / "orbit_inward_low"
    moved = outside.parent / "moved"
    shutil.move(folder, moved)
    folder.symlink_to(moved)


def _images_folder_to_outside(scene: Path, outside: Path) -> None:
    moved = outside.parent / "all-images"
    shutil.move(scene / "images", moved)
    (scene / "images").symlink_to(moved)


def _image_to_etc(scene: Path, outside: Path) -> None:
    _replace_with_link(scene / FIRST_IMAGE, "/etc/hostname" if Path("/etc/hostname").exists() else "/etc/passwd")


ESCAPES: dict[str, Callable[[Path, Path], None]] = {
    "image-symlink-absolute": _image_to_outside_absolute,
    "image-symlink-relative": _image_to_outside_relative,
    "image-symlink-chain": _image_through_a_chain,
    "trajectory-folder-symlink": _trajectory_folder_to_outside,
    "images-folder-symlink": _images_folder_to_outside,
    "image-symlink-to-system-file": _image_to_etc,
}


@pytest.mark.parametrize("escape", list(ESCAPES), ids=list(ESCAPES))
def test_an_image_that_resolves_outside_the_scene_is_refused_by_export(
    escape: str, scene_copy: Path, outside_file: Path, tmp_path: Path
) -> None:
    ESCAPES[escape](scene_copy, outside_file)
    before = snapshot(scene_copy, outside_file.parent)
    outcome = pivot("export", scene_copy, tmp_path / "out", *EXPORT_ARGS)
    assert_user_error(outcome, "scene.json", FIRST_IMAGE_PATH, "orbit_inward_low/0000", "outside the folder")
    assert not (tmp_path / "out").exists()
    assert snapshot(scene_copy, outside_file.parent) == before


def test_a_symlink_inside_the_scene_is_followed_and_the_file_itself_is_linked(scene_copy: Path, tmp_path: Path) -> None:
    """The control case: a link to another file of the same scene is fine; the export links the real file."""
    real = scene_copy / "images" / "orbit_inward_low" / "0001.jpg"
    _replace_with_link(scene_copy / FIRST_IMAGE, "0001.jpg")
    outcome = pivot("export", scene_copy, tmp_path / "out", *EXPORT_ARGS)
    assert outcome.exit_code == 0, outcome.output
    exported = tmp_path / "out" / "images" / "orbit_inward_low__0000.jpg"
    assert not exported.is_symlink() and exported.stat().st_ino == real.stat().st_ino


def _folder_instead(path: Path) -> None:
    path.unlink()
    path.mkdir()


def _fifo_instead(path: Path) -> None:
    path.unlink()
    os.mkfifo(path)


NOT_FILES: dict[str, Callable[[Path], None]] = {
    "image-is-a-folder": lambda scene: _folder_instead(scene / FIRST_IMAGE),
    "image-is-a-fifo": lambda scene: _fifo_instead(scene / FIRST_IMAGE),
    "image-is-a-dangling-symlink": lambda scene: _replace_with_link(scene / FIRST_IMAGE, "gone.jpg"),
    "image-is-a-symlink-loop": lambda scene: _replace_with_link(scene / FIRST_IMAGE, "0000.jpg"),
    "image-missing": lambda scene: (scene / FIRST_IMAGE).unlink(),
}


@pytest.mark.parametrize("breaker", list(NOT_FILES), ids=list(NOT_FILES))
def test_an_image_that_is_not_a_regular_file_is_refused(breaker: str, scene_copy: Path, tmp_path: Path) -> None:
    NOT_FILES[breaker](scene_copy)
    outcome = pivot("export", scene_copy, tmp_path / "out", *EXPORT_ARGS)
    assert_user_error(outcome, FIRST_IMAGE_PATH)
    assert not (tmp_path / "out").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["scene"]


def _points_to_outside(scene: Path, outside: Path) -> None:
    moved = outside.parent / "points.ply"
    shutil.move(scene / "sfm" / "points.ply", moved)
    (scene / "sfm" / "points.ply").symlink_to(moved)


def _sfm_folder_to_outside(scene: Path, outside: Path) -> None:
    moved = outside.parent / "sfm"
    shutil.move(scene / "sfm", moved)
    (scene / "sfm").symlink_to(moved)


POINT_ESCAPES = {"points-symlink": _points_to_outside, "points-folder-symlink": _sfm_folder_to_outside}


@pytest.mark.parametrize("escape", list(POINT_ESCAPES), ids=list(POINT_ESCAPES))
def test_a_point_cloud_that_resolves_outside_the_scene_is_refused(
    escape: str, scene_copy: Path, outside_file: Path, tmp_path: Path
) -> None:
    POINT_ESCAPES[escape](scene_copy, outside_file)
    outcome = pivot("export", scene_copy, tmp_path / "out", *EXPORT_ARGS)
    assert_user_error(outcome, "scene.json: $.points", "outside the folder")
    assert not (tmp_path / "out").exists()


def test_the_sfm_model_path_is_resolved_inside_the_scene(scene_copy: Path, outside_file: Path) -> None:
    (scene_copy / "sfm" / "models").symlink_to(outside_file.parent)
    document = json.loads((scene_copy / "scene.json").read_text())
    document["sfm_model"] = "sfm/models"
    (scene_copy / "scene.json").write_text(json.dumps(document))
    with pytest.raises(ValueError, match=r"scene.json: \$.sfm_model: 'sfm/models' resolves to .*outside the folder"):
        scene_file_path(load_scene(scene_copy), scene_copy, "sfm_model")


def _set(document: dict, path: tuple[str | int, ...], value: object) -> None:
    target = document
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value


def _rename_trajectory(document: dict, name: str) -> None:
    trajectory = document["trajectories"][0]
    trajectory["name"] = name
    for frame in trajectory["frames"]:
        frame["id"] = f"{name}/{frame['id'].rsplit('/', 1)[1]}"


TEXT_PATHS = {
    "image-dotdot": ((("trajectories", 0, "frames", 0, "image"), "../outside.jpg"), FIRST_IMAGE_PATH),
    "image-dotdot-inner": ((("trajectories", 0, "frames", 0, "image"), "images/../../x.jpg"), FIRST_IMAGE_PATH),
    "image-absolute": ((("trajectories", 0, "frames", 0, "image"), "/etc/passwd"), FIRST_IMAGE_PATH),
    "image-windows-drive": ((("trajectories", 0, "frames", 0, "image"), "C:/x.jpg"), FIRST_IMAGE_PATH),
    "image-backslash": ((("trajectories", 0, "frames", 0, "image"), "images\\x.jpg"), FIRST_IMAGE_PATH),
    "image-empty": ((("trajectories", 0, "frames", 0, "image"), ""), FIRST_IMAGE_PATH),
    "points-dotdot": ((("points",), "../points.ply"), "$.points"),
    "points-absolute": ((("points",), "/tmp/points.ply"), "$.points"),
    "sfm-model-dotdot": ((("sfm_model",), "sfm/../../models"), "$.sfm_model"),
    "frame-id-dotdot": ((("trajectories", 0, "frames", 0, "id"), "../0000"), "$.trajectories[0].frames[0].id"),
    "frame-id-dot": ((("trajectories", 0, "frames", 0, "id"), "./0000"), "$.trajectories[0].frames[0].id"),
    "frame-id-deep": ((("trajectories", 0, "frames", 0, "id"), "../../0000"), "$.trajectories[0].frames[0].id"),
    "scene-name-dotdot": ((("name",), ".."), "$.name"),
    "scene-name-dot": ((("name",), "."), "$.name"),
    "scene-name-slash": ((("name",), "a/../../b"), "$.name"),
    "scene-name-backslash": ((("name",), "a\\b"), "$.name"),
}


@pytest.mark.parametrize("case", list(TEXT_PATHS), ids=list(TEXT_PATHS))
def test_a_path_or_name_that_leaves_its_folder_is_a_schema_error(case: str, scene_copy: Path) -> None:
    (path, value), where = TEXT_PATHS[case]
    file = scene_copy / "scene.json"
    document = json.loads(file.read_text())
    _set(document, path, value)
    file.write_text(json.dumps(document))
    with pytest.raises(SceneFileError) as raised:
        load_scene(scene_copy)
    assert str(file) in str(raised.value) and where in str(raised.value)
    assert_user_error(pivot("info", scene_copy), str(file), where)


@pytest.mark.parametrize("name", [".", "..", "...", "...."])
def test_a_trajectory_named_only_by_dots_is_refused(name: str, scene_copy: Path) -> None:
    file = scene_copy / "scene.json"
    document = json.loads(file.read_text())
    _rename_trajectory(document, name)
    file.write_text(json.dumps(document))
    outcome = pivot("info", scene_copy)
    assert_user_error(outcome, str(file), "$.trajectories[0].name")


def test_dots_inside_a_trajectory_name_are_still_fine(scene_copy: Path) -> None:
    file = scene_copy / "scene.json"
    document = json.loads(file.read_text())
    _rename_trajectory(document, "orbit.v2..low")
    file.write_text(json.dumps(document))
    assert load_scene(scene_copy).trajectories[0].name == "orbit.v2..low"


def _export(scene: Path, out: Path) -> Path:
    outcome = pivot("export", scene, out, *EXPORT_ARGS)
    assert outcome.exit_code == 0, outcome.output
    return out


def _edit_camera(export: Path, key: str, value: str) -> None:
    file = export / EVAL_CAMERAS
    document = json.loads(file.read_text())
    document["cameras"][0][key] = value
    file.write_text(json.dumps(document))


def test_an_evaluation_image_that_links_out_of_the_export_is_refused(
    pristine_scene: Path, outside_file: Path, tmp_path: Path
) -> None:
    export = _export(pristine_scene, tmp_path / "export")
    camera = json.loads((export / EVAL_CAMERAS).read_text())["cameras"][0]
    _replace_with_link(export / camera["image"], outside_file)
    with pytest.raises(
        EvalCamerasError, match=r"eval_cameras.json: 1 problem:\n  \$\.cameras\[0\]\.image .*: .* outside the folder"
    ):
        read_eval_cameras(export)


EVAL_FIELDS = {
    "image-dotdot": ("image", "../scene/images/orbit_inward_low/0000.jpg", r"cameras\[0\].*\.image"),
    "image-absolute": ("image", "/etc/passwd", r"cameras\[0\].*\.image"),
    "id-dotdot": ("id", "../0000", r"cameras\[0\].*\.id"),
    "id-dot": ("id", "./0000", r"cameras\[0\].*\.id"),
}


@pytest.mark.parametrize("case", list(EVAL_FIELDS), ids=list(EVAL_FIELDS))
def test_an_evaluation_camera_pointing_outside_is_refused(case: str, pristine_scene: Path, tmp_path: Path) -> None:
    key, value, where = EVAL_FIELDS[case]
    export = _export(pristine_scene, tmp_path / "export")
    _edit_camera(export, key, value)
    with pytest.raises(EvalCamerasError, match=where):
        read_eval_cameras(export)
    (tmp_path / "renders").mkdir()
    outcome = pivot("bench", "score", export, tmp_path / "renders", "-o", tmp_path / "scores.csv")
    assert_user_error(outcome, str(export / EVAL_CAMERAS))
    assert not (tmp_path / "scores.csv").exists()


def test_link_or_copy_links_the_file_a_symlink_points_to(tmp_path: Path) -> None:
    real = tmp_path / "real.bin"
    real.write_bytes(b"data")
    link = tmp_path / "link.bin"
    link.symlink_to(real)
    link_or_copy(link, tmp_path / "out" / "copy.bin")
    placed = tmp_path / "out" / "copy.bin"
    assert not placed.is_symlink() and placed.stat().st_ino == real.stat().st_ino


@pytest.mark.parametrize("kind", ["fifo", "folder", "dangling"])
def test_link_or_copy_refuses_what_is_not_a_regular_file(kind: str, tmp_path: Path) -> None:
    source = tmp_path / "source"
    if kind == "fifo":
        os.mkfifo(source)
    elif kind == "folder":
        source.mkdir()
    else:
        source.symlink_to(tmp_path / "gone")
    with pytest.raises((ValueError, FileNotFoundError), match=f"{source}: (not a regular file|file not found)"):
        link_or_copy(source, tmp_path / "target")
    assert not (tmp_path / "target").exists()


@pytest.mark.parametrize("relative", ["a/../../x", "link/x", "link"])
def test_resolve_inside_checks_the_resolved_path(relative: str, tmp_path: Path) -> None:
    base = tmp_path / "base"
    base.mkdir()
    (base / "a").mkdir()
    (base / "link").symlink_to(tmp_path)
    with pytest.raises(ValueError, match=r"doc.json: \$.x: .* outside the folder"):
        resolve_inside(base, relative, "doc.json: $.x")


@pytest.mark.parametrize("escape", ["image-symlink-absolute", "trajectory-folder-symlink"])
def test_the_viewer_shows_an_image_that_links_outside_as_unreadable(
    escape: str, scene_copy: Path, outside_file: Path
) -> None:
    ESCAPES[escape](scene_copy, outside_file)
    inside = contained_image(scene_copy, "images/orbit_inward_mid/0000.jpg")
    assert inside is not None and inside.is_file()
    assert contained_image(scene_copy, FIRST_IMAGE) is None
    images, unreadable = ThumbnailCache().get_many([inside, contained_image(scene_copy, FIRST_IMAGE)], (32, 18))
    assert unreadable == 1 and images[0].shape == (18, 32, 3) and images[0].std() > 0
