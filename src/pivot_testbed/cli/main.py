"""The `pivot` command line: a thin layer over the package's functions.

User mistakes (a bad file, an unknown trajectory, a wrong option) print one line and exit with
status 2; set `PIVOT_DEBUG=1` to see the traceback instead.

Commands are imported when they run (see `cli.lazy`): this module imports only typer and rich, so
`pivot --version` and `pivot --help` start in a fraction of a second.
"""

from __future__ import annotations

import typer

from pivot_testbed.cli.lazy import LazyCommand, LazyGroup

COMMANDS = {
    "schema": LazyCommand(
        "pivot_testbed.cli.scene_commands:schema",
        "Print the JSON Schema of scene.json, or of another document (also published in schemas/).",
    ),
    "info": LazyCommand(
        "pivot_testbed.cli.scene_commands:info",
        "Summarise a scene: trajectories, frames per trajectory, registration, the pose and intrinsics sources.",
    ),
    "distance": LazyCommand(
        "pivot_testbed.cli.distance_command:distance",
        "Print the trajectory-by-trajectory directed pose Chamfer matrix D(row -> column).",
    ),
    "process": LazyCommand(
        "pivot_testbed.cli.process_command:process",
        "Turn a raw capture into a processed scene: frames, measured poses, SfM, statistics, scene.json.",
    ),
    "export": LazyCommand(
        "pivot_testbed.cli.export_command:export",
        "Export a scene under one condition for nerfstudio or a COLMAP-reading trainer (gsplat, 3DGS).",
    ),
    "calibrate": LazyCommand(
        "pivot_testbed.cli.calibrate:calibrate",
        "Calibrate a camera from chessboard or ChArUco views and write a PIVOT v1 calibration file.",
    ),
    "demo": LazyCommand(
        "pivot_testbed.cli.demo_command:demo",
        "Capture a synthetic scene, process it, run BM1-BM3 with the built-in method, and write the report.",
    ),
    "synth": LazyCommand(
        "pivot_testbed.cli.synth_command:synth",
        "Simulate a DJI Mini 4 Pro capture of a procedural world: the drone's raw files, plus ground truth.",
    ),
    "view": LazyCommand(
        "pivot_testbed.cli.view_command:view",
        "Open a scene in the browser: points, measured / optimized (/ true) frustums, errors and statistics.",
    ),
    "import-v1": LazyCommand(
        "pivot_testbed.cli.import_command:import_v1",
        "Import a processed PIVOT v1 scene: NED world -> ENU, OpenGL camera axes -> OpenCV, statistics recomputed.",
    ),
    "bench": LazyCommand(
        "pivot_testbed.cli.bench_command:bench_app", "Run, score, collect and report the PIVOT benchmarks BM1-BM3."
    ),
}
"""Every `pivot` command: where it lives and the line `pivot --help` shows for it."""


class PivotGroup(LazyGroup):
    lazy_commands = COMMANDS


app = typer.Typer(
    name="pivot",
    cls=PivotGroup,
    help="PIVOT testbed: multi-trajectory scenes, measured vs optimized poses and intrinsics, benchmarks BM1-BM3.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        from pivot_testbed import __version__

        typer.echo(f"pivot-testbed {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """PIVOT testbed."""


def main() -> None:
    """Console-script entry point."""
    app()
