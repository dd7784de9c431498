"""Methods by name: `method_spec("builtin")` (what it can do), `method_by_name("builtin", **options)` (an instance).

The specs are this project's own list (`PROJECT_METHODS`) and every `MethodSpec` another installed distribution
names in the entry-point group `pivot_testbed.methods` (docs/methods.md), found on first use. Nothing here
imports a method: a spec's factory is imported when `method_by_name` builds one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from pivot_testbed.bench.methods.method_spec import Environment, Gpus, MethodSpec
from pivot_testbed.entry_points import PluginError, entry_point_source, entry_point_specs

if TYPE_CHECKING:
    from pivot_testbed.bench.methods.protocol import Method

ENTRY_POINT_GROUP = "pivot_testbed.methods"
"""`[project.entry-points."pivot_testbed.methods"] NAME = "package.module:SPEC"`: SPEC a `MethodSpec` named NAME."""

PROJECT_METHODS = (
    MethodSpec("builtin", "pivot_testbed.bench.methods.builtin.method:BuiltinMethod.from_options", "colmap"),
    MethodSpec(
        "oracle", "pivot_testbed.bench.methods.oracle:OracleMethod.from_options", "colmap", needs_ground_truth=True
    ),
    MethodSpec(
        "gsplat", "pivot_testbed.bench.methods.gsplat.method:GsplatMethod.from_options", "colmap", gpus=Gpus.WHEN_ASKED
    ),
    *(
        MethodSpec(
            model,
            f"pivot_testbed.bench.methods.nerfstudio:{model}",
            "nerfstudio",
            mixed_models="per-frame",  # the pivot-data dataparser reads per-frame camera models
            takes_benchmark=True,  # PIVOT v1's iterations differ per benchmark
            gpus=Gpus.ALWAYS,
            environment=Environment.NERFSTUDIO,
            downscale_setting="downscale_factor",
        )
        for model in ("nerfacto", "splatfacto")
    ),
)
"""The methods this package ships."""
PROJECT_SOURCE = "pivot-testbed's own list"


class MethodRegistryError(PluginError):
    """Two specs with one name, or an entry point named otherwise than its spec; the message says where from."""


class UnknownMethodError(ValueError):
    """No spec has this name; the message lists the known ones."""


_specs: dict[str, MethodSpec] | None = None
"""Every spec by name, found on first use (`_found`)."""
_sources: dict[str, str] = {}
"""Where each spec came from, for messages."""


def _add(specs: dict[str, MethodSpec], spec: MethodSpec, source: str, replace: bool = False) -> None:
    if spec.name in specs and not replace:
        raise MethodRegistryError(f"two methods named {spec.name!r}: from {_sources[spec.name]} and from {source}")
    specs[spec.name] = spec
    _sources[spec.name] = source


def _found() -> dict[str, MethodSpec]:
    global _specs
    if _specs is None:
        specs: dict[str, MethodSpec] = {}
        _sources.clear()
        for spec in PROJECT_METHODS:
            _add(specs, spec, PROJECT_SOURCE)
        for entry, spec in entry_point_specs(ENTRY_POINT_GROUP, MethodSpec):
            source = entry_point_source(entry)
            if spec.name != entry.name:
                raise MethodRegistryError(
                    f"{source}: its spec names method {spec.name!r}; name the entry point the same"
                )
            _add(specs, spec, source)
        _specs = specs
    return _specs


def register_method(spec: MethodSpec, replace: bool = False) -> None:
    """Add a spec in this process only (a notebook, a test); an installed package uses the entry point.

    A taken name is an error unless `replace`, so two plugins cannot silently shadow each other.
    """
    _add(_found(), spec, "register_method", replace)


def method_names() -> list[str]:
    """The known method names, sorted."""
    return sorted(_found())


def method_spec(name: str) -> MethodSpec:
    """The spec named `name`; UnknownMethodError listing the known methods for any other name."""
    specs = _found()
    spec = specs.get(name)
    if spec is None:
        raise UnknownMethodError(f"unknown method {name!r}: known methods are {', '.join(sorted(specs))}")
    return spec


def method_by_name(name: str, benchmark: str | None = None, **options: Any) -> Method:
    """A new instance of the method `name`, configured by `options` (and `benchmark`, the run's family, for a
    spec that `takes_benchmark`).

    Raises UnknownMethodError for an unknown name, PluginError when the factory cannot be imported, and passes
    on the factory's ValueError for an unknown or invalid option.
    """
    spec = method_spec(name)
    factory = spec.load_factory()
    if benchmark is not None and spec.takes_benchmark:
        return factory(benchmark=benchmark, **options)
    return factory(**options)
