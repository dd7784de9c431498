"""The gsplat method in the harness: its options, and `pivot bench run --method gsplat` on the tiny scene."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from PIL import Image
from typer.testing import CliRunner

from pivot_testbed.bench.methods.gsplat.method import GsplatMethod
from pivot_testbed.bench.methods.gsplat.model import MODEL_FILE
from pivot_testbed.bench.methods.gsplat.settings import IMPLEMENTATION_VERSION, GsplatSettings
from pivot_testbed.bench.methods.registry import method_by_name, method_names, method_spec
from pivot_testbed.bench.results import DONE_FILE, MANIFEST_FILE, RESULTS_FILE
from pivot_testbed.cli.main import app
from tests.bench.methods.gsplat.conftest import FAST

SPEC = """
name = "gsplat-small"
methods = ["gsplat"]
seeds = [0]
[benchmarks.BM2]
train = ["orbit_inward_*"]
holdout = 0.15
conditions = [{ poses = "OO" }]
"""


def test_registered_with_its_settings_recorded() -> None:
    assert "gsplat" in method_names()
    method = method_by_name("gsplat", benchmark="BM2", iterations=10)
    settings = method.settings()
    assert settings["implementation_version"] == IMPLEMENTATION_VERSION
    assert settings["iterations"] == 10 and settings["device"] == "cpu" and settings["refine_cameras"] is False
    assert json.loads(json.dumps(settings)) == settings  # recorded in manifests and fingerprints as JSON
    assert method_spec("gsplat").export_format == "colmap"


@pytest.mark.parametrize(
    ("options", "named"),
    [
        ({"iterations": 0}, "iterations"),
        ({"iterations": 2.5}, "iterations"),
        ({"downscale": 0}, "downscale"),
        ({"downscale": 17}, "downscale"),
        ({"max_gaussians": 0}, "max_gaussians"),
        ({"max_gaussians": True}, "max_gaussians"),
        ({"sh_degree": 5}, "sh_degree"),
        ({"device": "tpu"}, "device"),
        ({"means_lr": -1.0}, "means_lr"),
        ({"camera_lr": float("nan")}, "camera_lr"),
        ({"refine_cameras": "yes"}, "refine_cameras"),
        ({"ssim_lambda": 1.5}, "ssim_lambda"),
        ({"torch_threads": 0}, "torch_threads"),
        ({"torch_threads": 1.5}, "torch_threads"),
    ],
)
def test_a_bad_option_is_an_error_naming_it(options: dict[str, Any], named: str) -> None:
    with pytest.raises(ValueError, match=f"gsplat option '{named}'"):
        GsplatMethod.from_options(**options)


def test_an_unknown_option_is_an_error_listing_the_known_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown gsplat options \['iteration'\]; known: .*'iterations'"):
        method_by_name("gsplat", iteration=10)


def _options(options: dict[str, Any]) -> list[str]:
    return [part for key, value in options.items() for part in ("--method-option", f"gsplat.{key}={value}")]


def _run(spec: Path, scene: Path, out: Path, options: dict[str, Any]) -> Any:
    arguments = ["bench", "run", str(spec), "--scene", str(scene), "--out", str(out), "--method", "gsplat"]
    return CliRunner().invoke(app, arguments + _options(options))


@pytest.mark.slow
def test_pivot_bench_run_trains_renders_and_scores(tiny_scene: Path, tmp_path: Path) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    result = _run(spec, tiny_scene, tmp_path / "runs", FAST)
    assert result.exit_code == 0, result.output
    rows = pd.read_parquet(tmp_path / "runs" / "results.parquet")
    assert set(rows.method) == {"gsplat"} and len(rows) > 0 and rows.psnr.between(8, 60).all()
    (folder,) = [p.parent for p in (tmp_path / "runs").rglob(DONE_FILE)]
    manifest = json.loads((folder / MANIFEST_FILE).read_text())
    assert manifest["method"]["name"] == "gsplat" and manifest["method"]["iterations"] == FAST["iterations"]
    assert manifest["method"] == {"name": "gsplat", **GsplatMethod(GsplatSettings(**FAST)).settings()}
    for frame_id in rows.frame_id:
        with Image.open(folder / "renders" / f"{frame_id}.png") as image:
            assert image.mode == "RGB" and image.size == (320, 180)
    assert (folder / "work" / MODEL_FILE).is_file()


@pytest.mark.slow
def test_a_diverging_run_is_an_error_and_leaves_the_run_to_be_redone(tiny_scene: Path, tmp_path: Path) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    result = _run(spec, tiny_scene, tmp_path / "runs", {**FAST, "sh0_lr": 1e30})
    assert result.exit_code == 2, result.output
    message = " ".join(result.output.split())
    assert "the loss became nan at iteration" in message and "last finite loss" in message
    folders = [p.parent.parent for p in (tmp_path / "runs").rglob("export/manifest.json")]
    assert len(folders) == 1  # the run got as far as training
    assert not (folders[0] / DONE_FILE).exists() and not (folders[0] / RESULTS_FILE).exists()
    assert not (folders[0] / "work" / MODEL_FILE).exists()
