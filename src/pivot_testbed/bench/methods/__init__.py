"""Reconstruction methods for the benchmarks: the `Method` protocol (`protocol`), the registry of method specs
(`registry`, `method_spec`), the built-in method (`builtin/`), the oracle, gsplat and nerfstudio's methods.

    method = method_by_name("builtin")
    method.train(export_dir, work_dir, seed=0)
    method.render(export_dir, work_dir, read_eval_cameras(export_dir), renders_dir)

The names below are loaded on first use, so that importing the registry (a spec lookup) stays free of the
methods' own imports (torch, pycolmap, the synthetic world). Another package adds a method by an entry point
(docs/methods.md).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pivot_testbed.bench.methods.builtin.method import BuiltinMethod, BuiltinSettings
    from pivot_testbed.bench.methods.protocol import EvalCamera, EvalCamerasError, Method, read_eval_cameras
    from pivot_testbed.bench.methods.registry import method_by_name, method_names, register_method

_EXPORTS = {
    "BuiltinMethod": "pivot_testbed.bench.methods.builtin.method",
    "BuiltinSettings": "pivot_testbed.bench.methods.builtin.method",
    "EvalCamera": "pivot_testbed.bench.methods.protocol",
    "EvalCamerasError": "pivot_testbed.bench.methods.protocol",
    "Method": "pivot_testbed.bench.methods.protocol",
    "read_eval_cameras": "pivot_testbed.bench.methods.protocol",
    "method_by_name": "pivot_testbed.bench.methods.registry",
    "method_names": "pivot_testbed.bench.methods.registry",
    "register_method": "pivot_testbed.bench.methods.registry",
}

__all__ = [
    "BuiltinMethod",
    "BuiltinSettings",
    "EvalCamera",
    "EvalCamerasError",
    "Method",
    "method_by_name",
    "method_names",
    "read_eval_cameras",
    "register_method",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
