"""BM1-BM3 with the built-in method and the oracle on the tiny synthetic scene: the paper's orderings, resuming,
reports."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest
from PIL import Image
from typer.testing import CliRunner

from pivot_testbed.bench.plan import resolve
from pivot_testbed.bench.report import write_report
from pivot_testbed.bench.results import DONE_FILE, collect
from pivot_testbed.bench.runner import claim_run_root, run_all
from pivot_testbed.bench.spec import parse_spec
from pivot_testbed.cli.main import app
from pivot_testbed.scene.io import load_scene
from tests.miscalibrated import miscalibrated_copy

SPEC = """
name = "small"
methods = ["builtin", "oracle"]
seeds = [0]
[benchmarks.BM1]
train = ["orbit_inward_*"]
eval = ["*"]
holdout = 0.15
conditions = [{ poses = "OO", intrinsics = "optimized" }]
[benchmarks.BM1_high]
train = ["orbit_inward_high"]
eval = ["*"]
holdout = 0.15
conditions = [{ poses = "OO", intrinsics = "optimized" }]
[benchmarks.BM2]
train = ["orbit_inward_*"]
holdout = 0.15
conditions = [{ poses = "OO" }, { poses = "MM" }, { poses = "TT", intrinsics = "true" }]
[benchmarks.BM3]
train = ["orbit_inward_*"]
holdout = 0.15
min_paired_frames = 4
conditions = [{ poses = "OO", intrinsics = "optimized" }, { poses = "OO", intrinsics = "calibrated" }]
"""


MISCALIBRATION = 1.03
"""The calibrated focal lengths of the test scene are 3% off: a calibration made at another focus."""


@pytest.fixture(scope="module")
def scene_dir(tiny_scene: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny scene (its images linked, not copied) with a deliberately poor physical calibration."""
    return miscalibrated_copy(tiny_scene, tmp_path_factory.mktemp("miscalibrated") / "tiny", MISCALIBRATION)


