"""Outputs go where they belong: never into an input, around one, or into a folder of unrelated files."""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from pivot_testbed.bench.runner import SPEC_FILE, claim_run_root
from pivot_testbed.bench.spec import load_spec
from pivot_testbed.fsutil import check_output_folder
from tests.hostile.conftest import EXPORT_ARGS, assert_user_error, pivot, snapshot


@pytest.fixture()
def raw(tiny_dir: Path, tmp_path: Path) -> Path:
    """A private copy of the tiny synthetic capture (a real raw capture folder)."""
    return Path(shutil.copytree(tiny_dir, tmp_path / "raw"))


def _unrelated(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "notes.txt").write_text("my notes")
    (folder / "photos").mkdir()
    (folder / "photos" / "holiday.jpg").write_bytes(b"\xff\xd8 not really")
    return folder


def _link(link: Path, target: Path) -> Path:
    link.symlink_to(target)
    return link


def _file(path: Path) -> Path:
    path.write_text("x")
    return path


def _with_file(folder: Path, name: str) -> Path:
    (folder / name).write_text("{}")
    return folder


PROCESS_TARGETS: dict[str, tuple[Callable[[Path, Path], Path], str]] = {
    "scene-is-the-capture": (lambda raw, tmp: raw, "the output folder is the capture folder"),
    "scene-inside-the-capture": (lambda raw, tmp: raw / "scene", "the output folder is inside the capture folder"),
    "scene-deep-inside-the-capture": (
        lambda raw, tmp: raw / "a" / "b" / "scene",
        "the output folder is inside the capture folder",
    ),
    "scene-holds-the-capture": (lambda raw, tmp: raw.parent, "the output folder holds the capture folder"),
    "scene-symlink-to-the-capture": (
        lambda raw, tmp: _link(tmp / "link", raw),
        "the output folder is the capture folder",
    ),
    "scene-symlink-into-the-capture": (
        lambda raw, tmp: _link(tmp / "link", raw / "DCIM") / "scene",
        "the output folder is inside the capture folder",
    ),
    "scene-is-unrelated-files": (
        lambda raw, tmp: _unrelated(tmp / "mine"),
        "is not an earlier `pivot process` output (it has no .pivot, scene.json or process.log)",
    ),
    "scene-is-a-file": (
        lambda raw, tmp: _file(tmp / "file"),
        "exists and is not a folder",
    ),
}


@pytest.mark.parametrize("case", list(PROCESS_TARGETS), ids=list(PROCESS_TARGETS))
def test_process_refuses_an_output_that_mixes_with_its_input(case: str, raw: Path, tmp_path: Path) -> None:
    if not (raw / "DCIM").exists():
        (raw / "DCIM").mkdir()
    make, message = PROCESS_TARGETS[case]
    scene = make(raw, tmp_path)
    before = snapshot(tmp_path)
    outcome = pivot("process", raw, scene)
    assert_user_error(outcome, message)
    assert snapshot(tmp_path) == before  # nothing written anywhere: no log, no .pivot, no scene.json


EXPORT_TARGETS: dict[str, tuple[Callable[[Path, Path], Path], tuple[str, ...], str]] = {
    "export-inside-the-scene": (lambda scene, tmp: scene / "exp", (), "the output folder is inside the scene folder"),
    "export-deep-inside-the-scene": (
        lambda scene, tmp: scene / "images" / "exp",
        (),
        "the output folder is inside the scene folder",
    ),
    "export-is-the-scene": (lambda scene, tmp: scene, ("--overwrite",), "the output folder is the scene folder"),
    "export-holds-the-scene": (lambda scene, tmp: tmp, ("--overwrite",), "the output folder holds the scene folder"),
    "export-symlink-into-the-scene": (
        lambda scene, tmp: _link(tmp / "link", scene / "sfm") / "exp",
        (),
        "the output folder is inside the scene folder",
    ),
    "export-given-scene-json": (
        lambda scene, tmp: scene / "exp",
        ("--scene-json",),
        "the output folder is inside the scene folder",
    ),
    "overwrite-unrelated-files": (
        lambda scene, tmp: _unrelated(tmp / "mine"),
        ("--overwrite",),
        "is not an earlier `pivot export` output (it has no manifest.json)",
    ),
    "overwrite-a-processed-scene": (
        lambda scene, tmp: Path(shutil.copytree(scene, tmp / "other-scene")),
        ("--overwrite",),
        "is not an earlier `pivot export` output",
    ),
    "export-is-a-file": (
        lambda scene, tmp: _file(tmp / "file"),
        ("--overwrite",),
        "exists and is not a folder",
    ),
}


@pytest.mark.parametrize("case", list(EXPORT_TARGETS), ids=list(EXPORT_TARGETS))
def test_export_refuses_an_output_inside_the_scene_or_over_other_files(
    case: str, scene_copy: Path, tmp_path: Path
) -> None:
    make, flags, message = EXPORT_TARGETS[case]
    out = make(scene_copy, tmp_path)
    given = scene_copy / "scene.json" if "--scene-json" in flags else scene_copy
    before = snapshot(tmp_path)
    outcome = pivot("export", given, out, *EXPORT_ARGS, *(f for f in flags if f != "--scene-json"))
    assert_user_error(outcome, message)
    assert snapshot(tmp_path) == before


