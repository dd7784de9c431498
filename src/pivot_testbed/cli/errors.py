"""Which exceptions are user mistakes (printed as one line, exit status 2) rather than bugs (a traceback).

Every `OSError` counts as one: a read-only or full disk, an unreadable or truncated file, a closed or full
standard output are faults of the surroundings, not of the package, and the message names the file.
"""

from __future__ import annotations

import functools
import os
import sys
import traceback
from collections.abc import Callable
from typing import ParamSpec, TypeVar

import typer
from rich.console import Console
from rich.markup import escape

UserError = (ValueError, KeyError, OSError)
"""Bad input raises one of these with a message naming the file, frame or field (`OSError`: see the module)."""

P = ParamSpec("P")
R = TypeVar("R")


def _stdout_broken() -> bool:
    """Whether standard output cannot take what is waiting in its buffer; if so, it is pointed at /dev/null.

    Pointing it there lets the interpreter's own flush at exit succeed instead of printing a second error.
    """
    try:
        sys.stdout.flush()
        return False
    except (OSError, ValueError):
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return True


def _raised_writing_console(error: OSError) -> bool:
    """Whether `error` came from printing (typer's click or rich writing to the terminal's streams)."""
    modules = (frame.f_globals.get("__name__", "") for frame, _ in traceback.walk_tb(error.__traceback__))
    return any(name.startswith(("click", "typer", "rich")) for name in modules)


def describe_os_error(error: OSError) -> str:
    """`<file>: <reason>` for a system error (`<file> -> <other file>` for a rename), else its own message.

    An error raised by the package itself (`FileNotFoundError("x.json: file not found")`) keeps its
    message; a system error names the file and the reason (`/out/scene.json: Read-only file system`).
    """
    if error.strerror is None:
        return str(error)
    if error.filename is None:
        _stdout_broken()
        where = "standard output" if _raised_writing_console(error) else "(no file named)"
        return f"{where}: {error.strerror}"
    where = os.fsdecode(error.filename)
    if error.filename2 is not None:
        where += f" -> {os.fsdecode(error.filename2)}"
    return f"{where}: {error.strerror}"


def user_message(error: BaseException) -> str:
    if isinstance(error, OSError):
        return describe_os_error(error)
    if isinstance(error, KeyError) and error.args:
        return str(error.args[0])
    return str(error)


def user_errors(command: Callable[P, R]) -> Callable[P, R]:
    """Wrap a command so a user mistake prints `error: ...` and exits 2; `PIVOT_DEBUG=1` re-raises."""

    @functools.wraps(command)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            result = command(*args, **kwargs)
        except UserError as error:
            if os.environ.get("PIVOT_DEBUG"):
                raise
            Console(stderr=True).print(
                f"[bold red]error:[/] {escape(user_message(error))}", highlight=False, soft_wrap=True
            )
            raise typer.Exit(2) from None
        if _stdout_broken():  # output still buffered when the command returned
            Console(stderr=True).print("[bold red]error:[/] standard output: could not be written", highlight=False)
            raise typer.Exit(2)
        return result

    return wrapper
