"""BM2 at the reference cameras and BM3 with matched poses, with the oracle on the tiny synthetic scene.

The oracle is the true world through each condition's cameras, nothing adapting: at the reference cameras it
must see what the true camera saw (BM2's decoupled view takes the cost of asking for a view at a wrong pose
out), and with poses refit to the true intrinsics it must do at least as well as with COLMAP's own pair.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from pivot_testbed.bench.plan import resolve
from pivot_testbed.bench.results import MANIFEST_FILE, collect
from pivot_testbed.bench.runner import claim_run_root, run_all
from pivot_testbed.bench.spec import parse_spec
from pivot_testbed.scene.io import load_scene
from tests.miscalibrated import miscalibrated_copy

SPEC = """
name = "matched"
methods = ["oracle"]
[benchmarks.BM2]
train = ["orbit_inward_*"]
holdout = 0.2
conditions = [
  { poses = "OO" }, { poses = "MM" }, { poses = "TT", intrinsics = "true" },
  { poses = "MM", eval_at_reference = true },
]
[benchmarks.BM3]
train = ["orbit_inward_*"]
holdout = 0.2
conditions = [
  { poses = "OO", intrinsics = "optimized" }, { poses = "OO", intrinsics = "true" },
  { poses = "OO", intrinsics = "true", pose_fit = "reused" },
]
"""


@pytest.fixture(scope="module")
def run_root(tiny_scene: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    scene_dir = miscalibrated_copy(tiny_scene, tmp_path_factory.mktemp("matched-scene") / "tiny", 1.03)
    spec = parse_spec(SPEC, "matched.toml")
    root = tmp_path_factory.mktemp("matched-runs")
    claim_run_root(root, spec)
    run_all(resolve(spec, load_scene(scene_dir), scene_dir).runs, root)
    return root


def _psnr(rows: pd.DataFrame, benchmark: str, label: str) -> float:
    chosen = rows[(rows.benchmark == benchmark) & (rows.label == label)]
    assert len(chosen) >= 5, (benchmark, label)
    return float(chosen.psnr.mean())


@pytest.mark.slow
def test_bm2_at_the_reference_cameras_takes_the_wrong_pose_out(run_root: Path) -> None:
    rows = collect(run_root)
    tt, mm = _psnr(rows, "BM2", "TT-true"), _psnr(rows, "BM2", "MM-optimized")
    mm_reference = _psnr(rows, "BM2", "MM-evalref-optimized")
    print({"TT": tt, "MM": mm, "MM-evalref": mm_reference})
    assert mm < tt - 5.0  # at its own (measured) poses: the view was asked for at the wrong pose
    assert abs(mm_reference - tt) < 1.0  # the issue's target: within 1 dB of TT
    reference_rows = rows[rows.label == "MM-evalref-optimized"]
    assert set(reference_rows.eval_condition) == {"ref"} and set(reference_rows.eval_reference) == {"TT-true"}
    own = rows[rows.label == "MM-optimized"]
    assert set(reference_rows.frame_id) == set(own.frame_id)  # the same held-out frames, another camera
    folder = run_root / "BM2" / str(rows.scene.iloc[0]) / "oracle/MM-evalref-optimized/seed-0"
    manifest = json.loads((folder / MANIFEST_FILE).read_text())
    assert manifest["eval_alignment"]["frames"] > 10 and manifest["run"]["eval_reference"] == "TT-true"


@pytest.mark.slow
def test_bm3_with_matched_poses_scores_the_intrinsics_not_the_pairing(run_root: Path) -> None:
    rows = collect(run_root)
    optimized = _psnr(rows, "BM3", "OO-optimized")
    matched, reused = _psnr(rows, "BM3", "OO-true"), _psnr(rows, "BM3", "OO-reused-true")
    print({"optimized": optimized, "true (matched)": matched, "true (reused)": reused})
    assert matched > optimized - 0.5  # the issue's target: within 0.5 dB of optimized, or above
    assert reused < optimized - 1.0  # PIVOT v1's pairing: the optimized poses with the true intrinsics
    assert set(rows[rows.label == "OO-reused-true"].pose_fit) == {"reused"}
    folder = run_root / "BM3" / str(rows.scene.iloc[0]) / "oracle"
    refit = json.loads((folder / "OO-true/seed-0" / MANIFEST_FILE).read_text())["pose_refit"]
    assert refit["intrinsics"] == "true" and refit["reprojection_after_px"] < refit["reprojection_before_px"]
    assert json.loads((folder / "OO-reused-true/seed-0" / MANIFEST_FILE).read_text())["pose_refit"] is None
    assert json.loads((folder / "OO-optimized/seed-0" / MANIFEST_FILE).read_text())["pose_refit"] is None
