"""Plugins: objects named by an import string (`package.module:attribute`), and specs other distributions declare
in an entry-point group. The method registry (`bench.methods.registry`) and the capture-adapter registry
(`capture.adapter`) find their specs here, so a plugin's errors read the same in both.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from importlib.metadata import EntryPoint

T = TypeVar("T")


class PluginError(ValueError):
    """An import string or entry point that gives no usable object; the message names where it came from."""


def check_import_string(value: str, what: str) -> None:
    """`value` has the form `package.module:attribute` (the attribute may be dotted); PluginError naming `what`."""
    module, colon, attribute = value.partition(":")
    if not colon or not module or not attribute:
        raise PluginError(f"{what} must be 'package.module:attribute', got {value!r}")


def import_object(value: str, what: str) -> Any:
    """The object `package.module:attribute` names; PluginError naming `what` and `value` when it cannot."""
    check_import_string(value, what)
    module_name, _, attribute = value.partition(":")
    try:
        target: Any = importlib.import_module(module_name)
        for part in attribute.split("."):
            target = getattr(target, part)
    except (ImportError, AttributeError) as error:
        raise PluginError(f"{what}: cannot import {value!r}: {error}") from error
    return target


def entry_point_source(entry: EntryPoint) -> str:
    """`entry point NAME = VALUE of distribution DIST VERSION (group GROUP)`, for messages."""
    dist = entry.dist
    distribution = "an unknown distribution" if dist is None else f"distribution {dist.name} {dist.version}"
    return f"entry point {entry.name!r} = {entry.value!r} of {distribution} (group {entry.group})"


def entry_point_specs(group: str, kind: type[T]) -> list[tuple[EntryPoint, T]]:
    """Every entry point of `group` in the installed distributions, loaded, with the `kind` object it names.

    PluginError naming the entry point and its distribution when one cannot be loaded (any error of its import)
    or names something other than a `kind`.
    """
    from importlib.metadata import entry_points  # 70 ms to import: only when specs are looked up

    found = []
    for entry in entry_points(group=group):
        source = entry_point_source(entry)
        try:
            value = entry.load()
        except Exception as error:  # a plugin's import can fail in any way: say which plugin it was
            raise PluginError(f"{source}: cannot load it: {type(error).__name__}: {error}") from error
        if not isinstance(value, kind):
            raise PluginError(f"{source}: expected a {kind.__name__}, got {type(value).__name__}")
        found.append((entry, value))
    return found
