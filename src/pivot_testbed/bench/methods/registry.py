"""Methods by name: `method_by_name("builtin")`. Registration is open, so other modules (the nerfstudio
methods, a user's plugin) add theirs with `register_method` without this module knowing them.

A factory registered with `takes_benchmark=True` also gets the benchmark family a run belongs to
(`benchmark="BM1"`), for methods whose defaults differ per family (nerfstudio's iterations in PIVOT v1);
the others are built the same way for every family. One registered with `needs_ground_truth=True` (the
oracle) runs on synthetic scenes only; the benchmark plan drops it on the others and says so.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pivot_testbed.bench.methods.builtin import BuiltinMethod
from pivot_testbed.bench.methods.gsplat.method import GsplatMethod
from pivot_testbed.bench.methods.nerfstudio import NERFSTUDIO_FACTORIES
from pivot_testbed.bench.methods.oracle import OracleMethod
from pivot_testbed.bench.methods.protocol import Method

MethodFactory = Callable[..., Method]
"""Builds a method from keyword options (e.g. `BuiltinMethod.from_options`)."""

_FACTORIES: dict[str, MethodFactory] = {}
_TAKES_BENCHMARK: set[str] = set()
_NEEDS_GROUND_TRUTH: set[str] = set()


def register_method(
    name: str,
    factory: MethodFactory,
    replace: bool = False,
    takes_benchmark: bool = False,
    needs_ground_truth: bool = False,
) -> None:
    """Make `method_by_name(name, **options)` call `factory(**options)` (plus `benchmark=` if `takes_benchmark`).

    Registering a taken name is an error unless `replace` (so two plugins cannot silently shadow each other).
    """
    if not name or name != name.strip():
        raise ValueError(f"method name must be a non-empty word, got {name!r}")
    if name in _FACTORIES and not replace:
        raise ValueError(f"method {name!r} is already registered (pass replace=True to override it)")
    _FACTORIES[name] = factory
    _TAKES_BENCHMARK.discard(name)
    _NEEDS_GROUND_TRUTH.discard(name)
    if takes_benchmark:
        _TAKES_BENCHMARK.add(name)
    if needs_ground_truth:
        _NEEDS_GROUND_TRUTH.add(name)


def needs_ground_truth(name: str) -> bool:
    """Whether the method registered as `name` runs on synthetic scenes only (it reads their ground truth)."""
    return name in _NEEDS_GROUND_TRUTH


def method_names() -> list[str]:
    """The registered names, sorted."""
    return sorted(_FACTORIES)


def method_by_name(name: str, benchmark: str | None = None, **options: Any) -> Method:
    """A new instance of the method registered as `name`, configured by `options` (and `benchmark`, the run's
    family, for a factory that takes it).

    Raises ValueError naming the known methods for an unknown name, and passes on the factory's error
    for an unknown or invalid option.
    """
    factory = _FACTORIES.get(name)
    if factory is None:
        raise ValueError(f"unknown method {name!r}: known methods are {', '.join(sorted(_FACTORIES))}")
    if benchmark is not None and name in _TAKES_BENCHMARK:
        return factory(benchmark=benchmark, **options)
    return factory(**options)


register_method(BuiltinMethod.name, BuiltinMethod.from_options)
register_method(OracleMethod.name, OracleMethod.from_options, needs_ground_truth=True)
register_method(GsplatMethod.name, GsplatMethod.from_options)
for _name, _factory in NERFSTUDIO_FACTORIES.items():
    register_method(_name, _factory, takes_benchmark=True)
