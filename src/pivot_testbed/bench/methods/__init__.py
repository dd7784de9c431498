"""Reconstruction methods for the benchmarks: the `Method` protocol, the registry and the built-in method.

    method = method_by_name("builtin")
    method.train(export_dir, work_dir, seed=0)
    method.render(export_dir, work_dir, read_eval_cameras(export_dir), renders_dir)

Other modules add methods with `register_method(name, factory)`.
"""

from pivot_testbed.bench.methods.builtin import BuiltinMethod, BuiltinSettings
from pivot_testbed.bench.methods.protocol import EvalCamera, EvalCamerasError, Method, read_eval_cameras
from pivot_testbed.bench.methods.registry import method_by_name, method_names, register_method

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
