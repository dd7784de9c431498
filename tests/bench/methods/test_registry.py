"""Methods by name: the specs of the shipped methods, options reaching them, in-process and entry-point registration,
and clear errors for an unknown method, a bad entry point and two specs with one name."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from pivot_testbed.bench.methods import BuiltinMethod, method_by_name, method_names, register_method, registry
from pivot_testbed.bench.methods.builtin.dense import DenseOptions
from pivot_testbed.bench.methods.method_spec import (
    ExportFormatName,
    Gpus,
    MethodSpec,
    MethodSpecError,
    MixedModelsPolicy,
)
from pivot_testbed.bench.methods.nerfstudio import NERFSTUDIO_FACTORIES
from pivot_testbed.bench.methods.registry import MethodRegistryError, UnknownMethodError, method_spec
from pivot_testbed.entry_points import PluginError
from pivot_testbed.export.condition import ExportFormat, MixedModels

SEEN_BENCHMARKS: list[str] = []


def tiny(**options: Any) -> BuiltinMethod:
    """A factory for in-process registration: the built-in method without densification."""
    return BuiltinMethod.from_options(dense=None, **options)


def family_aware(benchmark: str, **options: Any) -> BuiltinMethod:
    SEEN_BENCHMARKS.append(benchmark)
    return BuiltinMethod.from_options(**options)


NOT_A_SPEC = "a string where a MethodSpec belongs"


@pytest.fixture
def fresh_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    """Specs found anew on first use, and this test's registrations gone after it."""
    monkeypatch.setattr(registry, "_specs", None)
    monkeypatch.setattr(registry, "_sources", {})


def test_builtin_is_registered_and_reads_a_colmap_export() -> None:
    method = method_by_name("builtin")
    assert isinstance(method, BuiltinMethod) and "builtin" in method_names()
    assert method.name == "builtin" and method_spec("builtin").export_format == "colmap"
    settings = method.settings()
    assert settings["implementation_version"] >= 1 and settings["dense"] == DenseOptions().__dict__


def test_the_specs_say_what_each_shipped_method_needs() -> None:
    assert method_names() == ["builtin", "gsplat", "nerfacto", "oracle", "splatfacto"]
    assert [n for n in method_names() if method_spec(n).needs_ground_truth] == ["oracle"]
    assert [n for n in method_names() if method_spec(n).takes_benchmark] == ["nerfacto", "splatfacto"]
    assert {n for n in method_names() if method_spec(n).environment == "nerfstudio"} == set(NERFSTUDIO_FACTORIES)
    splatfacto = method_spec("splatfacto")
    assert (splatfacto.export_format, splatfacto.mixed_models) == ("nerfstudio", "per-frame")
    assert splatfacto.downscales(method_by_name("splatfacto").settings()) == (2,)
    assert splatfacto.downscales(method_by_name("splatfacto", downscale_factor=1).settings()) == ()
    assert method_spec("builtin").downscales(method_by_name("builtin").settings()) == ()
    assert method_spec("gsplat").gpus is Gpus.WHEN_ASKED and method_spec("nerfacto").gpus is Gpus.ALWAYS


def test_the_spec_value_sets_are_the_export_enums() -> None:
    """The spec holds the export's enums as strings (importing the export package would import torch)."""
    from typing import get_args

    assert set(get_args(ExportFormatName)) == {f.value for f in ExportFormat}
    assert set(get_args(MixedModelsPolicy)) == {m.value for m in MixedModels}


