"""`bench.workflow`: planning a benchmark from Python, what `pivot bench run` calls."""

from __future__ import annotations

from pathlib import Path

import pytest

from pivot_testbed.bench.workflow import plan_benchmarks
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene


def test_a_plan_holds_the_adjusted_spec_the_runs_and_the_notes(tmp_path: Path) -> None:
    scene = example_scene(frames_per_trajectory=8)
    for trajectory in scene.trajectories:
        for frame in trajectory.frames:
            frame.poses.pop(PoseSource.TRUE)
    save_scene(scene, tmp_path / "scene")
    heard: list[str] = []
    plan = plan_benchmarks(
        "BM2",
        [tmp_path / "scene"],
        ["builtin", "oracle"],
        max_unseen_frames=5,
        holdout=0.3,
        method_options=["builtin.radius_scale=1.5"],
        on_note=heard.append,
    )
    assert plan.scene_dirs == (tmp_path / "scene",)
    assert {run.method for run in plan.runs} == {"builtin"} and {run.benchmark for run in plan.runs} == {"BM2"}
    assert list(plan.notes) == heard and any("method oracle dropped" in note for note in heard)
    assert plan.spec.method_options["builtin"]["radius_scale"] == 1.5
    assert all(b.holdout == 0.3 and b.max_unseen_frames == 5 for b in plan.spec.benchmarks.values())


def test_a_method_refusing_its_options_fails_the_plan(tmp_path: Path) -> None:
    save_scene(example_scene(frames_per_trajectory=8), tmp_path / "scene")
    with pytest.raises(ValueError, match="no_such_option"):
        plan_benchmarks("BM2", [tmp_path / "scene"], ["builtin"], method_options=["builtin.no_such_option=1"])
