"""`pivot view` with a bad `--port` or `--host`, or a server that cannot start (issue 21): exit 2 within
seconds, the option named, never a hang (each command runs in a child process with a hard timeout)."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pivot_testbed.viewer import ViewerConfig, start_viewer
from pivot_testbed.viewer.app import ViewerStartError, check_address, serve

from ..viewer.conftest import write_viewer_scene

RETURN_WITHIN_S = 30.0
"""A hang is a child still running after this (a normal refusal takes a second or two, imports included)."""


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_viewer_scene(tmp_path_factory.mktemp("view") / "scene", frames_per_trajectory=3)


def _pivot_view(scene: Path, *options: str) -> tuple[int, str, float]:
    command = [sys.executable, "-c", "from pivot_testbed.cli.main import main; main()", "view", str(scene), *options]
    start = time.monotonic()
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=RETURN_WITHIN_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f"pivot view {' '.join(options)} still running after {RETURN_WITHIN_S:g} s (a hang)")
    return done.returncode, done.stdout + done.stderr, time.monotonic() - start


BAD_OPTIONS: dict[str, tuple[list[str], str]] = {
    "port-70000": (["--port", "70000"], "--port"),
    "port-65536": (["--port", "65536"], "--port"),
    "port-negative": (["--port", "-1"], "--port"),
    "port-huge": (["--port", "99999999999"], "--port"),
    "port-not-a-number": (["--port", "eighty"], "--port"),
    "host-not-a-host": (["--host", "not a host!"], "--host 'not a host!'"),
    "host-empty": (["--host", ""], "--host ''"),
    "host-bad-octet": (["--host", "256.0.0.1"], "--host '256.0.0.1'"),
    "host-five-octets": (["--host", "10.0.0.0.1"], "--host '10.0.0.0.1'"),
    "host-url": (["--host", "http://127.0.0.1"], "--host 'http://127.0.0.1'"),
    "host-label-too-long": (["--host", "a" * 300], "not an IP address or a name this machine resolves"),
    "host-not-this-machine": (["--host", "192.0.2.1"], "cannot serve on 192.0.2.1"),
}


@pytest.mark.parametrize("name", sorted(BAD_OPTIONS))
def test_bad_option_is_refused_before_the_server_starts(name: str, scene: Path) -> None:
    options, named = BAD_OPTIONS[name]
    status, output, _ = _pivot_view(scene, *options)
    assert status == 2, output
    assert named in output and "Traceback" not in output, output
    assert "pivot view: 'example' at" not in output  # never served


def test_server_thread_failure_ends_the_command(scene: Path) -> None:
    """The top port taken: viser moves up to 65536, its thread dies; the command says so and exits 2."""
    with socket.socket() as taken:
        try:
            taken.bind(("127.0.0.1", 65535))
        except OSError:
            pytest.skip("port 65535 is in use on this machine")
        taken.listen()
        status, output, seconds = _pivot_view(scene, "--port", "65535")
    assert status == 2, output
    assert "the viewer's server on 127.0.0.1:65535 did not start" in output and "Traceback" not in output
    assert seconds < RETURN_WITHIN_S


def test_taken_port_moves_up(scene: Path) -> None:
    """A taken port is no error: the viewer serves on the next free one (as `--help` says)."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        viewer = start_viewer(scene, ViewerConfig(port=port))
        try:
            assert viewer.server.get_port() > port
        finally:
            viewer.stop()


@pytest.mark.parametrize(
    ("host", "port", "message"),
    [
        ("127.0.0.1", 70000, "--port 70000: expected a port from 1 to 65535"),
        ("127.0.0.1", -5, "--port -5"),
        ("not a host!", 8080, "--host 'not a host!'"),
        ("192.0.2.1", 0, "--host '192.0.2.1': this machine cannot serve on 192.0.2.1"),
    ],
)
def test_check_address_names_the_option(host: str, port: int, message: str) -> None:
    with pytest.raises(ValueError, match="^" + message.replace("(", r"\(")):
        check_address(host, port)


@pytest.mark.parametrize(("host", "port"), [("127.0.0.1", 0), ("localhost", 0), ("0.0.0.0", 0), ("127.0.0.1", 65535)])
def test_check_address_accepts_good_ones(host: str, port: int) -> None:
    check_address(host, port)


def test_serve_reports_a_failed_thread_in_time() -> None:
    """`serve` itself, on a port no socket can have: the thread's OverflowError, not a wait."""
    start = time.monotonic()
    with pytest.raises(ViewerStartError, match="OverflowError"):
        serve("127.0.0.1", 70000, "test")
    assert time.monotonic() - start < 10.0
