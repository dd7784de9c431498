"""Which exceptions are user mistakes (printed as one line, exit status 2) rather than bugs (a traceback)."""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from typing import ParamSpec, TypeVar

import typer
from rich.console import Console
from rich.markup import escape

UserError = (ValueError, KeyError, FileNotFoundError, FileExistsError, NotADirectoryError)
"""Bad input raises one of these with a message naming the file, frame or field."""

P = ParamSpec("P")
R = TypeVar("R")


def user_errors(command: Callable[P, R]) -> Callable[P, R]:
    """Wrap a command so a user mistake prints `error: ...` and exits 2; `PIVOT_DEBUG=1` re-raises."""

    @functools.wraps(command)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return command(*args, **kwargs)
        except UserError as error:
            if os.environ.get("PIVOT_DEBUG"):
                raise
            message = error.args[0] if isinstance(error, KeyError) and error.args else str(error)
            Console(stderr=True).print(f"[bold red]error:[/] {escape(str(message))}", highlight=False, soft_wrap=True)
            raise typer.Exit(2) from None

    return wrapper
