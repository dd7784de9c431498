"""`pivot bench run BM2 --method nerfacto` end to end at CPU smoke scale: every pose condition trains, renders
and is scored, and the run manifests record the nerfstudio settings the command line chose."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pivot_testbed.bench.results import collect
from pivot_testbed.cli.main import app
from pivot_testbed.scene.example import example_scene
from tests.export.scenes import write_scene
from tests.nerfstudio.conftest import SHRINK, small_scene
from tests.nerfstudio.test_train_render import SMALL_NERFACTO

ITERATIONS = 5


@pytest.mark.slow
def test_bm2_with_nerfacto(ns_env: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PIVOT_NERFSTUDIO_ENV", str(ns_env))
    scene = write_scene(tmp_path / "scene", small_scene(example_scene(frames_per_trajectory=6), SHRINK))
    extra = "[" + ", ".join(f'"{a}"' for a in SMALL_NERFACTO) + "]"
    options = [f"max_num_iterations={ITERATIONS}", "device='cpu'", f"extra_args={extra}"]
    command = ["bench", "run", "BM2", "--scene", str(scene), "--out", str(tmp_path / "runs"), "--method", "nerfacto"]
    for option in options:
        command += ["--method-option", f"nerfacto.{option}"]
    result = CliRunner().invoke(app, command)
    assert result.exit_code == 0, result.output

    rows = collect(tmp_path / "runs")
    assert sorted(rows["condition"].unique()) == ["MM", "MO", "OM", "OO", "TT"]
    assert set(rows["method"]) == {"nerfacto"} and set(rows["role"]) == {"seen"}
    assert np.isfinite(rows[["psnr", "ssim", "lpips"]].to_numpy()).all()
    for manifest_path in (tmp_path / "runs" / "BM2").rglob("seed-0/manifest.json"):
        method = json.loads(manifest_path.read_text())["method"]
        assert method["name"] == "nerfacto" and method["max_num_iterations"] == ITERATIONS
        assert method["camera_optimizer"] == "off" and method["downscale_factor"] == 2  # PIVOT v1's defaults
    report = CliRunner().invoke(app, ["bench", "report", str(tmp_path / "runs")])
    assert report.exit_code == 0, report.output
    assert "BM2" in (tmp_path / "runs" / "report.md").read_text()