def test_importing_the_registry_imports_no_method() -> None:
    code = (
        "import sys; import pivot_testbed.bench.methods.registry as r; r.method_spec('builtin'); "
        "heavy = [m for m in ('torch', 'trimesh', 'pycolmap', 'pivot_testbed.bench.methods.builtin', "
        "'pivot_testbed.bench.methods.oracle', 'pivot_testbed.export') if m in sys.modules]; print(heavy)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_options_reach_the_method_and_unknown_ones_are_refused() -> None:
    method = method_by_name("builtin", dense=None, sparse={"max_num_features": 1024}, radius_scale=0.8)
    assert method.settings()["dense"] is None
    assert method.settings()["sparse"]["max_num_features"] == 1024 and method.settings()["radius_scale"] == 0.8
    with pytest.raises(ValueError, match=r"unknown builtin options \['iterations'\]"):
        method_by_name("builtin", iterations=3)
    with pytest.raises(ValueError, match=r"'dense': unknown fields \['planes'\]"):
        method_by_name("builtin", dense={"planes": 3})


def test_unknown_method_names_the_known_ones() -> None:
    with pytest.raises(
        UnknownMethodError, match=r"unknown method 'gaussian-magic': known methods are builtin, gsplat, nerf"
    ):
        method_by_name("gaussian-magic")


@pytest.mark.usefixtures("fresh_registry")
def test_other_modules_register_methods() -> None:
    register_method(MethodSpec("tiny", f"{__name__}:tiny", "colmap"))
    assert "tiny" in method_names()
    assert method_by_name("tiny", radius_scale=2.0).settings()["radius_scale"] == 2.0
    assert method_by_name("tiny").settings()["dense"] is None
    with pytest.raises(MethodRegistryError, match="two methods named 'tiny': from register_method and from"):
        register_method(MethodSpec("tiny", "pivot_testbed.bench.methods.builtin:BuiltinMethod.from_options", "colmap"))
    register_method(
        MethodSpec("tiny", "pivot_testbed.bench.methods.builtin:BuiltinMethod.from_options", "colmap"), replace=True
    )
    assert method_by_name("tiny").settings()["dense"] is not None
    with pytest.raises(MethodRegistryError, match="two methods named 'builtin': from pivot-testbed's own list"):
        register_method(MethodSpec("builtin", f"{__name__}:tiny", "colmap"))


@pytest.mark.usefixtures("fresh_registry")
def test_the_benchmark_family_reaches_only_factories_that_take_it() -> None:
    SEEN_BENCHMARKS.clear()
    register_method(MethodSpec("aware", f"{__name__}:family_aware", "colmap", takes_benchmark=True))
    method_by_name("aware", benchmark="BM1", radius_scale=0.5)
    assert SEEN_BENCHMARKS == ["BM1"]
    assert method_by_name("builtin", benchmark="BM1").settings() == method_by_name("builtin").settings()
    # nerfstudio's methods take it: PIVOT v1's iterations per family unless given
    assert method_by_name("nerfacto", benchmark="BM1").settings()["max_num_iterations"] == 60_000
    assert method_by_name("splatfacto", benchmark="BM3").settings()["max_num_iterations"] == 30_000
    assert method_by_name("nerfacto", benchmark="BM1", max_num_iterations=7).settings()["max_num_iterations"] == 7


def test_a_bad_spec_is_refused_naming_the_field() -> None:
    with pytest.raises(PluginError, match=r"method 'x': factory must be 'package\.module:attribute'"):
        MethodSpec("x", "no_colon_here", "colmap")
    with pytest.raises(MethodSpecError, match=r"export_format must be one of \('colmap', 'nerfstudio'\)"):
        MethodSpec("x", "a:b", "ply")  # type: ignore[arg-type]
    with pytest.raises(MethodSpecError, match=r"gpus must be one of \['never', 'always', 'when-asked'\]"):
        MethodSpec("x", "a:b", "colmap", gpus="sometimes")  # type: ignore[arg-type]
    with pytest.raises(PluginError, match="method 'x': factory: cannot import 'absent_module_xyz:f': No module named"):
        MethodSpec("x", "absent_module_xyz:f", "colmap").load_factory()
    with pytest.raises(PluginError, match=f"method 'x': factory: cannot import '{__name__}:nothing'"):
        MethodSpec("x", f"{__name__}:nothing", "colmap").load_factory()
    with pytest.raises(MethodSpecError, match="is not callable"):
        MethodSpec("x", f"{__name__}:NOT_A_SPEC", "colmap").load_factory()


def install_distribution(site: Path, distribution: str, entry_points: dict[str, str], modules: dict[str, str]) -> None:
    """A distribution as an installer leaves it in `site`: its modules and a `*.dist-info` with its entry points."""
    for name, source in modules.items():
        (site / f"{name}.py").write_text(source)
    info = site / f"{distribution}-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {distribution}\nVersion: 1.0\n")
    lines = "".join(f"{name} = {value}\n" for name, value in entry_points.items())
    (info / "entry_points.txt").write_text(f"[{registry.ENTRY_POINT_GROUP}]\n{lines}")


SPEC_MODULE = """
from pivot_testbed.bench.methods.method_spec import MethodSpec
SPEC = MethodSpec("{name}", "tests.bench.methods.test_registry:tiny", "colmap")
"""


@pytest.mark.usefixtures("fresh_registry")
def test_an_entry_point_registers_a_method(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    install_distribution(tmp_path, "pivot_extra", {"extra": "pivot_extra_specs:SPEC"}, {
        "pivot_extra_specs": SPEC_MODULE.format(name="extra")
    })  # fmt: skip
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "extra" in method_names() and method_spec("extra").factory.endswith(":tiny")
    assert method_by_name("extra").settings()["dense"] is None


@pytest.mark.usefixtures("fresh_registry")
@pytest.mark.parametrize(
    ("value", "module", "problem"),
    [
        ("absent_specs_module:SPEC", "", r"cannot load it: ModuleNotFoundError: No module named 'absent_specs_module'"),
        ("int_specs:SPEC", "SPEC = 3\n", "expected a MethodSpec, got int"),
        ("misnamed_specs:SPEC", SPEC_MODULE.format(name="other"), "its spec names method 'other'; name the entry"),
    ],
)
def test_a_bad_entry_point_names_its_distribution(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, value: str, module: str, problem: str
) -> None:
    modules = {value.partition(":")[0]: module} if module else {}  # one module name per case: imports are cached
    install_distribution(tmp_path, "pivot_broken", {"broken": value}, modules)
    monkeypatch.syspath_prepend(str(tmp_path))
    where = f"entry point 'broken' = '{value}' of distribution pivot_broken 1.0 (group pivot_testbed.methods): "
    with pytest.raises(PluginError) as caught:
        method_names()
    assert str(caught.value).startswith(where)
    assert caught.match(problem)


@pytest.mark.usefixtures("fresh_registry")
def test_an_entry_point_may_not_take_a_shipped_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    install_distribution(tmp_path, "pivot_shadow", {"builtin": "shadow_specs:SPEC"}, {
        "shadow_specs": SPEC_MODULE.format(name="builtin")
    })  # fmt: skip
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(
        MethodRegistryError,
        match=r"two methods named 'builtin': from pivot-testbed's own list and from entry point 'builtin' = "
        r"'shadow_specs:SPEC' of distribution pivot_shadow 1.0",
    ):
        method_spec("builtin")
