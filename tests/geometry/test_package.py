"""`pivot_testbed.geometry` re-exports the public API of every geometry module."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil

import pivot_testbed.geometry as geometry


def _public_names(module_name: str) -> set[str]:
    """Top-level functions, classes and UPPER_CASE constants a module defines itself (not imports)."""
    module = importlib.import_module(module_name)
    defined: set[str] = set()
    for node in ast.parse(inspect.getsource(module)).body:
        if isinstance(node, ast.FunctionDef | ast.ClassDef):
            defined.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            defined.add(node.target.id)
        elif isinstance(node, ast.Assign):
            defined.update(target.id for target in node.targets if isinstance(target, ast.Name))
    return {
        name
        for name in defined
        if not name.startswith("_")
        and (name.isupper() or inspect.isfunction(getattr(module, name)) or inspect.isclass(getattr(module, name)))
    }


def test_every_public_name_is_re_exported() -> None:
    exported = set(geometry.__all__)
    for info in pkgutil.iter_modules(geometry.__path__):
        missing = _public_names(f"{geometry.__name__}.{info.name}") - exported
        assert not missing, f"pivot_testbed.geometry does not re-export {sorted(missing)} of {info.name}"


def test_all_names_resolve() -> None:
    for name in geometry.__all__:
        assert hasattr(geometry, name), name
    assert len(set(geometry.__all__)) == len(geometry.__all__)
