"""Methods by name: the built-in one is there, options reach it, and other modules can register theirs."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from pivot_testbed.bench.methods import BuiltinMethod, method_by_name, method_names, register_method, registry
from pivot_testbed.bench.methods.dense import DenseOptions
from pivot_testbed.export.condition import ExportFormat


@pytest.fixture
def restore_registry() -> Iterator[None]:
    before, takes = dict(registry._FACTORIES), set(registry._TAKES_BENCHMARK)
    yield
    registry._FACTORIES.clear()
    registry._FACTORIES.update(before)
    registry._TAKES_BENCHMARK.clear()
    registry._TAKES_BENCHMARK.update(takes)


def test_builtin_is_registered_and_reads_a_colmap_export() -> None:
    method = method_by_name("builtin")
    assert isinstance(method, BuiltinMethod) and "builtin" in method_names()
    assert method.name == "builtin" and method.export_format is ExportFormat.COLMAP
    settings = method.settings()
    assert settings["implementation_version"] >= 1 and settings["dense"] == DenseOptions().__dict__


def test_options_reach_the_method_and_unknown_ones_are_refused() -> None:
    method = method_by_name("builtin", dense=None, sparse={"max_num_features": 1024}, radius_scale=0.8)
    assert method.settings()["dense"] is None
    assert method.settings()["sparse"]["max_num_features"] == 1024 and method.settings()["radius_scale"] == 0.8
    with pytest.raises(ValueError, match=r"unknown builtin options \['iterations'\]"):
        method_by_name("builtin", iterations=3)
    with pytest.raises(ValueError, match=r"'dense': unknown fields \['planes'\]"):
        method_by_name("builtin", dense={"planes": 3})


def test_unknown_method_names_the_known_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown method 'gaussian-magic': known methods are builtin, gsplat, nerf"):
        method_by_name("gaussian-magic")


@pytest.mark.usefixtures("restore_registry")
def test_other_modules_register_methods() -> None:
    register_method("tiny", lambda **options: BuiltinMethod.from_options(dense=None, **options))
    assert "tiny" in method_names()
    assert method_by_name("tiny", radius_scale=2.0).settings()["radius_scale"] == 2.0
    with pytest.raises(ValueError, match="already registered"):
        register_method("tiny", BuiltinMethod.from_options)
    register_method("tiny", BuiltinMethod.from_options, replace=True)
    assert method_by_name("tiny").settings()["dense"] is not None


@pytest.mark.usefixtures("restore_registry")
def test_the_benchmark_family_reaches_only_factories_that_take_it() -> None:
    seen: list[str] = []

    def family_aware(benchmark: str, **options: object) -> BuiltinMethod:
        seen.append(benchmark)
        return BuiltinMethod.from_options(**options)

    register_method("aware", family_aware, takes_benchmark=True)
    method_by_name("aware", benchmark="BM1", radius_scale=0.5)
    assert seen == ["BM1"]
    assert method_by_name("builtin", benchmark="BM1").settings() == method_by_name("builtin").settings()
    # nerfstudio's methods take it: PIVOT v1's iterations per family unless given
    assert method_by_name("nerfacto", benchmark="BM1").settings()["max_num_iterations"] == 60_000
    assert method_by_name("splatfacto", benchmark="BM3").settings()["max_num_iterations"] == 30_000
    assert method_by_name("nerfacto", benchmark="BM1", max_num_iterations=7).settings()["max_num_iterations"] == 7
