"""`pivot` starts without the heavy libraries: commands are imported when they run, and only theirs."""

from __future__ import annotations

import inspect
import json
import subprocess
import sys
from pathlib import Path

import pytest

from pivot_testbed.cli.main import COMMANDS, PivotGroup, app
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene

HEAVY = ("torch", "pycolmap", "trimesh", "cv2", "pandas")
"""Seconds to import, and needed by no command that only reads a scene."""


def _run_pivot(*args: str) -> tuple[subprocess.CompletedProcess[str], list[str]]:
    """`pivot ARGS` in a fresh interpreter; returns the run and the heavy modules it had imported by the end."""
    code = (
        "import json, sys\n"
        "from pivot_testbed.cli.main import main\n"
        f"sys.argv = ['pivot', *{list(args)!r}]\n"
        "try:\n"
        "    main()\n"
        "finally:\n"
        f"    print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)), file=sys.stderr)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False, env={"COLUMNS": "200"}
    )
    return done, json.loads(done.stderr.strip().splitlines()[-1])


def test_importing_the_command_line_imports_no_heavy_library() -> None:
    code = f"import sys, pivot_testbed.cli.main; print([m for m in {HEAVY!r} if m in sys.modules])"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "[]"


def test_help_lists_every_command_with_its_line_and_imports_none_of_them() -> None:
    done, heavy = _run_pivot("--help")
    assert done.returncode == 0, done.stderr[-2000:]
    assert heavy == []
    listed = " ".join(done.stdout.split())
    for name, entry in COMMANDS.items():
        assert f"{name} {entry.short_help}" in listed, name


def test_scene_commands_run_without_the_heavy_libraries(tmp_path: Path) -> None:
    save_scene(example_scene(frames_per_trajectory=4), tmp_path / "scene")
    for args in (("schema",), ("info", str(tmp_path / "scene")), ("distance", str(tmp_path / "scene"), "--json")):
        done, heavy = _run_pivot(*args)
        assert done.returncode == 0, done.stderr[-2000:]
        assert heavy == [], args


def test_a_command_help_shows_all_its_options() -> None:
    done, _ = _run_pivot("info", "--help")
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Usage: pivot info [OPTIONS]" in done.stdout and "scene_path" in done.stdout
    assert "--json" in done.stdout and "--ground-truth" in done.stdout
    bench, _ = _run_pivot("bench", "--help")
    assert bench.returncode == 0, bench.stderr[-2000:]
    for command in ("run", "score", "collect", "report"):
        assert f" {command} " in bench.stdout, command


@pytest.mark.parametrize("name", list(COMMANDS))
def test_the_listed_line_is_the_command_s_own_help(name: str) -> None:
    """The registry's line must not drift from the docstring (or Typer help) that `pivot NAME --help` shows."""
    group = PivotGroup(name="pivot")
    command = group.real_command(name)
    own = inspect.cleandoc(command.help or "").split("\n\n")[0].replace("\n", " ")
    assert own == COMMANDS[name].short_help
    assert app.registered_commands == []  # nothing registered eagerly: every command goes through the registry
