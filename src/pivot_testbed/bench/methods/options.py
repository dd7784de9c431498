"""A method's options (the spec's `[method_options.NAME]` table, `--method-option NAME.KEY=VALUE`) as its typed
settings: one way for every method, so every method names a bad option the same way.

    settings = settings_from_options(GsplatSettings, options, "gsplat")

The settings are a dataclass. An option that is no field is refused, naming it and the known ones; a field
whose type is a dataclass takes an instance or a dict of its fields (None too where the type allows it); an
enum field takes its value; a tuple field takes a list. The dataclass's own `__post_init__` checks the values.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Collection, Mapping
from enum import Enum
from typing import Any, TypeVar, Union, get_args, get_origin, get_type_hints

T = TypeVar("T")


def _accepted(annotation: Any) -> tuple[list[Any], bool]:
    """The types a field's annotation names, and whether it allows None."""
    if get_origin(annotation) in (Union, types.UnionType):
        kinds = list(get_args(annotation))
        return [k for k in kinds if k is not type(None)], type(None) in kinds
    return [annotation], False


def _nested(kind: type[Any], value: Any, method: str, name: str) -> Any:
    """A dataclass field's value from an instance or a dict of its fields; ValueError naming unknown fields."""
    if isinstance(value, kind):
        return value
    if not isinstance(value, dict):
        raise ValueError(f"{method} option {name!r}: expected a {kind.__name__} or a dict of its fields")
    known = {f.name for f in dataclasses.fields(kind)}
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(f"{method} option {name!r}: unknown fields {unknown}; known: {sorted(known)}")
    return kind(**value)


def _convert(annotation: Any, value: Any, method: str, name: str) -> Any:
    kinds, optional = _accepted(annotation)
    if value is None and optional:
        return None
    kind = kinds[0] if len(kinds) == 1 else None
    if isinstance(kind, type) and dataclasses.is_dataclass(kind):
        return _nested(kind, value, method, name)
    if isinstance(kind, type) and issubclass(kind, Enum):
        try:
            return kind(value)
        except ValueError:
            known = [member.value for member in kind]
            raise ValueError(f"{method} option {name!r}: expected one of {known}, got {value!r}") from None
    if (kind is tuple or get_origin(kind) is tuple) and isinstance(value, list):
        return tuple(value)
    return value


def settings_from_options(
    kind: type[T],
    options: Mapping[str, Any],
    method: str,
    fixed: Mapping[str, Any] | None = None,
    also_known: Collection[str] = (),
) -> T:
    """`kind(**options)` with each option checked and converted (see the module docstring).

    `method` names the method in messages. `fixed`: fields the factory sets itself (not options, e.g. nerfstudio's
    `model`). `also_known`: options the factory takes before this call (listed among the known ones).
    ValueError: `unknown METHOD options [...]; known: [...]`, or `METHOD option 'NAME': ...`.
    """
    if not dataclasses.is_dataclass(kind):
        raise TypeError(f"{kind!r} is not a dataclass")
    fixed = dict(fixed or {})
    hints = get_type_hints(kind)
    known = {f.name for f in dataclasses.fields(kind) if f.init and f.name not in fixed}
    unknown = sorted(set(options) - known)
    if unknown:
        raise ValueError(f"unknown {method} options {unknown}; known: {sorted(known | set(also_known))}")
    values = {name: _convert(hints[name], value, method, name) for name, value in options.items()}
    return kind(**fixed, **values)
