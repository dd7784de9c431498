"""The order of imports: every import of `pivot_testbed` points down its layers (docs/architecture.md), no
two packages import each other, and Pillow writes PNGs whatever order the package loads pycolmap in.

The layer rules are per package: a module falls under the rule of the package it is in, so a module added
to `bench/` or `export/` is checked without editing this file; a new top-level package must be given a
layer here (and in docs/architecture.md) before the test passes.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "pivot_testbed"

LAYERS: tuple[frozenset[str], ...] = (
    frozenset({"", "fsutil", "jsonio", "progress", "entry_points"}),
    frozenset({"geometry", "documents"}),
    frozenset({"scene", "metrics"}),
    frozenset({"distance"}),
    frozenset({"compat"}),
    frozenset({"synth", "capture", "calibration", "sfm"}),
    frozenset({"process", "export"}),
    frozenset({"bench", "viewer"}),
    frozenset({"demo", "schemas"}),
    frozenset({"cli"}),
)
"""Bottom first. A module may import its own package and any package of a lower layer, never one of its own
layer or above (so two packages of one layer are independent, and no import circle can form between
packages). `""` is the package's own `__init__` (the version)."""

LAYER_OF = {unit: index for index, layer in enumerate(LAYERS) for unit in layer}


@dataclass(frozen=True)
class Import:
    module: str
    """The importing module, e.g. `pivot_testbed.bench.runner`."""
    target: str
    """The module imported, e.g. `pivot_testbed.export.api`."""
    where: str
    """`file:line` of the import statement."""


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def source_modules() -> dict[str, Path]:
    return {module_name(path): path for path in sorted((SRC / PACKAGE).rglob("*.py"))}


def imports_in(text: str, module: str, is_package: bool, modules: set[str], file: str) -> Iterator[Import]:
    """Every import of a `pivot_testbed` module in one module's source: module level, in functions and under
    `TYPE_CHECKING` alike (a type annotation is a dependency too)."""
    yield from _imports(ast.walk(ast.parse(text, filename=file)), module, is_package, modules, file)


def _runs_on_import(statement: ast.stmt) -> bool:
    """Whether a module-level statement runs when the module is imported (not an `if TYPE_CHECKING:` block)."""
    return not (isinstance(statement, ast.If) and "TYPE_CHECKING" in ast.unparse(statement.test))


def imports_on_load(text: str, module: str, is_package: bool, modules: set[str], file: str) -> Iterator[Import]:
    """The imports that run when the module is loaded: module level, outside functions and `TYPE_CHECKING`."""
    statements = [s for s in ast.parse(text, filename=file).body if _runs_on_import(s)]
    nodes = (n for s in statements if not isinstance(s, ast.FunctionDef | ast.ClassDef) for n in ast.walk(s))
    yield from _imports(nodes, module, is_package, modules, file)


def _imports(nodes: Iterator[ast.AST], module: str, is_package: bool, modules: set[str], file: str) -> Iterator[Import]:
    package = module if is_package else module.rpartition(".")[0]
    for node in nodes:
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            # `from pivot_testbed import jsonio` imports the module `pivot_testbed.jsonio`.
            names = [f"{source}.{a.name}" if f"{source}.{a.name}" in modules else source for a in node.names]
        else:
            continue
        for name in names:
            if name == PACKAGE or name.startswith(PACKAGE + "."):
                yield Import(module, name, f"{file}:{node.lineno}")


