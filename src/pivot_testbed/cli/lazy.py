"""A command group whose commands are imported when one of them runs, not when `pivot` starts.

Each command is named by an import string (`module:attribute`) and its one-line help. Listing the
commands (`pivot --help`) shows that line without importing anything; running or asking for the help of
one command (`pivot info ...`, `pivot info --help`) imports its module, and only its module. That keeps
`pivot --version` and `pivot --help` free of torch, pycolmap, trimesh and OpenCV, which some commands'
modules import.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import typer
import typer.core
import typer.main

from pivot_testbed.cli.errors import user_errors

if TYPE_CHECKING:  # the click that typer runs on (typer 0.29 vendors its own)
    from typer._click import Command, Context


@dataclass(frozen=True)
class LazyCommand:
    target: str
    """`package.module:attribute`: a command function, or a `typer.Typer` sub-app (a command group)."""
    short_help: str
    """What `pivot --help` lists; tests/cli/test_cli_imports.py checks it against the command's own help."""


def load_command(name: str, entry: LazyCommand) -> Command:
    """Import the target and build its click command (a function gets the user-error wrapper)."""
    module_name, _, attribute = entry.target.partition(":")
    target = getattr(importlib.import_module(module_name), attribute)
    if isinstance(target, typer.Typer):
        group = typer.main.get_group(target)
        group.name = name
        return group
    single = typer.Typer(add_completion=False)
    single.command(name)(user_errors(target))
    return typer.main.get_command(single)


class LazyGroup(typer.core.TyperGroup):
    """A Typer group listing `lazy_commands` by their short help, importing one only to run it."""

    lazy_commands: ClassVar[dict[str, LazyCommand]] = {}

    def __init__(self, **attrs: Any) -> None:
        super().__init__(**attrs)
        self._loaded: dict[str, Command] = {}
        for name, entry in self.lazy_commands.items():
            # What the help listing reads: the name and the line; never invoked (resolve_command swaps it).
            placeholder = typer.core.TyperCommand(name=name, short_help=entry.short_help, help=entry.short_help)
            self.commands.setdefault(name, placeholder)

    def resolve_command(self, ctx: Context, args: list[str]) -> tuple[str | None, Command | None, list[str]]:
        name, command, rest = super().resolve_command(ctx, args)
        if name is not None and name in self.lazy_commands:
            return name, self.real_command(name), rest
        return name, command, rest

    def real_command(self, name: str) -> Command:
        """The command itself (imported on first use)."""
        if name not in self._loaded:
            self._loaded[name] = load_command(name, self.lazy_commands[name])
        return self._loaded[name]
