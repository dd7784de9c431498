"""`scripts/system-packages.sh`, the one place `make test` and `.ci/run` get the system packages from.

Run against a PATH made for the case: the script sees the executables that a machine without apt-get, or
without Chromium, would have, and must stop with the exact instructions instead of a traceback.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "system-packages.sh"
BASICS = ("bash", "grep", "id", "ldconfig")
"""What the script itself runs; every other executable of the host is hidden from it."""


def _bin(folder: Path, extra: tuple[str, ...] = ()) -> Path:
    folder.mkdir()
    for name in (*BASICS, *extra):
        found = shutil.which(name) or shutil.which(name, path="/usr/sbin:/sbin")
        assert found, f"the host lacks {name}"
        (folder / name).symlink_to(found)
    return folder


def _run(bin_dir: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(bin_dir / "bash"), str(SCRIPT), *args],
        env={"PATH": str(bin_dir)},
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_a_machine_without_apt_get_gets_the_packages_named_and_no_traceback(tmp_path: Path) -> None:
    result = _run(_bin(tmp_path / "bin"))
    assert result.returncode == 1
    assert "error: the tests need system packages that are not installed: chromium" in result.stderr
    assert "no apt-get (not Debian or Ubuntu)" in result.stderr
    assert "a 'chromium' executable on PATH" in result.stderr
    assert "Traceback" not in result.stderr


def test_check_only_names_the_command_to_run(tmp_path: Path) -> None:
    result = _run(_bin(tmp_path / "bin"), "--check")
    assert result.returncode == 1
    assert "system packages missing: chromium" in result.stderr
    assert "apt-get update && apt-get install -y --no-install-recommends chromium" in result.stderr


def test_nothing_to_do_where_everything_is_present(tmp_path: Path) -> None:
    """The host has run the script (make test does it first), so with its executables visible all are found."""
    result = _run(_bin(tmp_path / "bin", ("chromium", "exiftool")), "--check")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "system packages: all present"
