"""`pivot view`: serve a scene in the interactive viewer until interrupted."""

from __future__ import annotations

import threading
from typing import Annotated

import typer

from pivot_testbed.cli.scene_commands import SceneArg

LOCALHOST = "127.0.0.1"


def view(
    scene_path: SceneArg,
    port: Annotated[
        int, typer.Option(help="Port to serve on, 1-65535 (0: any free port; a taken port moves up).", min=0, max=65535)
    ] = 8080,
    host: Annotated[
        str,
        typer.Option(
            help="Interface to bind (an IP address or a resolvable name); 0.0.0.0 lets other machines connect."
        ),
    ] = LOCALHOST,
    point_budget: Annotated[
        int, typer.Option(help="Most points drawn at first (a fixed random sample; the slider raises it).", min=0)
    ] = 300_000,  # ViewerConfig.point_budget (viser is imported only when the viewer starts)
    frustum_budget: Annotated[int, typer.Option(help="Most frames drawn with frustums.", min=0)] = 2_000,
) -> None:
    """Open a scene in the browser: points, measured / optimized (/ true) frustums, errors and statistics."""
    from pivot_testbed.viewer import ViewerConfig, start_viewer

    config = ViewerConfig(host=host, port=port, point_budget=point_budget, frustum_budget=frustum_budget)
    viewer = start_viewer(scene_path, config)
    try:  # from before the URL is printed: a Ctrl+C right after it (a script that read it) still stops cleanly
        if host != LOCALHOST:
            typer.echo(f"warning: serving on {host}: anyone who can reach this machine can open the viewer", err=True)
        typer.echo(f"pivot view: {viewer.data.scene.name!r} at {viewer.url} (Ctrl+C to stop)")
        stop = threading.Event()
        while not stop.wait(0.5):  # a timed wait: an untimed one can miss Ctrl+C while background threads run
            pass
    except KeyboardInterrupt:
        typer.echo("stopping")
    finally:
        viewer.stop()
