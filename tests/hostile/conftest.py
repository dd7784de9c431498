"""Shared pieces of the hostile-input tests: the real `pivot` command, a scene on disk, faults of the file system.

Each test gives one bad input or fault and checks three things: exit status 2 (or the exception), a message
naming the file and field, and nothing half-written (`snapshot` of the folders before and after).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pivot_testbed.cli.main import app
from pivot_testbed.scene.example import example_scene
from tests.export.scenes import FRAMES, write_scene

EXPORT_ARGS = ("--poses", "OM", "--intrinsics", "calibrated")
"""A condition every example scene can be exported under."""


@dataclass(frozen=True)
class Outcome:
    exit_code: int
    output: str
    """stdout and stderr together."""


def pivot(*args: str | Path) -> Outcome:
    """Run the real `pivot` command line in this process (user-error wrapper and lazy loading included)."""
    result = CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "300", "PIVOT_DEBUG": ""})
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception  # a traceback: the bug these tests are here to catch
    return Outcome(result.exit_code, result.output)


def pivot_process(*args: str | Path, stdout: int | None = None) -> subprocess.CompletedProcess[str]:
    """Run `pivot` as its own process (for faults of the process's own streams, e.g. stdout on /dev/full)."""
    command = [sys.executable, "-c", "from pivot_testbed.cli.main import main; main()", *map(str, args)]
    return subprocess.run(command, stdout=stdout, stderr=subprocess.PIPE, text=True, timeout=120, check=False)


def snapshot(*folders: Path) -> dict[str, tuple[str, int, int]]:
    """Every entry under `folders`: kind, size and modification time (symlinks not followed)."""
    out = {}
    for folder in folders:
        if not folder.exists() and not folder.is_symlink():
            out[str(folder)] = ("absent", 0, 0)
            continue
        for path in [folder, *sorted(folder.rglob("*"))] if folder.is_dir() else [folder]:
            st = path.lstat()
            kind = "link" if path.is_symlink() else "dir" if path.is_dir() else "file"
            out[str(path)] = (kind, 0 if kind == "dir" else st.st_size, st.st_mtime_ns)
    return out


def assert_user_error(outcome: Outcome, *fragments: str) -> None:
    """Exit 2, one `error:` message holding every fragment, no traceback."""
    assert outcome.exit_code == 2, outcome.output
    assert "error:" in outcome.output and "Traceback" not in outcome.output, outcome.output
    flat = " ".join(outcome.output.split())  # rich may wrap a long message
    for fragment in fragments:
        assert " ".join(fragment.split()) in flat, (fragment, outcome.output)


@pytest.fixture(scope="session")
def pristine_scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example scene with real JPEGs and a point cloud; copied per test by `scene_copy`, never changed."""
    return write_scene(tmp_path_factory.mktemp("hostile") / "scene", example_scene(frames_per_trajectory=FRAMES))


@pytest.fixture()
def scene_copy(pristine_scene: Path, tmp_path: Path) -> Path:
    """A private copy of the example scene to break."""
    return Path(shutil.copytree(pristine_scene, tmp_path / "scene", symlinks=True))


@pytest.fixture()
def outside_file(tmp_path: Path, pristine_scene: Path) -> Path:
    """A real image outside every scene folder (a file a symlink could smuggle in)."""
    source = next((pristine_scene / "images").rglob("*.jpg"))
    target = tmp_path / "elsewhere" / "secret.jpg"
    target.parent.mkdir()
    shutil.copy(source, target)
    return target


def unwritable_folder(tmp_path: Path) -> Path:
    """A real folder this process cannot create files in.

    Not as root: there `chmod` stops nothing, so a folder of a file system the kernel refuses writes to
    (`/sys`, `/proc`) is used instead; the test is skipped where neither exists.
    """
    if os.geteuid() != 0:
        folder = tmp_path / "read-only"
        folder.mkdir()
        folder.chmod(0o555)
        return folder
    for candidate in (Path("/sys"), Path("/proc")):
        try:
            (candidate / "pivot-hostile-probe").mkdir()
        except OSError:
            return candidate
        else:  # pragma: no cover - a writable /sys would be a very odd machine
            (candidate / "pivot-hostile-probe").rmdir()
    pytest.skip("no folder refuses writes to this (root) process")


Breaker = Callable[[Path], None]
