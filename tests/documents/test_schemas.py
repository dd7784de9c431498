"""The published JSON Schemas: generated from the models, printed by `pivot schema --document`, and describing the
documents the writers write."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator
from typer.testing import CliRunner

from pivot_testbed.cli.main import app
from pivot_testbed.export.condition import ExportFormat
from pivot_testbed.schemas import DOCUMENTS, json_schema, schema_file_name

REPO = Path(__file__).resolve().parents[2]
SCHEMAS = REPO / "schemas"


@pytest.mark.parametrize("name", list(DOCUMENTS))
def test_the_published_schema_is_current(name: str) -> None:
    published = json.loads((SCHEMAS / schema_file_name(name)).read_text(encoding="utf-8"))
    assert published == json_schema(name), (
        f"regenerate with: pivot schema --document {name} > schemas/{name}.schema.json"
    )


def test_every_published_schema_names_a_document() -> None:
    assert sorted(p.name for p in SCHEMAS.glob("*.schema.json")) == sorted(schema_file_name(n) for n in DOCUMENTS)


@pytest.mark.parametrize("name", ["eval-cameras", "run-done"])
def test_pivot_schema_prints_the_named_document(name: str) -> None:
    result = CliRunner().invoke(app, ["schema", "--document", name])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout) == json_schema(name)


def test_pivot_schema_refuses_an_unknown_document() -> None:
    result = CliRunner().invoke(app, ["schema", "--document", "scenes"])
    assert result.exit_code == 2
    assert "unknown document 'scenes'; known: scene, " in " ".join(result.output.split())


def _valid(name: str, file: Path) -> None:
    errors = list(Draft202012Validator(json_schema(name)).iter_errors(json.loads(file.read_text())))
    assert errors == [], [e.message for e in errors]


@pytest.mark.parametrize("export_format", list(ExportFormat))
def test_an_export_s_documents_match_their_schemas(
    exports: dict[ExportFormat, Path], export_format: ExportFormat
) -> None:
    _valid("eval-cameras", exports[export_format] / "eval_cameras.json")
    _valid("export-manifest", exports[export_format] / "manifest.json")


def test_the_other_documents_match_their_schemas(ground_truth_file: Path, run_folder: Path, state_file: Path) -> None:
    _valid("ground-truth", ground_truth_file)
    _valid("run-manifest", run_folder / "manifest.json")
    _valid("run-done", run_folder / "done.json")
    _valid("process-state", state_file)
