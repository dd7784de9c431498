"""The nerfstudio plugin's reader of `eval_cameras.json`: its copy of the schema is the published one, and it takes
an export's file and refuses a malformed one with the file and JSON path, as pivot's own reader does.

The plugin runs in nerfstudio's environment; its `eval_cameras` module needs only `jsonschema`, so it is loaded
here from its file.
"""

from __future__ import annotations

import copy
import importlib.util
import json
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from pivot_testbed.bench.methods.protocol import EvalCamerasError, read_eval_cameras
from pivot_testbed.export.condition import ExportFormat

REPO = Path(__file__).resolve().parents[2]
PLUGIN_MODULE = REPO / "plugins" / "pivot_nerfstudio" / "src" / "pivot_nerfstudio" / "eval_cameras.py"


@pytest.fixture(scope="module")
def plugin() -> ModuleType:
    spec = importlib.util.spec_from_file_location("pivot_nerfstudio_eval_cameras", PLUGIN_MODULE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_plugin_carries_the_published_schema(plugin: ModuleType) -> None:
    assert plugin.SCHEMA_FILE.read_bytes() == (REPO / "schemas" / "eval-cameras.schema.json").read_bytes()


def test_the_plugin_reads_an_export_s_cameras(plugin: ModuleType, exports: dict[ExportFormat, Path]) -> None:
    export = exports[ExportFormat.NERFSTUDIO]
    document = plugin.read_eval_cameras_document(export)
    assert [c["id"] for c in document["cameras"]] == [c.id for c in read_eval_cameras(export)]


BROKEN: dict[str, tuple[Any, str]] = {
    "id-dotdot": (lambda c: c.update(id="../escape/1"), "$.cameras[0].id: '../escape/1' does not match"),
    "image-absolute": (lambda c: c.update(image="/etc/passwd"), "$.cameras[0].image: "),
    "no-pose": (lambda c: c.pop("transform_matrix"), "$.cameras[0]: 'transform_matrix' is a required property"),
    "pose-rows": (lambda c: c["transform_matrix"].pop(), "$.cameras[0].transform_matrix: "),
    "model": (lambda c: c["intrinsics"].update(model="BROWN"), "$.cameras[0].intrinsics.model: 'BROWN' is not one of"),
    "width": (lambda c: c["intrinsics"].update(width="wide"), "$.cameras[0].intrinsics.width: 'wide' is not of type"),
}


@pytest.mark.parametrize("case", list(BROKEN))
def test_the_plugin_and_pivot_refuse_a_broken_camera(
    case: str, plugin: ModuleType, exports: dict[ExportFormat, Path], tmp_path: Path
) -> None:
    change, expected = BROKEN[case]
    document = json.loads((exports[ExportFormat.NERFSTUDIO] / "eval_cameras.json").read_text())
    broken = copy.deepcopy(document)
    change(broken["cameras"][0])
    file = tmp_path / "eval_cameras.json"
    file.write_text(json.dumps(broken))
    with pytest.raises(plugin.EvalCamerasError) as raised:
        plugin.read_eval_cameras_document(tmp_path)
    assert str(raised.value).startswith(f"{file}: ") and expected in str(raised.value), str(raised.value)
    with pytest.raises(EvalCamerasError, match=r"\$\.cameras\[0\]"):
        read_eval_cameras(tmp_path)


@pytest.mark.parametrize(("content", "expected"), [(b"{", "not valid JSON"), (b'"\xe9"', "not UTF-8 text")])
def test_the_plugin_names_a_file_that_is_no_json_text(
    plugin: ModuleType, tmp_path: Path, content: bytes, expected: str
) -> None:
    (tmp_path / "eval_cameras.json").write_bytes(content)
    with pytest.raises(plugin.EvalCamerasError, match=rf"eval_cameras\.json: 1 problem:\n  {expected}"):
        plugin.read_eval_cameras_document(tmp_path)
