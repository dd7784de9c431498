"""`pivot view`: help, a user error, and a real run that serves the page on localhost until interrupted."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pivot_testbed.cli.main import app

runner = CliRunner()


def test_view_help() -> None:
    result = runner.invoke(app, ["view", "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0
    for option in ("--port", "--host", "--point-budget", "--frustum-budget", "127.0.0.1", "8080"):
        assert option in result.stdout


def test_view_of_a_missing_scene_is_a_user_error(tmp_path: Path) -> None:
    result = runner.invoke(app, ["view", str(tmp_path / "nowhere")])
    assert result.exit_code == 2 and "file not found" in result.output and "Traceback" not in result.output


INHERITED_SIGINT = {
    "default": "",
    "blocked": "import signal; signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}); ",
    "ignored": "import signal; signal.signal(signal.SIGINT, signal.SIG_IGN); ",
}
"""How the viewer's process may find SIGINT at its start: blocked by a parent's signal mask (what made it
outlive its SIGINT in CI), ignored as in a shell's background job."""


@pytest.mark.parametrize("inherited", sorted(INHERITED_SIGINT))
def test_view_serves_the_scene_until_interrupted(scene_folder: Path, inherited: str) -> None:
    command = [sys.executable, "-c", INHERITED_SIGINT[inherited] + "from pivot_testbed.cli.main import main; main()"]
    process = subprocess.Popen(
        [*command, "view", str(scene_folder), "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "PYTHONFAULTHANDLER": "1"},  # SIGABRT prints every thread's stack (a hang below)
    )
    try:
        url = None
        deadline = time.monotonic() + 60
        assert process.stdout is not None
        while url is None and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line and process.poll() is not None:
                break
            match = re.search(r"pivot view: 'example' at (http://127\.0\.0\.1:\d+)", line)
            url = match.group(1) if match else None
        assert url is not None, "pivot view printed no URL"
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200 and b"<html" in response.read(2048).lower()
        process.send_signal(signal.SIGINT)  # at once after the URL: the window a Ctrl+C once escaped through
        try:
            code = process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGABRT)
            output, _ = process.communicate(timeout=30)
            pytest.fail(f"pivot view did not stop within 30 s of SIGINT; its threads:\n{output[-6000:]}")
        assert code == 0, process.stdout.read()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
