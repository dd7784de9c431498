"""Writing an export folder atomically: build it in a hidden sibling folder, then rename it into place.

A cut-off export leaves at most the hidden `.<name>.*.partial` folder (removed on any exception), never a
half-written OUT. With `overwrite`, an existing OUT is moved aside first and removed only after the new
folder is in place.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path


def check_target(out: Path, overwrite: bool) -> None:
    """Raise FileExistsError if `out` exists and `overwrite` is off, NotADirectoryError if it is a file."""
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise NotADirectoryError(f"{out}: exists and is not a folder")
        if not overwrite:
            raise FileExistsError(f"{out}: output folder exists (pass --overwrite to replace it)")


@contextlib.contextmanager
def staged_folder(out: Path, overwrite: bool) -> Iterator[Path]:
    """Yield an empty temporary folder beside `out`; on a clean exit it becomes `out`."""
    check_target(out, overwrite)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        yield staging
        check_target(out, overwrite)
        if out.exists():
            aside = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
            os.replace(out, aside / out.name)
            os.replace(staging, out)
            shutil.rmtree(aside)
        else:
            os.replace(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
