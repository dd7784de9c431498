"""Faults of the file system and unreadable documents: exit 2, the file named, no traceback, nothing half-written."""

from __future__ import annotations

import io
import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from PIL import Image

from tests.hostile.conftest import EXPORT_ARGS, assert_user_error, pivot, pivot_process, snapshot, unwritable_folder

FIRST_IMAGE = "images/orbit_inward_low/0000.jpg"


@pytest.fixture()
def raw(tiny_dir: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(tiny_dir, tmp_path / "raw"))


# --- Outputs that cannot be written -------------------------------------------------------------------------


def _export_into(scene: Path, out: Path) -> list[str | Path]:
    return ["export", scene, out, *EXPORT_ARGS]


UNWRITABLE: dict[str, Callable[[Path, Path, Path], list[str | Path]]] = {
    "process": lambda raw, scene, out: ["process", raw, out],
    "export": lambda raw, scene, out: _export_into(scene, out),
    "synth": lambda raw, scene, out: ["synth", out, "--preset", "tiny", "--workers", "1"],
}


@pytest.mark.parametrize("command", list(UNWRITABLE), ids=[f"{c}-unwritable-folder" for c in UNWRITABLE])
def test_an_output_in_a_folder_that_refuses_writes_is_a_user_error(
    command: str, tiny_dir: Path, pristine_scene: Path, tmp_path: Path
) -> None:
    parent = unwritable_folder(tmp_path)
    out = parent / "pivot-out"
    outcome = pivot(*UNWRITABLE[command](tiny_dir, pristine_scene, out))
    assert_user_error(outcome, str(parent))
    assert not out.exists()
    assert not any(p.name.startswith(".pivot-out") for p in parent.iterdir())


@pytest.mark.parametrize("command", list(UNWRITABLE), ids=[f"{c}-parent-is-a-file" for c in UNWRITABLE])
def test_an_output_below_a_regular_file_is_a_user_error(
    command: str, tiny_dir: Path, pristine_scene: Path, tmp_path: Path
) -> None:
    blocker = tmp_path / "blocker"
    blocker.write_text("a file, not a folder")
    out = blocker / "out"
    outcome = pivot(*UNWRITABLE[command](tiny_dir, pristine_scene, out))
    assert_user_error(outcome, str(blocker))
    assert blocker.read_text() == "a file, not a folder"


# --- Standard output on a full disk ---------------------------------------------------------------------------

STDOUT_COMMANDS: dict[str, Callable[[Path], list[str | Path]]] = {
    "schema": lambda scene: ["schema"],
    "info-json": lambda scene: ["info", scene, "--json"],
    "info-table": lambda scene: ["info", scene],
    "distance-json": lambda scene: ["distance", scene, "--json"],
}


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
@pytest.mark.parametrize("command", list(STDOUT_COMMANDS), ids=list(STDOUT_COMMANDS))
def test_standard_output_on_a_full_disk_is_a_user_error(command: str, pristine_scene: Path) -> None:
    with open("/dev/full", "w") as full:
        done = pivot_process(*STDOUT_COMMANDS[command](pristine_scene), stdout=full.fileno())
    assert done.returncode == 2, done.stderr
    assert "error: standard output: No space left on device" in done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr


def test_standard_output_on_a_closed_pipe_is_a_user_error(pristine_scene: Path) -> None:
    read_end, write_end = os.pipe()
    os.close(read_end)  # nobody reads: every write is EPIPE
    try:
        done = pivot_process("info", pristine_scene, "--json", stdout=write_end)
    finally:
        os.close(write_end)
    assert done.returncode == 2, done.stderr
    assert "error: standard output: Broken pipe" in done.stderr
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr


