"""Real documents written by their writers: two exports of the example scene, a planned synthetic capture's ground
truth, a run folder's manifest and done marker, a process state."""

from __future__ import annotations

from pathlib import Path

import pytest

from pivot_testbed.bench.run_documents import (
    RunKey,
    RunManifest,
    RunScene,
    RunTrajectories,
    write_run_done,
    write_run_manifest,
)
from pivot_testbed.documents import write_document
from pivot_testbed.export.api import export_scene
from pivot_testbed.export.condition import ExportCondition, ExportFormat, ExportOptions
from pivot_testbed.process.pipeline import ProcessState, Stage
from pivot_testbed.scene.example import example_scene
from pivot_testbed.synth.capture import plan_capture
from pivot_testbed.synth.ground_truth import GROUND_TRUTH_NAME, ground_truth_document
from pivot_testbed.synth.presets import SynthConfig, get_preset
from tests.export.scenes import FRAMES, write_scene


@pytest.fixture(scope="session")
def exports(tmp_path_factory: pytest.TempPathFactory) -> dict[ExportFormat, Path]:
    """A COLMAP and a nerfstudio export (MM poses, true intrinsics, one downscale) of the example scene."""
    root = tmp_path_factory.mktemp("documents")
    scene_dir = write_scene(root / "scene", example_scene(frames_per_trajectory=FRAMES))
    out = {}
    for export_format in ExportFormat:
        options = ExportOptions(export_format, ExportCondition.parse("MM", "true"), downscales=(2,))
        out[export_format] = export_scene(scene_dir, root / export_format.value, options).out
    return out


@pytest.fixture(scope="session")
def ground_truth_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ground truth of the tiny preset's capture as `pivot synth` writes it (planned, not rendered)."""
    from pivot_testbed.documents import dump_document

    file = tmp_path_factory.mktemp("truth") / GROUND_TRUTH_NAME
    document = ground_truth_document(plan_capture(SynthConfig(get_preset("tiny"), seed=0)))
    file.write_text(dump_document(document, GROUND_TRUTH_NAME, indent=1), encoding="utf-8")
    return file


def run_manifest() -> RunManifest:
    """A run manifest with every field the runner writes."""
    return RunManifest(
        schema_version=1,
        run=RunKey(
            benchmark="BM2",
            scene="example",
            method="oracle",
            condition="MM",
            eval_condition="MM",
            intrinsics="true",
            seed=0,
            label="MM-true",
            eval_reference=None,
            pose_fit="matched",
        ),
        trajectories=RunTrajectories(train=["orbit_inward_low"], eval=["orbit_outward_low"]),
        spec={"schema_version": 1, "name": "example", "min_paired_frames": 3},
        package="pivot-testbed 0.1.0",
        git_commit=None,
        scene=RunScene(path="/scenes/example", scene_json_sha256="0" * 64),
        images_sha256={"orbit_outward_low/0000": "1" * 64},
        method={"name": "oracle", "implementation_version": 2, "sensor_noise": False},
        metrics={"lpips": "alex"},
        chamfer={"scale_t_m": 12.5},
        normalization={"scale": 0.25},
        export_counts={"orbit_inward_low": {"frames": 8, "train": 6}},
        pose_refit=None,
        eval_alignment=None,
        timings={"export_s": 0.5, "total_s": 1.25},
    )


@pytest.fixture()
def run_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "run"
    write_run_manifest(folder, run_manifest())
    write_run_done(folder, "f" * 64)
    return folder


@pytest.fixture()
def state_file(tmp_path: Path) -> Path:
    return write_document(
        tmp_path / ".pivot" / "state.json", ProcessState(fingerprint="a" * 64, completed=[Stage.FRAMES, Stage.SFM])
    )
