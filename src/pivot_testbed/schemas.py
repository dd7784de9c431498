"""The JSON documents the project writes, by name, and their JSON Schemas (`schemas/<name>.schema.json`).

Each model lives in the package that writes the document; this catalogue only names them (as import
strings, so printing one schema imports only its owner). `docs/documents.md` has the table.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel

from pivot_testbed.documents import document_json_schema


@dataclass(frozen=True)
class Document:
    model: str
    """`package.module:Model`: the pydantic model that writes and reads the document."""
    file: str
    """Where the document is written."""

    def load_model(self) -> type[BaseModel]:
        module, _, name = self.model.partition(":")
        model: type[BaseModel] = getattr(importlib.import_module(module), name)
        return model


DOCUMENTS = {
    "scene": Document("pivot_testbed.scene.model:Scene", "<scene>/scene.json, <scene>/.pivot/<stage>.json"),
    "process-state": Document("pivot_testbed.process.pipeline:ProcessState", "<scene>/.pivot/state.json"),
    "ground-truth": Document("pivot_testbed.synth.ground_truth:GroundTruthDocument", "<capture>/ground_truth.json"),
    "eval-cameras": Document("pivot_testbed.export.eval_cameras:EvalCamerasDocument", "<export>/eval_cameras.json"),
    "export-manifest": Document("pivot_testbed.export.manifest:ExportManifest", "<export>/manifest.json"),
    "run-spec": Document("pivot_testbed.bench.spec:Spec", "<runs>/spec.json"),
    "run-manifest": Document("pivot_testbed.bench.run_documents:RunManifest", "<run>/manifest.json"),
    "run-done": Document("pivot_testbed.bench.run_documents:RunDone", "<run>/done.json"),
}
"""Document name -> its model and file; `schemas/<name>.schema.json` is the model's published JSON Schema."""


def schema_file_name(name: str) -> str:
    return f"{name}.schema.json"


def json_schema(name: str) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the document `name` (a key of `DOCUMENTS`)."""
    if name not in DOCUMENTS:
        raise ValueError(f"unknown document {name!r}; known: {', '.join(DOCUMENTS)}")
    return document_json_schema(DOCUMENTS[name].load_model())
