"""The nerfstudio Method wrapper without the nerfstudio environment: options, command line, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pivot_testbed.bench.methods.nerfstudio import (
    ENV_VARIABLE,
    NERFSTUDIO_FACTORIES,
    PIVOT_V1_ITERATIONS,
    Device,
    NerfstudioError,
    NerfstudioMethod,
    NerfstudioModel,
    NerfstudioSettings,
    nerfstudio_env,
)


def test_missing_environment_names_the_make_target(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV_VARIABLE, str(tmp_path / "absent"))
    with pytest.raises(NerfstudioError, match="make nerfstudio-env"):
        nerfstudio_env()


def test_options_take_pivot_v1_iterations_per_benchmark() -> None:
    assert set(NERFSTUDIO_FACTORIES) == {"nerfacto", "splatfacto"}
    for benchmark, iterations in PIVOT_V1_ITERATIONS.items():
        method = NerfstudioMethod.from_options("nerfacto", benchmark=benchmark)
        assert method.config.max_num_iterations == iterations
    assert PIVOT_V1_ITERATIONS == {"BM1": 60_000, "BM2": 30_000, "BM3": 30_000}
    assert (
        NerfstudioMethod.from_options("splatfacto", benchmark="BM1", max_num_iterations=7).config.max_num_iterations
        == 7
    )
    with pytest.raises(ValueError, match="unknown nerfacto options"):
        NerfstudioMethod.from_options("nerfacto", iterations=10)
    with pytest.raises(ValueError, match="unknown benchmark"):
        NerfstudioMethod.from_options("nerfacto", benchmark="BM9")


def test_defaults_are_pivot_v1_and_recorded() -> None:
    method = NERFSTUDIO_FACTORIES["splatfacto"]()
    assert isinstance(method, NerfstudioMethod)
    assert method.name == "splatfacto"
    settings = json.loads(json.dumps(method.settings()))
    assert settings["camera_optimizer"] == "off" and settings["downscale_factor"] == 2
    assert settings["max_num_iterations"] == 30_000 and settings["nerfstudio"] == "1.1.5"


def test_train_command_puts_the_dataparser_subcommand_last(tmp_path: Path) -> None:
    settings = NerfstudioSettings(NerfstudioModel.NERFACTO, max_num_iterations=5, extra_args=("--a", "1"))
    command = NerfstudioMethod(settings).train_command(tmp_path / "env", tmp_path / "x", tmp_path / "w", 3, "cuda")
    assert command[:2] == [str(tmp_path / "env/bin/ns-train"), "nerfacto"]
    assert command[command.index("--machine.seed") + 1] == "3"
    assert command[command.index("--machine.device-type") + 1] == "cuda"
    assert command[command.index("--data") + 1] == str(tmp_path / "x")
    assert command.index("--a") < command.index("pivot-data")
    assert command[command.index("pivot-data") :] == ["pivot-data", "--downscale-factor", "2", "--load-points", "True"]


def test_export_without_the_training_downscale_is_refused(tmp_path: Path) -> None:
    (tmp_path / "transforms.json").write_text("{}")
    method = NerfstudioMethod(NerfstudioSettings(NerfstudioModel.NERFACTO), env=tmp_path / "env")
    with pytest.raises(ValueError, match=r"no images_2/.*--downscale 2"):
        method.train(tmp_path, tmp_path / "work", seed=0)
    with pytest.raises(ValueError, match="nerfstudio-format export"):
        method.train(tmp_path / "work", tmp_path / "work2", seed=0)


def test_splatfacto_on_cpu_is_refused(tmp_path: Path) -> None:
    (tmp_path / "transforms.json").write_text("{}")
    settings = NerfstudioSettings(NerfstudioModel.SPLATFACTO, downscale_factor=1, device=Device.CPU)
    with pytest.raises(NerfstudioError, match="splatfacto needs CUDA"):
        NerfstudioMethod(settings, env=tmp_path / "env").train(tmp_path, tmp_path / "work", seed=0)
