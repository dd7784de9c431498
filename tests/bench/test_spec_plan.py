"""Benchmark specs: presets, user TOML, and their resolution against the trajectories a scene has."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pivot_testbed.bench.plan import resolve
from pivot_testbed.bench.runner import SPEC_FILE, claim_run_root
from pivot_testbed.bench.spec import load_spec, parse_method_option, parse_spec, preset_spec
from pivot_testbed.cli.main import app
from pivot_testbed.export.condition import PoseFit
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene


def test_presets_follow_pivot_v1() -> None:
    spec = preset_spec()
    assert list(spec.benchmarks) == ["BM1", "BM2", "BM3"]
    bm2 = spec.benchmarks["BM2"].conditions
    assert [c.poses for c in bm2 if not c.eval_at_reference] == ["OO", "OM", "MO", "MM", "TT"]
    assert [c.label for c in bm2 if c.eval_at_reference] == [
        "OO-evalref-optimized", "OM-evalref-optimized", "MO-evalref-optimized", "MM-evalref-optimized",
    ]  # fmt: skip
    bm3 = spec.benchmarks["BM3"].conditions
    assert [c.intrinsics.value for c in bm3] == ["optimized", "calibrated", "true"]
    assert all(c.pose_fit is PoseFit.MATCHED for c in bm3)  # matched pairs by default; "reused" is PIVOT v1's
    assert list(load_spec("BM2").benchmarks) == ["BM2"]


def test_resolution_on_a_scene_with_truth() -> None:
    scene = example_scene(frames_per_trajectory=8)
    resolved = resolve(preset_spec(), scene, Path("unused"))
    bm1 = [r for r in resolved.runs if r.benchmark == "BM1"]
    assert bm1[0].train == ("orbit_inward_low", "orbit_inward_mid", "traversal_forward_low")
    assert bm1[0].eval == ("orbit_outward_low",)
    bm2 = [r for r in resolved.runs if r.benchmark == "BM2"]
    assert [r.condition.label for r in bm2] == [
        "OO-optimized", "OM-optimized", "MO-optimized", "MM-optimized", "TT-true",
        "OO-evalref-optimized", "OM-evalref-optimized", "MO-evalref-optimized", "MM-evalref-optimized",
    ]  # fmt: skip
    assert {r.eval_reference for r in bm2} == {None, "TT-true"}  # a synthetic scene's reference: the true camera
    assert {r.key["eval_condition"] for r in bm2 if r.eval_reference} == {"ref"}
    assert any("traversal_left_low" in note for note in resolved.notes)  # absent trajectories are said


def test_conditions_needing_absent_sources_are_dropped_and_said() -> None:
    scene = example_scene(frames_per_trajectory=8)
    for trajectory in scene.trajectories:
        trajectory.intrinsics.pop(IntrinsicsSource.TRUE)
        for frame in trajectory.frames:
            frame.poses.pop(PoseSource.TRUE)
    resolved = resolve(preset_spec(), scene, Path("unused"))
    labels = {(r.benchmark, r.condition.label) for r in resolved.runs}
    assert ("BM2", "TT-true") not in labels and ("BM3", "OO-true") not in labels
    assert any("TT-true dropped: the scene has no true poses" in n for n in resolved.notes)
    assert any("OO-true dropped: the scene has no true intrinsics" in n for n in resolved.notes)


def test_a_real_scene_is_evaluated_at_its_optimized_cameras_and_needs_a_model_for_matched_poses() -> None:
    scene = example_scene(frames_per_trajectory=8)
    for trajectory in scene.trajectories:
        for frame in trajectory.frames:
            frame.poses.pop(PoseSource.TRUE)
    resolved = resolve(preset_spec(), scene, Path("unused"))
    reference = [r for r in resolved.runs if r.condition.eval_at_reference]
    labels = [r.condition.label for r in reference]
    assert labels == ["OM-evalref-optimized", "MO-evalref-optimized", "MM-evalref-optimized"]
    assert {r.eval_reference for r in reference} == {"OO-optimized"}
    own = "BM2: condition OO-evalref-optimized dropped: the reference evaluation camera (OO-optimized) is its own"
    assert own in resolved.notes
    assert any(  # the example scene records no COLMAP model to refit from
        n.startswith("BM3: condition OO-calibrated dropped: optimized poses matched to the calibrated intrinsics need")
        for n in resolved.notes
    )
    reused = parse_spec(
        'name = "v1"\n[benchmarks.BM3]\ntrain = ["orbit_inward_*"]\n'
        'conditions = [{ poses = "OO", intrinsics = "calibrated", pose_fit = "reused" }]\n',
        "v1.toml",
    )
    [run] = resolve(reused, scene, Path("unused")).runs
    assert run.condition.label == "OO-reused-calibrated" and run.key["pose_fit"] == "reused"
    with pytest.raises(ValueError, match="eval_at_reference is BM2's view of a pose condition"):
        parse_spec(
            'name = "x"\n[benchmarks.B]\ntrain = ["a"]\nconditions = [{ poses = "OO", intrinsics = "true", '
            "eval_at_reference = true }]\n",
            "x.toml",
        )


def test_the_oracle_runs_on_synthetic_scenes_only_and_is_dropped_elsewhere_with_a_note() -> None:
    scene = example_scene(frames_per_trajectory=8)
    synthetic = resolve(preset_spec(), scene, Path("unused"), ["builtin", "oracle"])
    assert {r.method for r in synthetic.runs} == {"builtin", "oracle"}
    for trajectory in scene.trajectories:
        for frame in trajectory.frames:
            frame.poses.pop(PoseSource.TRUE)
    real = resolve(preset_spec(), scene, Path("unused"), ["builtin", "oracle"])
    assert {r.method for r in real.runs} == {"builtin"}
    assert "method oracle dropped on scene 'example': it needs a synthetic scene's ground truth" in real.notes


def test_a_command_left_with_nothing_to_run_says_so_and_writes_nothing(tmp_path: Path) -> None:
    scene = example_scene(frames_per_trajectory=4)
    for trajectory in scene.trajectories:
        for frame in trajectory.frames:
            frame.poses.pop(PoseSource.TRUE)
    save_scene(scene, tmp_path / "scene")
    out = tmp_path / "runs"
    command = ["bench", "run", "BM2", "--scene", str(tmp_path / "scene"), "--method", "oracle", "--out", str(out)]
    result = CliRunner().invoke(app, command)
    assert result.exit_code == 2, result.output
    assert "method oracle dropped" in result.output and "nothing to run" in result.output
    assert not out.exists()


def test_spec_naming_no_present_trajectory_is_an_error(tmp_path: Path) -> None:
    spec = parse_spec('name = "x"\n[benchmarks.B]\ntrain = ["nowhere_*"]\nconditions = [{ poses = "OO" }]\n', "inline")
    with pytest.raises(ValueError, match=r"B: none of the training trajectories \['nowhere_\*'\] is in scene"):
        resolve(spec, example_scene(frames_per_trajectory=4), tmp_path)


NAMED = """
name = "named"{policy}
[benchmarks.B]
train = ["orbit_inward_low", "orbit_inward_hgh"]
eval = ["orbit_outward_low", "nowhere_*"]
conditions = [{{ poses = "OO" }}]
"""


def test_a_spec_naming_an_absent_trajectory_is_an_error_naming_it_and_the_scene() -> None:
    scene = example_scene(frames_per_trajectory=4)
    with pytest.raises(ValueError) as error:
        resolve(parse_spec(NAMED.format(policy=""), "named.toml"), scene, Path("unused"))
    message = str(error.value)
    assert "spec 'named', B: orbit_inward_hgh not in scene 'example'" in message
    assert "orbit_inward_mid" in message and 'absent_trajectories = "drop"' in message  # what it has, the way out
    assert "nowhere_*" not in message  # a wildcard matching nothing is no error


def test_a_spec_that_allows_it_drops_the_absent_trajectory_and_says_so() -> None:
    spec = parse_spec(NAMED.format(policy='\nabsent_trajectories = "drop"'), "named.toml")
    resolved = resolve(spec, example_scene(frames_per_trajectory=4), Path("unused"))
    assert resolved.runs[0].train == ("orbit_inward_low",) and resolved.runs[0].eval == ("orbit_outward_low",)
    assert any("orbit_inward_hgh" in note for note in resolved.notes)
    with pytest.raises(ValueError, match="absent_trajectories"):
        parse_spec(NAMED.format(policy='\nabsent_trajectories = "ignore"'), "named.toml")


def test_bench_run_refuses_an_absent_trajectory_before_writing(tmp_path: Path) -> None:
    save_scene(example_scene(frames_per_trajectory=4), tmp_path / "scene")
    (tmp_path / "named.toml").write_text(NAMED.format(policy=""))
    out = tmp_path / "runs"
    command = ["bench", "run", str(tmp_path / "named.toml"), "--scene", str(tmp_path / "scene"), "--out", str(out)]
    result = CliRunner().invoke(app, command)
    assert result.exit_code == 2, result.output
    assert "orbit_inward_hgh not in scene 'example'" in " ".join(result.output.split())
    assert not out.exists()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name = ", "not valid TOML"),
        ('name = "x"\n[benchmarks.B]\ntrain = ["a"]\nconditions = [{ poses = "OX" }]\n', "translation then rotation"),
        ('name = "x"\n[benchmarks.B]\ntrain = ["a"]\nconditions = []\n', "conditions"),
        ('name = "x"\n[benchmarks.B]\ntrain = ["a"]\nconditions = [{ poses = "OO" }]\ncolour = 1\n', "colour"),
    ],
)
def test_bad_specs(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_spec(text, "inline.toml")


def test_missing_spec_file() -> None:
    with pytest.raises(FileNotFoundError, match="no such spec file"):
        load_spec("nowhere.toml")


def test_method_options_from_the_spec_and_the_command_line_reach_each_run() -> None:
    spec = parse_spec(
        """
