"""`pivot` starts without the heavy libraries: commands are imported when they run, and only theirs."""

from __future__ import annotations

import inspect
import json
import subprocess
import sys
from pathlib import Path

import pytest

import pivot_testbed
from pivot_testbed.cli.main import COMMANDS, PivotGroup, app
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import save_scene

HEAVY = ("torch", "pycolmap", "trimesh", "cv2", "pandas")
"""Seconds to import, and needed by no command that only reads a scene."""

SOURCE = str(Path(pivot_testbed.__file__).resolve().parents[1])
"""The folder holding the package under test: the fresh interpreter imports the same one (a checkout's
`src`, not another installed copy)."""


def _run_pivot(*args: str, watched: tuple[str, ...] = HEAVY) -> tuple[subprocess.CompletedProcess[str], list[str]]:
    """`pivot ARGS` in a fresh interpreter; returns the run and which of the `watched` modules (a name stands
    for it and its submodules) it had imported by the end."""
    code = (
        "import json, sys\n"
        "from pivot_testbed.cli.main import main\n"
        f"sys.argv = ['pivot', *{list(args)!r}]\n"
        f"watched = {watched!r}\n"
        "try:\n"
        "    main()\n"
        "finally:\n"
        "    loaded = [w for w in watched if any(m == w or m.startswith(w + '.') for m in sys.modules)]\n"
        "    print(json.dumps(sorted(loaded)), file=sys.stderr)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=False,
        env={"COLUMNS": "200", "PYTHONPATH": SOURCE},
    )
    return done, json.loads(done.stderr.strip().splitlines()[-1])


def test_importing_the_command_line_imports_no_heavy_library() -> None:
    code = f"import sys, pivot_testbed.cli.main; print([m for m in {HEAVY!r} if m in sys.modules])"
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False, env={"PYTHONPATH": SOURCE}
    )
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


OTHER_STAGES = (
    "pivot_testbed.bench",
    "pivot_testbed.process",
    "pivot_testbed.export",
    "pivot_testbed.viewer",
    "pivot_testbed.sfm",
    "pivot_testbed.demo",
)


@pytest.mark.parametrize(
    ("args", "not_imported"),
    [
        (("synth", "--help"), ("torch", "pycolmap", *OTHER_STAGES)),
        (("demo", "--help"), ("torch", "pycolmap", "trimesh", "pivot_testbed.bench", "pivot_testbed.process")),
        (("bench", "run", "--help"), ("torch", "pycolmap", "pivot_testbed.process", "pivot_testbed.synth")),
        (("view", "--help"), ("torch", "pycolmap", "pivot_testbed.bench", "pivot_testbed.process")),
    ],
)
def test_a_command_imports_only_its_own_modules(args: tuple[str, ...], not_imported: tuple[str, ...]) -> None:
    """Asking one command for its help loads that command's module, not the libraries of the others."""
    done, loaded = _run_pivot(*args, watched=not_imported)
    assert done.returncode == 0, done.stderr[-2000:]
    assert loaded == [], f"pivot {' '.join(args)} imported {loaded}"
