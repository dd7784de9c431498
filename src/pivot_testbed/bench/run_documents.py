"""A benchmark run's documents: `manifest.json` (what ran, on what, with which settings) and `done.json`.

`bench.runner` writes both into the run folder, the manifest first and the done marker (the run's fingerprint)
last; `bench.report` reads the manifests. The models accept manifests written before the run record had
`label`, `eval_reference` and `pose_fit` and before `pose_refit` and `eval_alignment` were recorded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict

from pivot_testbed.bench.results import DONE_FILE, MANIFEST_FILE
from pivot_testbed.documents import read_document, write_document

SCHEMA_VERSION: Literal[1] = 1


class _Record(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RunKey(_Record):
    """Which run: `bench.plan.RunPlan.key`."""

    benchmark: str
    scene: str
    method: str
    condition: str
    eval_condition: str
    intrinsics: str
    seed: int
    label: str | None = None
    eval_reference: str | None = None
    pose_fit: str | None = None


class RunTrajectories(_Record):
    train: list[str]
    eval: list[str]


class RunScene(_Record):
    path: str
    scene_json_sha256: str


class RunManifest(_Record):
    """`manifest.json` of a run folder."""

    schema_version: Literal[1]
    run: RunKey
    trajectories: RunTrajectories
    spec: dict[str, Any]
    """The benchmark spec (`bench.spec.Spec`, as JSON)."""
    package: str
    git_commit: str | None
    scene: RunScene
    images_sha256: dict[str, str]
    """SHA-256 of each evaluation camera's ground-truth image, by camera id."""
    method: dict[str, Any]
    """`name` and the method's settings."""
    metrics: dict[str, Any]
    chamfer: dict[str, Any]
    normalization: dict[str, Any]
    export_counts: dict[str, dict[str, Any]]
    pose_refit: dict[str, Any] | None = None
    eval_alignment: dict[str, Any] | None = None
    timings: dict[str, float]
    """Seconds per step (`export_s`, `train_s`, `render_s`, `score_s`, `total_s`)."""


class RunDone(_Record):
    """`done.json`: the run finished; `fingerprint` is what its results depend on (`bench.runner.fingerprint`)."""

    fingerprint: str


def write_run_manifest(folder: Path, manifest: RunManifest) -> Path:
    return write_document(folder / MANIFEST_FILE, manifest, indent=1)


def read_run_manifest(folder: Path) -> RunManifest:
    """The manifest of the run in `folder`; a `DocumentError` names the file and the JSON path of each problem."""
    return read_document(folder / MANIFEST_FILE, RunManifest)


def write_run_done(folder: Path, fingerprint: str) -> Path:
    return write_document(folder / DONE_FILE, RunDone(fingerprint=fingerprint))


def read_run_done(folder: Path) -> RunDone:
    return read_document(folder / DONE_FILE, RunDone)