name = "opts"
methods = ["builtin", "nerfacto"]
[method_options.builtin]
radius_scale = 0.8
dense = { max_width_px = 160 }
[benchmarks.BM2]
train = ["orbit_inward_*"]
conditions = [{ poses = "OO" }]
""",
        "opts.toml",
    )
    merged = spec.with_method_options(parse_method_option("builtin.dense.sources=2")).with_method_options(
        parse_method_option("nerfacto.max_num_iterations=500")
    )
    assert merged.method_options == {
        "builtin": {"radius_scale": 0.8, "dense": {"max_width_px": 160, "sources": 2}},
        "nerfacto": {"max_num_iterations": 500},
    }
    runs = resolve(merged, example_scene(frames_per_trajectory=8), Path("unused")).runs
    assert {r.method: r.method_options for r in runs} == merged.method_options
    assert parse_method_option("nerfacto.camera_optimizer=SO3xR3") == {"nerfacto": {"camera_optimizer": "SO3xR3"}}


@pytest.mark.parametrize("text", ["max_num_iterations=5", "nerfacto.=5", "nerfacto.max_num_iterations"])
def test_malformed_method_options_are_refused(text: str) -> None:
    with pytest.raises(ValueError, match=r"METHOD\.KEY=VALUE"):
        parse_method_option(text)


def test_an_unseen_budget_reaches_every_benchmark() -> None:
    spec = preset_spec().with_unseen_budget(12)
    assert {b.max_unseen_frames for b in spec.benchmarks.values()} == {12}
    assert preset_spec().benchmarks["BM1"].max_unseen_frames is None


def test_a_holdout_share_reaches_every_benchmark_and_the_preset_keeps_v1s() -> None:
    assert {b.holdout for b in preset_spec().benchmarks.values()} == {0.1}  # PIVOT v1's share
    spec = preset_spec().with_holdout(0.45)
    assert {(b.holdout, b.every) for b in spec.benchmarks.values()} == {(0.45, None)}
    for share in (0.0, 1.0, -0.2):
        with pytest.raises(ValueError, match=rf"holdout: expected a share of frames between 0 and 1 .*got {share}"):
            preset_spec().with_holdout(share)


def test_a_run_folder_is_the_same_spec_whatever_its_absent_trajectory_policy(tmp_path: Path) -> None:
    """The policy only decides whether resolution fails; a folder written before the field existed (or under
    the other policy) belongs to the same spec. Any other difference is another spec."""
    spec = parse_spec(NAMED.format(policy=""), "named.toml")
    earlier = spec.model_dump(mode="json")
    del earlier["absent_trajectories"]
    tmp_path.joinpath(SPEC_FILE).write_text(json.dumps(earlier))
    claim_run_root(tmp_path, spec)
    claim_run_root(tmp_path, spec.model_copy(update={"absent_trajectories": "drop"}))
    with pytest.raises(ValueError, match="belongs to another spec"):
        claim_run_root(tmp_path, spec.model_copy(update={"seeds": [1]}))
    tmp_path.joinpath(SPEC_FILE).write_text(json.dumps({"name": "named", "schema_version": "two"}))
    with pytest.raises(ValueError, match="belongs to another spec"):
        claim_run_root(tmp_path, spec)
