"""System executables the tests run (installed by `scripts/system-packages.sh`, which `make test` calls first)."""

from __future__ import annotations

import shutil

import pytest


def require_executable(name: str, debian_package: str) -> str:
    """The executable's path; a missing one fails the test with the fix, never skips it (a skip would hide it)."""
    path = shutil.which(name)
    if path is None:
        pytest.fail(
            f"{name} is not installed (Debian package {debian_package}): run `bash scripts/system-packages.sh` "
            "as root, or `make test`, which runs it",
            pytrace=False,
        )
    return path
