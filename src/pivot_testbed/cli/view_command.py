"""`pivot view`: serve a scene in the interactive viewer until interrupted."""

from __future__ import annotations

import signal
import threading
from typing import Annotated

import typer

from pivot_testbed.cli.scene_commands import SceneArg

LOCALHOST = "127.0.0.1"
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""What stops `pivot view` cleanly."""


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
    stop = threading.Event()
    # Ctrl+C (SIGINT) and SIGTERM stop the viewer through handlers of its own, set and unblocked before the URL
    # is printed: a process can inherit SIGINT ignored (a shell's background job) or blocked (a parent's signal
    # mask), and Python then never raises KeyboardInterrupt (seen in CI: the viewer outlived its SIGINT by 30 s,
    # its main thread still waiting below).
    previous = {sig: signal.signal(sig, lambda _signum, _frame: stop.set()) for sig in STOP_SIGNALS}
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    try:
        viewer = start_viewer(scene_path, config)
        try:
            if host != LOCALHOST:
                typer.echo(
                    f"warning: serving on {host}: anyone who can reach this machine can open the viewer", err=True
                )
            typer.echo(f"pivot view: {viewer.data.scene.name!r} at {viewer.url} (Ctrl+C to stop)")
            while not stop.wait(0.5):  # a timed wait: the handlers run in this thread, between waits
                pass
            typer.echo("stopping")
        finally:
            viewer.stop()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