def unit_of(module: str) -> str:
    """The layer unit a module belongs to: its top-level package or root module under `pivot_testbed`."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def all_imports(walk: Callable[..., Iterator[Import]] = imports_in) -> list[Import]:
    modules = source_modules()
    names = set(modules)
    found: list[Import] = []
    for module, path in modules.items():
        where = str(path.relative_to(SRC.parent))
        found.extend(walk(path.read_text(encoding="utf-8"), module, path.name == "__init__.py", names, where))
    return found


def layer_violations(imports: list[Import]) -> list[str]:
    wrong = []
    for found in imports:
        source, target = unit_of(found.module), unit_of(found.target)
        if source == target:
            continue
        if LAYER_OF[target] >= LAYER_OF[source]:
            relation = "the same layer as" if LAYER_OF[target] == LAYER_OF[source] else "a higher layer than"
            wrong.append(f"{found.where}: {found.module} imports {found.target} ({target} is {relation} {source})")
    return wrong


def package_circles(imports: list[Import]) -> list[str]:
    """Each circle of packages importing each other, once, from its smallest package name."""
    return circles_of(imports, unit_of)


def module_circles(imports: list[Import], modules: set[str]) -> list[str]:
    """Each circle of modules importing each other as they load (`from package import name` counts as an
    import of the package's `__init__` unless `name` is a module)."""

    def module_of(name: str) -> str:
        while name not in modules and "." in name:
            name = name.rpartition(".")[0]
        return name

    return circles_of(imports, module_of)


def circles_of(imports: list[Import], unit: Callable[[str], str]) -> list[str]:
    """Each circle of units (`unit` of each module) importing each other, once, from its smallest name."""
    edges: dict[str, set[str]] = {}
    for found in imports:
        source, target = unit(found.module), unit(found.target)
        if source != target:
            edges.setdefault(source, set()).add(target)
    circles = []
    for start in sorted(edges):
        path = [start]
        stack = [iter(sorted(edges[start]))]
        while stack:
            following = next(stack[-1], None)
            if following is None:
                stack.pop()
                path.pop()
            elif following == start:
                circles.append(" -> ".join([*path, start]))
            elif following not in path and following > start:
                path.append(following)
                stack.append(iter(sorted(edges.get(following, ()))))
    return circles


def test_every_package_has_a_layer() -> None:
    units = {unit_of(module) for module in source_modules()}
    missing = sorted(units - set(LAYER_OF))
    assert not missing, f"give these packages a layer in tests/test_import_order.py and docs/architecture.md: {missing}"


def test_imports_point_down_the_layers() -> None:
    wrong = layer_violations(all_imports())
    assert not wrong, "imports against the layers (docs/architecture.md):\n" + "\n".join(wrong)


def test_no_import_circle_between_packages() -> None:
    """What the layers imply, checked on its own so that a circle is named as one."""
    circles = package_circles(all_imports())
    assert not circles, "packages that import each other:\n" + "\n".join(circles)


def test_no_import_circle_between_modules_as_they_load() -> None:
    """A function-level import may point back (it runs later); the imports that run on load may not."""
    circles = module_circles(all_imports(imports_on_load), set(source_modules()))
    assert not circles, "modules that import each other as they load:\n" + "\n".join(circles)


def test_the_checks_name_an_upward_import_and_a_circle() -> None:
    upward = Import("pivot_testbed.geometry.camera", "pivot_testbed.scene.model", "camera.py:3")
    sideways = Import("pivot_testbed.process.pipeline", "pivot_testbed.export.api", "pipeline.py:9")
    downward = Import("pivot_testbed.scene.model", "pivot_testbed.geometry.camera", "model.py:5")
    assert layer_violations([upward, sideways, downward]) == [
        "camera.py:3: pivot_testbed.geometry.camera imports pivot_testbed.scene.model "
        "(scene is a higher layer than geometry)",
        "pipeline.py:9: pivot_testbed.process.pipeline imports pivot_testbed.export.api "
        "(export is the same layer as process)",
    ]
    assert package_circles([upward, downward, sideways]) == ["geometry -> scene -> geometry"]
    modules = {"pivot_testbed.geometry.camera", "pivot_testbed.scene.model", "pivot_testbed.scene"}
    back = Import("pivot_testbed.scene.model", "pivot_testbed.geometry.camera.focal", "model.py:5")
    assert module_circles([upward, back], modules) == [
        "pivot_testbed.geometry.camera -> pivot_testbed.scene.model -> pivot_testbed.geometry.camera"
    ]
    code = "import pivot_testbed.scene.model\n\ndef later():\n    import pivot_testbed.export.api\n"
    found = imports_on_load(code, "pivot_testbed.geometry.probe", False, set(source_modules()), "probe.py")
    assert [i.target for i in found] == ["pivot_testbed.scene.model"]


@pytest.mark.parametrize(
    ("code", "expected"),
    [
        ("from pivot_testbed.scene.model import Scene\n", "pivot_testbed.scene.model"),
        ("from pivot_testbed import jsonio\n", "pivot_testbed.jsonio"),
        ("def f():\n    from ..export import api\n", "pivot_testbed.export.api"),
        ("from . import frames\n", "pivot_testbed.geometry.frames"),
        (
            "from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n    import pivot_testbed.cli.main\n",
            "pivot_testbed.cli.main",
        ),
    ],
)
def test_the_walk_sees_every_kind_of_import(code: str, expected: str) -> None:
    """Absolute, `from package import module`, relative, function-level and type-checking imports."""
    found = list(imports_in(code, "pivot_testbed.geometry.probe", False, set(source_modules()), "probe.py"))
    assert [i.target for i in found] == [expected]


def test_png_encoding_survives_pycolmap() -> None:
    """Pillow writes PNGs after pycolmap is loaded, whatever the import order inside the package."""
    code = (
        "import pivot_testbed.sfm.database, io, numpy as np\n"
        "from PIL import Image\n"
        "buffer = io.BytesIO()\n"
        "Image.fromarray(np.zeros((64, 64, 3), np.uint8) + 7).save(buffer, format='PNG')\n"
        "print(len(buffer.getvalue()))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