# --- Images that cannot be decoded ----------------------------------------------------------------------------


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _truncated_png(path: Path) -> None:
    buffer = io.BytesIO()
    Image.open(path).save(buffer, format="PNG")
    path.write_bytes(buffer.getvalue()[: len(buffer.getvalue()) // 2])


BROKEN_IMAGES: dict[str, tuple[Callable[[Path], object], tuple[str, ...]]] = {
    "truncated-jpeg-downscale": (_truncate, ("--downscale", "2")),
    "truncated-png-downscale": (_truncated_png, ("--downscale", "2")),
    "empty-file": (lambda path: path.write_bytes(b""), ()),
    "text-file": (lambda path: path.write_text("not an image"), ()),
    "random-bytes": (lambda path: path.write_bytes(os.urandom(4096)), ()),
    "header-only-jpeg": (lambda path: path.write_bytes(path.read_bytes()[:200]), ("--downscale", "2")),
}


@pytest.mark.parametrize("case", list(BROKEN_IMAGES), ids=list(BROKEN_IMAGES))
def test_an_image_that_cannot_be_decoded_is_named(case: str, scene_copy: Path, tmp_path: Path) -> None:
    breaker, flags = BROKEN_IMAGES[case]
    breaker(scene_copy / FIRST_IMAGE)
    outcome = pivot("export", scene_copy, tmp_path / "out", *EXPORT_ARGS, *flags)
    assert_user_error(outcome, str(scene_copy / FIRST_IMAGE))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene"]  # no export, no staging folder left


# --- Documents that are not JSON ------------------------------------------------------------------------------


def _deep(depth: int, opener: str = "[", closer: str = "]") -> str:
    return opener * depth + closer * depth


def _scene_text(scene: Path) -> str:
    return (scene / "scene.json").read_text()


SCENE_DOCUMENTS: dict[str, tuple[Callable[[Path], bytes], str]] = {
    "latin-1": (lambda s: _scene_text(s).replace('"name": "', '"name": "caf\u00e9 ', 1).encode("latin-1"), "not UTF-8"),
    "utf-16": (lambda s: _scene_text(s).encode("utf-16"), "not UTF-8"),
    "random-bytes": (lambda s: bytes(range(128, 256)) * 4, "not UTF-8"),
    "nested-100000-arrays": (lambda s: _deep(100_000).encode(), "nested too deeply"),
    "nested-100000-objects": (
        lambda s: ('{"a":' * 100_000 + "1" + "}" * 100_000).encode(),
        "nested too deeply",
    ),
    "nested-in-a-field": (
        lambda s: _scene_text(s).replace('"provenance": {', '"provenance": {"x": ' + _deep(100_000) + ",", 1).encode(),
        "nested too deeply",
    ),
    "empty": (lambda s: b"", "not valid JSON"),
    "truncated": (lambda s: _scene_text(s)[:500].encode(), "not valid JSON"),
    "utf-8-bom": (lambda s: b"\xef\xbb\xbf" + _scene_text(s).encode(), "not valid JSON"),
    "nul-bytes": (lambda s: b"\x00" * 64, "not valid JSON"),
    "top-level-list": (lambda s: b"[]", "expected a JSON object"),
    "top-level-string": (lambda s: b'"scene"', "expected a JSON object"),
    "nan-in-a-pose": (
        lambda s: json.dumps(_with_position(s, float("nan"))).encode(),
        "$.trajectories[0].frames[0].poses",
    ),
    "huge-number-in-a-pose": (
        lambda s: json.dumps(_with_position(s, 12345.678)).replace("12345.678", "1e999", 1).encode(),
        "$.trajectories[0].frames[0].poses",
    ),
}


def _with_position(scene: Path, x: float) -> dict:
    document = json.loads(_scene_text(scene))
    pose = next(iter(document["trajectories"][0]["frames"][0]["poses"].values()))
    pose["world_from_cam"][0][3] = x
    pose["world_from_cam"][1][3] = 1.0
    pose["world_from_cam"][2][3] = 0.0
    return document


@pytest.mark.parametrize("case", list(SCENE_DOCUMENTS), ids=list(SCENE_DOCUMENTS))
def test_a_scene_file_that_is_not_a_scene_document_names_the_file(case: str, scene_copy: Path, tmp_path: Path) -> None:
    make, message = SCENE_DOCUMENTS[case]
    file = scene_copy / "scene.json"
    file.write_bytes(make(scene_copy))
    for args in (["info", scene_copy], ["distance", scene_copy, "--json"], _export_into(scene_copy, tmp_path / "o")):
        assert_user_error(pivot(*args), str(file), message)
    assert not (tmp_path / "o").exists()


def _dangling_scene_file(scene: Path) -> None:
    (scene / "scene.json").unlink()
    (scene / "scene.json").symlink_to("gone")


def _folder_as_scene_file(scene: Path) -> None:
    (scene / "scene.json").unlink()
    (scene / "scene.json").mkdir()


UNREADABLE_SCENES: dict[str, Callable[[Path], None]] = {
    "scene-json-is-a-dangling-symlink": _dangling_scene_file,
    "scene-json-is-a-folder": _folder_as_scene_file,
    "scene-json-missing": lambda s: (s / "scene.json").unlink(),
}


@pytest.mark.parametrize("case", list(UNREADABLE_SCENES), ids=list(UNREADABLE_SCENES))
def test_a_scene_file_that_cannot_be_read_names_the_file(case: str, scene_copy: Path) -> None:
    UNREADABLE_SCENES[case](scene_copy)
    assert_user_error(pivot("info", scene_copy), str(scene_copy / "scene.json"))


@pytest.mark.skipif(os.geteuid() == 0, reason="as root, chmod 000 does not stop reading")
def test_a_scene_file_without_read_permission_names_the_file(scene_copy: Path) -> None:
    (scene_copy / "scene.json").chmod(0)
    assert_user_error(pivot("info", scene_copy), str(scene_copy / "scene.json"), "Permission denied")


def _truth(tiny_dir: Path) -> dict:
    return json.loads((tiny_dir / "ground_truth.json").read_text())


def _truth_without(tiny_dir: Path, key: str) -> bytes:
    document = _truth(tiny_dir)
    del document[key]
    return json.dumps(document).encode()


GROUND_TRUTHS: dict[str, tuple[Callable[[Path], bytes], str]] = {
    "not-json": (lambda t: b"{ not json", "not valid JSON"),
    "latin-1": (lambda t: '{"kind": "caf\u00e9"}'.encode("latin-1"), "not UTF-8"),
    "nested-100000": (lambda t: _deep(100_000).encode(), "nested too deeply"),
    "top-level-list": (lambda t: b"[1, 2]", "$: expected a JSON object (not a PIVOT synthetic ground truth)"),
    "wrong-kind": (
        lambda t: json.dumps({**_truth(t), "kind": "other"}).encode(),
        "$.kind: expected 'pivot-synth-ground-truth', got 'other'",
    ),
    "wrong-version": (
        lambda t: json.dumps({**_truth(t), "schema_version": 99}).encode(),
        "$.schema_version: expected 1, got 99",
    ),
    "missing-cameras": (lambda t: _truth_without(t, "cameras"), "$.cameras: Field required"),
    "missing-origin": (lambda t: _truth_without(t, "origin"), "$.origin: Field required"),
    "trajectories-not-a-list": (
        lambda t: json.dumps({**_truth(t), "trajectories": 3}).encode(),
        "$.trajectories: Input should be a valid list",
    ),
    "bad-intrinsics": (
        lambda t: json.dumps(
            {**_truth(t), "cameras": {k: {"true": {}, "calibrated": {}} for k in _truth(t)["cameras"]}}
        ).encode(),
        ".true.model: Field required",
    ),
}


@pytest.mark.parametrize("case", list(GROUND_TRUTHS), ids=list(GROUND_TRUTHS))
def test_a_malformed_ground_truth_names_the_file(
    case: str, tiny_dir: Path, pristine_scene: Path, tmp_path: Path
) -> None:
    make, message = GROUND_TRUTHS[case]
    file = tmp_path / "ground_truth.json"
    file.write_bytes(make(tiny_dir))
    assert_user_error(pivot("info", pristine_scene, "--ground-truth", file), str(file), message)


def test_a_ground_truth_folder_without_the_file_names_it(pristine_scene: Path, tmp_path: Path) -> None:
    assert_user_error(
        pivot("info", pristine_scene, "--ground-truth", tmp_path), str(tmp_path / "ground_truth.json"), "not found"
    )


NORMALIZATIONS: dict[str, tuple[bytes, str]] = {
    "not-json": (b"{,}", "not valid JSON"),
    "latin-1": ('{"normalization": "\u00e9"}'.encode("latin-1"), "not UTF-8"),
    "nested-100000": (('{"a":' * 100_000 + "1" + "}" * 100_000).encode(), "nested too deeply"),
    "deep-arrays": (_deep(100_000).encode(), "nested too deeply"),
    "top-level-list": (b"[]", "no normalization record"),
    "record-not-an-object": (b'{"normalization": 3}', "no normalization record"),
}


@pytest.mark.parametrize("case", list(NORMALIZATIONS), ids=list(NORMALIZATIONS))
def test_a_malformed_normalization_file_names_the_file(case: str, pristine_scene: Path, tmp_path: Path) -> None:
    data, message = NORMALIZATIONS[case]
    file = tmp_path / "manifest.json"
    file.write_bytes(data)
    outcome = pivot("export", pristine_scene, tmp_path / "out", *EXPORT_ARGS, "--normalization", file)
    assert_user_error(outcome, str(file), message)
    assert not (tmp_path / "out").exists()


EVAL_CAMERA_FILES: dict[str, tuple[bytes, str]] = {
    "latin-1": ('{"cameras": ["\u00e9"]}'.encode("latin-1"), "not UTF-8"),
    "nested-100000": (('{"cameras": ' + _deep(100_000) + "}").encode(), "nested too deeply"),
    "not-json": (b"cameras", "not valid JSON"),
}


@pytest.mark.parametrize("case", list(EVAL_CAMERA_FILES), ids=list(EVAL_CAMERA_FILES))
def test_malformed_evaluation_cameras_name_the_file(case: str, tmp_path: Path) -> None:
    data, message = EVAL_CAMERA_FILES[case]
    export = tmp_path / "export"
    export.mkdir()
    (export / "eval_cameras.json").write_bytes(data)
    (tmp_path / "renders").mkdir()
    before = snapshot(tmp_path)
    outcome = pivot("bench", "score", export, tmp_path / "renders", "-o", tmp_path / "scores.parquet")
    assert_user_error(outcome, str(export / "eval_cameras.json"), message)
    assert snapshot(tmp_path) == before
