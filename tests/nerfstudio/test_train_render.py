"""nerfacto trains through ns-train + `pivot-data` on CPU and renders every evaluation camera at its size.

A smoke test, not a quality test: 20 iterations of a shrunken nerfacto (fewer samples and hash levels) on
40 x 22 training images, rendered at the cameras' full 80 x 45. It also checks that the renderer's pinhole
+ distortion warp (what splatfacto, a pinhole rasterizer, gets) matches nerfacto's own distorted rays, and
that a failing ns-train is reported with the end of its log.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pivot_testbed.bench.methods.nerfstudio import (
    RUN_RECORD,
    TRAIN_LOG,
    Device,
    NerfstudioError,
    NerfstudioMethod,
    NerfstudioModel,
    NerfstudioSettings,
    alexnet_features,
    subprocess_environment,
)
from pivot_testbed.bench.methods.protocol import EvalCamera, read_eval_cameras
from tests.nerfstudio.conftest import DOWNSCALE, FISHEYE_TRAJECTORY

SMALL_NERFACTO = (
    "--pipeline.datamanager.train-num-rays-per-batch", "256",
    "--pipeline.model.eval-num-rays-per-chunk", "1024",
    "--pipeline.model.num-proposal-samples-per-ray", "16", "16",
    "--pipeline.model.num-nerf-samples-per-ray", "8",
    "--pipeline.model.num-levels", "4",
    "--pipeline.model.log2-hashmap-size", "12",
)  # fmt: skip
ITERATIONS = 20


def _method(ns_env: Path, *extra: str) -> NerfstudioMethod:
    settings = NerfstudioSettings(
        model=NerfstudioModel.NERFACTO,
        max_num_iterations=ITERATIONS,
        downscale_factor=DOWNSCALE,
        device=Device.CPU,
        extra_args=(*SMALL_NERFACTO, *extra),
    )
    return NerfstudioMethod(settings, env=ns_env)


@pytest.fixture(scope="module")
def trained(ns_env: Path, tiny_export: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[NerfstudioMethod, Path]:
    method = _method(ns_env)
    work = tmp_path_factory.mktemp("nerfacto") / "work"
    method.train(tiny_export, work, seed=0)
    return method, work


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)


def test_train_writes_a_checkpoint_and_records_the_command(trained: tuple[NerfstudioMethod, Path]) -> None:
    method, work = trained
    assert method.config_path(work).is_file()
    assert list((method.config_path(work).parent / "nerfstudio_models").glob("step-*.ckpt"))
    record = json.loads((work / RUN_RECORD).read_text())
    command = record["command"]
    assert command[1] == "nerfacto" and record["device"] == "cpu" and record["seed"] == 0
    subcommand = command.index("pivot-data")
    assert command[subcommand:] == ["pivot-data", "--downscale-factor", str(DOWNSCALE), "--load-points", "True"]
    assert command[command.index("--pipeline.model.camera-optimizer.mode") + 1] == "off"
    assert command[command.index("--max-num-iterations") + 1] == str(ITERATIONS)
    assert (work / TRAIN_LOG).read_text().startswith("$ ")


@pytest.fixture(scope="module")
def rendered(
    trained: tuple[NerfstudioMethod, Path], tiny_export: Path, tmp_path_factory: pytest.TempPathFactory
) -> Path:
    """Every evaluation camera rendered through the Method (nerfacto applies the distortion itself)."""
    method, work = trained
    out = tmp_path_factory.mktemp("renders")
    method.render(tiny_export, work, read_eval_cameras(tiny_export), out)
    return out


def test_render_writes_every_camera_at_its_size(rendered: Path, tiny_export: Path) -> None:
    cameras = read_eval_cameras(tiny_export)
    assert {c.role for c in cameras} == {"seen", "unseen"}
    for camera in cameras:
        with Image.open(rendered / f"{camera.id}.png") as image:
            assert image.mode == "RGB"
            assert image.size == (camera.intrinsics.width, camera.intrinsics.height)
            pixels = np.asarray(image)
        assert pixels.std() > 0, f"{camera.id}: a flat render"


def _distorted(cameras: list[EvalCamera]) -> list[EvalCamera]:
    """One fisheye and one perspective camera with distortion."""
    fisheye = next(c for c in cameras if c.trajectory == FISHEYE_TRAJECTORY)
    perspective = next(c for c in cameras if not c.intrinsics.model.is_fisheye and any(c.intrinsics.params[4:]))
    return [fisheye, perspective]


def test_pinhole_warp_matches_the_models_own_distortion(
    ns_env: Path, trained: tuple[NerfstudioMethod, Path], rendered: Path, tiny_export: Path, tmp_path: Path
) -> None:
    """What splatfacto gets (a pinhole render resampled at the distorted pixels) against nerfacto's own rays."""
    method, work = trained
    cameras = _distorted(read_eval_cameras(tiny_export))
    ids = tmp_path / "ids.json"
    ids.write_text(json.dumps([c.id for c in cameras]))
    command = [
        str(ns_env / "bin/python"), "-m", "pivot_nerfstudio.render", "--config", str(method.config_path(work)),
        "--export", str(tiny_export), "--out", str(tmp_path / "warp"), "--ids", str(ids), "--distortion", "warp",
    ]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, env=subprocess_environment(alexnet_features()))
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert json.loads(done.stdout.strip().splitlines()[-1]) == {
        "rendered": 2,
        "out": str(tmp_path / "warp"),
        "distortion": "warp",
    }
    for camera in cameras:
        native = np.asarray(Image.open(rendered / f"{camera.id}.png"))
        warped = np.asarray(Image.open(tmp_path / "warp" / f"{camera.id}.png"))
        assert _psnr(native, warped) > 40.0, camera.id


def test_a_failing_ns_train_reports_the_end_of_its_log(ns_env: Path, tiny_export: Path, tmp_path: Path) -> None:
    method = _method(ns_env, "--pipeline.model.no-such-option", "1")
    with pytest.raises(NerfstudioError, match=r"ns-train failed \(exit \d+\)(.|\n)*no-such-option"):
        method.train(tiny_export, tmp_path / "work", seed=0)
