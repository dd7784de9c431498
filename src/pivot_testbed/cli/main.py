"""The `pivot` command line: a thin layer over the package's functions.

User mistakes (a bad file, an unknown trajectory, a wrong option) print one line and exit with
status 2; set `PIVOT_DEBUG=1` to see the traceback instead.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import typer

from pivot_testbed import __version__
from pivot_testbed.cli import (
    bench_command,
    calibrate,
    demo_command,
    export_command,
    import_command,
    process_command,
    scene_commands,
    synth_command,
    view_command,
)
from pivot_testbed.cli.errors import user_errors

app = typer.Typer(
    name="pivot",
    help="PIVOT testbed: multi-trajectory scenes, measured vs optimized poses and intrinsics, benchmarks BM1-BM3.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"pivot-testbed {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """PIVOT testbed."""


def _register(target: typer.Typer, name: str, command: Callable[..., Any]) -> None:
    target.command(name)(user_errors(command))


_register(app, "schema", scene_commands.schema)
_register(app, "info", scene_commands.info)
_register(app, "distance", scene_commands.distance)
_register(app, "process", process_command.process)
_register(app, "export", export_command.export)
_register(app, "calibrate", calibrate.calibrate)
_register(app, "demo", demo_command.demo)
_register(app, "synth", synth_command.synth)
_register(app, "view", view_command.view)
_register(app, "import-v1", import_command.import_v1)
app.add_typer(bench_command.bench_app, name="bench")


def main() -> None:
    """Console-script entry point."""
    app()
