"""Every document's reader: a written file reads back to the same bytes; a malformed one is refused with the file and
the JSON path of the problem; files of earlier versions still read."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from pydantic import BaseModel

from pivot_testbed.bench.methods.protocol import EvalCamerasError, read_eval_cameras
from pivot_testbed.bench.run_documents import read_run_done, read_run_manifest, write_run_manifest
from pivot_testbed.documents import DocumentError, dump_document, read_document
from pivot_testbed.export.condition import ExportFormat
from pivot_testbed.export.eval_cameras import EvalCamerasDocument
from pivot_testbed.export.manifest import read_manifest
from pivot_testbed.process.pipeline import ProcessState
from pivot_testbed.synth.ground_truth import read_ground_truth
from tests.documents.conftest import run_manifest


@dataclass(frozen=True)
class Case:
    file: Callable[[pytest.FixtureRequest], Path]
    """The written document (from the fixtures)."""
    read: Callable[[Path], Any]
    """The project's reader, given the file."""
    model: Callable[[Path], BaseModel]
    """The reader's validated model of the file."""
    indent: int | None
    missing: tuple[str | int, ...]
    """A required field, deleted in the malformed file."""
    mistyped: tuple[tuple[str | int, ...], Any]
    """A field and a value of the wrong type."""


def _export_file(name: str, export_format: ExportFormat = ExportFormat.COLMAP) -> Callable[..., Path]:
    return lambda request: request.getfixturevalue("exports")[export_format] / name


CASES = {
    "eval-cameras": Case(
        _export_file("eval_cameras.json"),
        lambda file: read_eval_cameras(file.parent),
        lambda file: read_document(file, EvalCamerasDocument),
        1,
        ("cameras", 0, "intrinsics", "width"),
        (("cameras", 0, "fell_back"), "sometimes"),
    ),
    "export-manifest": Case(
        _export_file("manifest.json"),
        lambda file: read_manifest(file.parent),
        lambda file: read_manifest(file.parent),
        1,
        ("scene", "scene_json_sha256"),
        (("frames", 0, "split"), 3),
    ),
    "export-manifest-nerfstudio": Case(
        _export_file("manifest.json", ExportFormat.NERFSTUDIO),
        lambda file: read_manifest(file.parent),
        lambda file: read_manifest(file.parent),
        1,
        ("nerfstudio", "dataparser_flags"),
        (("intrinsics",), []),
    ),
    "ground-truth": Case(
        lambda request: request.getfixturevalue("ground_truth_file"),
        read_ground_truth,
        lambda file: read_ground_truth(file).document,
        1,
        ("trajectories", 0, "frames", 0, "world_from_cam"),
        (("generator", "seed"), "zero"),
    ),
    "run-manifest": Case(
        lambda request: request.getfixturevalue("run_folder") / "manifest.json",
        lambda file: read_run_manifest(file.parent),
        lambda file: read_run_manifest(file.parent),
        1,
        ("run", "benchmark"),
        (("images_sha256",), ["a"]),
    ),
    "run-done": Case(
        lambda request: request.getfixturevalue("run_folder") / "done.json",
        lambda file: read_run_done(file.parent),
        lambda file: read_run_done(file.parent),
        None,
        ("fingerprint",),
        (("fingerprint",), 3),
    ),
    "process-state": Case(
        lambda request: request.getfixturevalue("state_file"),
        lambda file: read_document(file, ProcessState),
        lambda file: read_document(file, ProcessState),
        None,
        ("completed",),
        (("completed", 1), "colmap"),
    ),
}


def _json_path(loc: tuple[str | int, ...]) -> str:
    return "$" + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc)


def _edited(document: Any, loc: tuple[str | int, ...], value: Any = None, delete: bool = False) -> Any:
    parent = document
    for part in loc[:-1]:
        parent = parent[part]
    if delete:
        del parent[loc[-1]]
    else:
        parent[loc[-1]] = value
    return document


def _malformed_copy(tmp_path: Path, file: Path, content: bytes) -> Path:
    """`content` under the document's own name in a folder of its own (folder readers find it there)."""
    folder = tmp_path / "malformed"
    folder.mkdir(exist_ok=True)
    (folder / file.name).write_bytes(content)
    return folder / file.name