def test_export_overwrites_an_earlier_export(pristine_scene: Path, tmp_path: Path) -> None:
    """The control case: --overwrite still replaces what an earlier export wrote."""
    out = tmp_path / "out"
    assert pivot("export", pristine_scene, out, *EXPORT_ARGS).exit_code == 0
    (out / "stale.txt").write_text("left over")
    assert pivot("export", pristine_scene, out, *EXPORT_ARGS, "--overwrite").exit_code == 0
    assert not (out / "stale.txt").exists() and (out / "manifest.json").is_file()


SYNTH_TARGETS: dict[str, tuple[Callable[[Path], Path], str]] = {
    "overwrite-unrelated-files": (
        lambda tmp: _unrelated(tmp / "mine"),
        "is not an earlier `pivot synth` output (it has no ground_truth.json)",
    ),
    "overwrite-a-processed-scene": (
        lambda tmp: _with_file(_unrelated(tmp / "scene"), "scene.json"),
        "is not an earlier `pivot synth` output",
    ),
    "overwrite-a-file": (lambda tmp: _file(tmp / "file"), "is not a folder"),
}


@pytest.mark.parametrize("case", list(SYNTH_TARGETS), ids=list(SYNTH_TARGETS))
def test_synth_overwrites_only_an_earlier_capture(case: str, tmp_path: Path) -> None:
    make, message = SYNTH_TARGETS[case]
    out = make(tmp_path)
    before = snapshot(tmp_path)
    outcome = pivot("synth", out, "--preset", "tiny", "--overwrite", "--workers", "1")
    assert_user_error(outcome, message)
    assert snapshot(tmp_path) == before


def test_synth_without_overwrite_refuses_a_non_empty_folder(tmp_path: Path) -> None:
    out = _unrelated(tmp_path / "mine")
    before = snapshot(tmp_path)
    assert_user_error(pivot("synth", out, "--preset", "tiny"), "exists and is not empty")
    assert snapshot(tmp_path) == before


RUN_TARGETS: dict[str, tuple[Callable[[Path, Path], Path], str]] = {
    "run-folder-is-the-scene": (lambda scene, tmp: scene, "the output folder is the scene folder"),
    "run-folder-inside-the-scene": (lambda scene, tmp: scene / "runs", "the output folder is inside the scene folder"),
    "run-folder-holds-the-scene": (lambda scene, tmp: tmp, "the output folder holds the scene folder"),
    "run-folder-of-unrelated-files": (
        lambda scene, tmp: _unrelated(tmp / "mine"),
        "is not an earlier `pivot bench run` output (it has no spec.json)",
    ),
}


@pytest.mark.parametrize("case", list(RUN_TARGETS), ids=list(RUN_TARGETS))
def test_a_benchmark_run_folder_stays_apart_from_its_scenes(case: str, scene_copy: Path, tmp_path: Path) -> None:
    make, message = RUN_TARGETS[case]
    out = make(scene_copy, tmp_path)
    before = snapshot(tmp_path)
    with pytest.raises((ValueError, FileExistsError), match=re.escape(message)):
        claim_run_root(out, load_spec("BM1"), [scene_copy])
    assert snapshot(tmp_path) == before


def test_a_run_folder_of_the_same_spec_is_reused(scene_copy: Path, tmp_path: Path) -> None:
    spec = load_spec("BM1")
    claim_run_root(tmp_path / "runs", spec, [scene_copy])
    (tmp_path / "runs" / "BM1").mkdir()
    claim_run_root(tmp_path / "runs", spec, [scene_copy])
    assert json.loads((tmp_path / "runs" / SPEC_FILE).read_text())["name"] == spec.name


def test_an_earlier_output_is_recognised_by_its_marker(tmp_path: Path) -> None:
    out = _unrelated(tmp_path / "out")
    with pytest.raises(FileExistsError, match="not an earlier `cmd` output"):
        check_output_folder(out, [], ("marker.json",), "cmd")
    (out / "marker.json").write_text("{}")
    check_output_folder(out, [], ("marker.json",), "cmd")
    check_output_folder(tmp_path / "new", [("input", tmp_path / "in")], ("marker.json",), "cmd")


@pytest.mark.parametrize("threads", ["0", "-2"])
def test_process_refuses_a_mapper_thread_count_it_cannot_use(threads: str, raw: Path, tmp_path: Path) -> None:
    before = snapshot(tmp_path)
    outcome = pivot("process", raw, tmp_path / "scene", "--mapper-threads", threads)
    assert_user_error(outcome, f"--mapper-threads must be -1 (every core) or at least 1, got {threads}")
    assert snapshot(tmp_path) == before