@pytest.fixture(scope="module")
def finished(scene_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    spec = parse_spec(SPEC, "small.toml")
    run_root = tmp_path_factory.mktemp("runs")
    claim_run_root(run_root, spec)
    plans = resolve(spec, load_scene(scene_dir), scene_dir).runs
    outcomes = run_all(plans, run_root)
    assert not any(o.skipped for o in outcomes) and len(outcomes) == 14
    return run_root


def _mean_psnr(rows: pd.DataFrame, **where: str) -> float:
    for column, value in where.items():
        rows = rows[rows[column] == value]
    assert len(rows) > 0, where
    return float(rows["psnr"].mean())


@pytest.mark.slow
def test_pose_sources_order_as_in_the_paper(finished: Path) -> None:
    rows = collect(finished)
    required = "benchmark scene method condition intrinsics trajectory frame_id role seed psnr ssim lpips"
    required += " chamfer_trajectory_tr chamfer_scored_tr"
    assert set(rows.columns) >= set(required.split())
    oo, mm, tt = (_mean_psnr(rows, method="builtin", benchmark="BM2", condition=c) for c in ("OO", "MM", "TT"))
    print(f"OO {oo:.2f} MM {mm:.2f} TT {tt:.2f}")
    assert mm < oo - 1.0  # measured poses cost PSNR
    assert tt >= oo - 0.5  # true poses are at least as good as COLMAP's
    bm1 = rows[rows.benchmark == "BM1"].groupby(["role", "trajectory"])["chamfer_trajectory_tr"].first()
    assert bm1["unseen"].mean() > bm1["seen"].mean()  # unseen trajectories lie farther from the training poses


@pytest.mark.slow
def test_unseen_trajectories_are_reconstructed_worse(finished: Path) -> None:
    """On BM1_high: tiny has only four trajectories, and training on both orbits leaves its mid scattered stills
    inside the orbits' coverage (their Chamfer distance is the seen frames'); the high orbit alone leaves the
    mid orbit, the low traversal and the stills unseen, as BM1's split does on a full scene."""
    rows = collect(finished)
    bm1 = (
        rows[(rows.benchmark == "BM1_high") & (rows.method == "builtin")]
        .groupby("role")[["psnr", "ssim", "lpips"]]
        .mean()
    )
    print(bm1)
    assert bm1.loc["unseen", "psnr"] < bm1.loc["seen", "psnr"] - 1.0
    assert bm1.loc["unseen", "lpips"] > bm1.loc["seen", "lpips"]


@pytest.mark.slow
def test_calibrated_intrinsics_cost_psnr(finished: Path) -> None:
    rows = collect(finished)
    optimized = _mean_psnr(rows, method="builtin", benchmark="BM3", intrinsics="optimized")
    calibrated = _mean_psnr(rows, method="builtin", benchmark="BM3", intrinsics="calibrated")
    print(f"optimized {optimized:.2f} calibrated {calibrated:.2f}")
    assert calibrated < optimized - 0.1


@pytest.mark.slow
def test_the_oracle_bounds_the_builtin_method_and_shows_what_each_condition_costs(finished: Path) -> None:
    """The true world scores above the built-in reconstruction in every benchmark, and loses far more to a
    3% focal error (pixels several off): the oracle cannot adapt to wrong cameras, the built-in method
    triangulates its points under them."""
    rows = collect(finished)
    for benchmark in ("BM1", "BM2", "BM3"):
        assert _mean_psnr(rows, method="oracle", benchmark=benchmark) > _mean_psnr(
            rows, method="builtin", benchmark=benchmark
        )
    cost = {
        method: _mean_psnr(rows, method=method, benchmark="BM3", intrinsics="optimized")
        - _mean_psnr(rows, method=method, benchmark="BM3", intrinsics="calibrated")
        for method in ("builtin", "oracle")
    }
    print(cost)
    assert cost["oracle"] > max(1.0, cost["builtin"])
    oo, mm, tt = (_mean_psnr(rows, method="oracle", benchmark="BM2", condition=c) for c in ("OO", "MM", "TT"))
    assert mm < oo - 3.0 and tt > oo


def test_a_killed_run_is_redone_alone_and_never_collected_half_done(finished: Path, scene_dir: Path) -> None:
    spec = parse_spec(SPEC, "small.toml")
    before = collect(finished)
    victim = next(p.parent for p in sorted(finished.rglob(DONE_FILE)) if "MM-optimized" in str(p))
    (victim / DONE_FILE).unlink()  # as if killed between its results and its done marker
    assert len(collect(finished)) < len(before)  # a run without its marker is not collected
    outcomes = run_all(resolve(spec, load_scene(scene_dir), scene_dir).runs, finished)
    redone = [o for o in outcomes if not o.skipped]
    assert [o.folder for o in redone] == [victim]
    after = collect(finished)
    pd.testing.assert_frame_equal(after, before)


def test_a_run_folder_of_another_spec_is_refused(finished: Path) -> None:
    other = parse_spec(SPEC.replace('name = "small"', 'name = "other"'), "other.toml")
    with pytest.raises(ValueError, match="belongs to another spec"):
        claim_run_root(finished, other)


def test_report_tables_and_figures(finished: Path) -> None:
    report = write_report(finished)
    text = report.read_text()
    for heading in ("BM1: seen vs unseen", "BM2: pose sources", "BM3: intrinsics", "Per trajectory"):
        assert heading in text
    assert "The `oracle` rows are not a reconstruction" in text
    out = finished / "report"
    for name in ("bm1_seen_unseen", "bm2_poses", "bm3_intrinsics", "per_trajectory"):
        assert (out / f"{name}.csv").is_file() and (out / f"{name}.tex").is_file() and (out / f"{name}.md").is_file()
    bm2 = pd.read_csv(out / "bm2_poses.csv")
    assert list(bm2[bm2.method == "builtin"].condition) == ["OO", "MM", "TT"]  # the paper's order, not by name
    bm2 = bm2.set_index(["method", "condition"])
    assert bm2.loc[("builtin", "OO"), "delta_psnr"] == 0.0 and bm2.loc[("oracle", "OO"), "delta_psnr"] == 0.0
    assert bm2.loc[("builtin", "MM"), "delta_psnr_ci95"] > 0.0  # the same held-out frames, paired
    assert "`delta_<metric>_ci95`" in text
    assert set(bm2.power) == {"under-powered"}  # tiny holds out 6 frames, fewer than the default 30
    bm3 = pd.read_csv(out / "bm3_intrinsics.csv")
    assert (bm3.paired_frames >= 4).all() and set(bm3.power) == {"ok"}  # this spec's BM3 asks for 4
    bm1 = pd.read_csv(out / "bm1_seen_unseen.csv").set_index(["method", "role"])
    gap = bm1.loc[("builtin", "unseen")]
    assert gap.delta_psnr_ci95_low <= gap.delta_psnr <= gap.delta_psnr_ci95_high and gap.trajectories >= 1
    correlation = pd.read_csv(out / "bm1_chamfer_correlation.csv")
    assert (
        set(correlation.metric) == {"psnr", "ssim", "lpips"} and (correlation.distance == "chamfer_trajectory_tr").all()
    )
    assert "## Orderings (95% intervals)" in text and "not resolved at n = " in text
    for figure in ("bm1_chamfer_vs_lpips.png", "bm2_qualitative.png", "bm3_qualitative.png"):
        with Image.open(out / figure) as image:
            assert image.size[0] > 200
    with Image.open(out / "bm2_qualitative.png") as grid:
        assert grid.size[1] > 400  # a row of renders per method
    manifest = json.loads(next(finished.rglob("manifest.json")).read_text())
    assert {"spec", "package", "git_commit", "scene", "images_sha256", "method", "metrics", "timings"} <= set(manifest)
    assert manifest["metrics"]["lpips_net"] == "alex"


def test_score_any_renders_folder(finished: Path, tmp_path: Path) -> None:
    run = next(p.parent for p in sorted(finished.rglob(DONE_FILE)) if "BM2" in str(p))
    renders = tmp_path / "renders"
    shutil.copytree(run / "renders", renders)
    runner = CliRunner()
    result = runner.invoke(app, ["bench", "score", str(run / "export"), str(renders), "-o", str(tmp_path / "s.csv")])
    assert result.exit_code == 0, result.output
    scored = pd.read_csv(tmp_path / "s.csv")
    expected = pd.read_parquet(run / "results.parquet")
    assert sorted(scored["psnr"].round(6)) == sorted(expected["psnr"].round(6))
    first = sorted(renders.rglob("*.png"))[0]
    Image.open(first).resize((10, 10)).save(first)
    result = runner.invoke(app, ["bench", "score", str(run / "export"), str(renders), "-o", str(tmp_path / "t.csv")])
    assert result.exit_code == 2 and "render is 10x10" in result.output
    first.unlink()
    result = runner.invoke(app, ["bench", "score", str(run / "export"), str(renders), "-o", str(tmp_path / "t.csv")])
    assert result.exit_code == 2 and "renders missing" in result.output


def test_bad_method_options_fail_before_any_run(scene_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "runs"
    result = CliRunner().invoke(
        app,
        [
            "bench",
            "run",
            "BM2",
            "--scene",
            str(scene_dir),
            "--out",
            str(out),
            "--method-option",
            "builtin.iterations=3",
        ],
    )
    assert result.exit_code == 2, result.output
    assert "unknown builtin options ['iterations']" in result.output and not out.exists()