@pytest.mark.parametrize("name", list(CASES))
def test_a_written_document_reads_back_to_the_same_bytes(name: str, request: pytest.FixtureRequest) -> None:
    case = CASES[name]
    file = case.file(request)
    case.read(file)
    assert dump_document(case.model(file), str(file), case.indent) == file.read_text(encoding="utf-8")


_NAMED = r"( \((camera|trajectory) '[^']+'\))?"
"""What a reader adds after a JSON path inside a camera or a trajectory."""
MALFORMED: dict[str, Callable[[Case, bytes], tuple[bytes, str]]] = {
    "not-json": lambda case, text: (text[: len(text) // 2], "1 problem:\n  not valid JSON: "),
    "not-utf8": lambda case, text: (text.replace(b'"', "\u00e9".encode("latin-1"), 1), "1 problem:\n  not UTF-8 text"),
    "not-an-object": lambda case, text: (b"[1, 2]\n", re.escape("1 problem:\n  $: expected a JSON object")),
    "missing-field": lambda case, text: (
        json.dumps(_edited(json.loads(text), case.missing, delete=True)).encode(),
        re.escape(_json_path(case.missing)) + _NAMED + ": Field required",
    ),
    "wrong-type": lambda case, text: (
        json.dumps(_edited(json.loads(text), *case.mistyped)).encode(),
        re.escape(_json_path(case.mistyped[0])) + _NAMED + r": \w",
    ),
}


@pytest.mark.parametrize("malformation", list(MALFORMED))
@pytest.mark.parametrize("name", list(CASES))
def test_a_malformed_document_is_refused_with_the_file_and_json_path(
    name: str, malformation: str, request: pytest.FixtureRequest, tmp_path: Path
) -> None:
    case = CASES[name]
    content, expected = MALFORMED[malformation](case, case.file(request).read_bytes())
    file = _malformed_copy(tmp_path, case.file(request), content)
    with pytest.raises(DocumentError) as raised:
        case.read(file)
    message = str(raised.value)
    assert message.startswith(f"{file}: "), message
    assert re.search(expected, message), message


def test_the_eval_cameras_error_is_the_document_error(tmp_path: Path) -> None:
    with pytest.raises(EvalCamerasError, match=r"eval_cameras\.json: 1 problem:\n  evaluation cameras not found"):
        read_eval_cameras(tmp_path)


def test_an_export_manifest_of_an_earlier_version_reads(request: pytest.FixtureRequest, tmp_path: Path) -> None:
    """Before the evaluation budget, evaluation intrinsics, the pose refit and the evaluation alignment."""
    document = json.loads(CASES["export-manifest"].file(request).read_text())
    for key in ("pose_refit", "eval_alignment", "eval_intrinsics"):
        del document[key]
    del document["split"]["max_unseen_frames"]
    file = _malformed_copy(tmp_path, Path("manifest.json"), json.dumps(document).encode())
    manifest = read_manifest(file.parent)
    assert manifest.pose_refit is None and manifest.eval_intrinsics == {} and manifest.split.max_unseen_frames is None


def test_a_run_manifest_of_an_earlier_version_reads(run_folder: Path) -> None:
    """Before the run record had a label, an evaluation reference and a pose fit (and the pose refit was recorded)."""
    document = json.loads((run_folder / "manifest.json").read_text())
    for key in ("label", "eval_reference", "pose_fit"):
        del document["run"][key]
    for key in ("pose_refit", "eval_alignment"):
        del document[key]
    (run_folder / "manifest.json").write_text(json.dumps(document))
    manifest = read_run_manifest(run_folder)
    assert manifest.run.label is None and manifest.run.model_dump(exclude_unset=True) == document["run"]


def test_a_writer_refuses_a_non_finite_number_by_its_json_path(tmp_path: Path) -> None:
    manifest = run_manifest()
    manifest.timings["train_s"] = math.nan
    with pytest.raises(ValueError, match=r"not written: \$\.timings\.train_s \(nan\) is not a finite number"):
        write_run_manifest(tmp_path, manifest)
    assert not (tmp_path / "manifest.json").exists()
