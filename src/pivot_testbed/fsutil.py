"""The file-system utilities every stage shares: atomic writes, placing files, hashing them, the cache folder.

Atomic writes: a stage that is cut off leaves the previous file or none, never half of one. Folders
likewise (`staged_folder`): one is built in a hidden sibling `.<name>.*.partial` (removed on any
exception), then renamed into place; with `overwrite`, an existing folder is moved aside first and
removed only after the new one is in place.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, Final

CACHE_ENV: Final = "PIVOT_CACHE_DIR"
"""Names the cache folder (LPIPS weights, pose refits, the built-in method's sparse models) when set."""


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _current_umask()


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", encoding: str | None = "utf-8") -> Iterator[IO]:
    """Open a temporary file beside `path`; on a clean exit fsync it and rename it over `path`.

    On an exception the temporary file is removed and `path` is left as it was.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    binary = "b" in mode
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        os.chmod(tmp_name, 0o666 & ~_UMASK)  # mkstemp makes 0600; a written document is as readable as any file
        with os.fdopen(fd, mode, encoding=None if binary else encoding) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp_name, target)
    except OSError as error:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        if error.filename is None:  # a write to the open file (disk full): name the document
            raise OSError(error.errno, error.strerror, str(target)) from error
        raise
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    with atomic_open(path, "w") as handle:
        handle.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    with atomic_open(path, "wb", encoding=None) as handle:
        handle.write(data)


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


def link_or_copy(source: str | os.PathLike[str], target: str | os.PathLike[str]) -> bool:
    """Hard-link `source` at `target`, else copy it (another file system, links not allowed); True if linked.

    `source` is resolved first and must be a regular file: a symlink is never linked itself (`os.link` would
    link the symlink, whose target the reader then follows), and a FIFO or device is refused. The link or
    copy is made under a temporary name beside `target` and renamed over it, so an existing `target` is
    replaced and a cut-off copy never stands at `target`.
    """
    source = regular_file(Path(source), str(source))
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.tmp")
    tmp.unlink(missing_ok=True)
    try:
        os.link(source, tmp)
        linked = True
    except OSError:
        shutil.copy2(source, tmp)
        linked = False
    os.replace(tmp, target)
    return linked


def file_sha256(path: str | os.PathLike[str]) -> str:
    """The SHA-256 of a file's bytes, hexadecimal (read in 1 MiB blocks, so a large file is never held whole)."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def cache_dir() -> Path:
    """The pivot-testbed cache folder: `$PIVOT_CACHE_DIR`, else `$XDG_CACHE_HOME/pivot-testbed`,
    else `~/.cache/pivot-testbed`. It is not created here."""
    if explicit := os.environ.get(CACHE_ENV):
        return Path(explicit)
    if xdg := os.environ.get("XDG_CACHE_HOME"):
        return Path(xdg) / "pivot-testbed"
    return Path.home() / ".cache" / "pivot-testbed"


def _resolved(path: Path, where: str) -> Path:
    try:
        return path.resolve()
    except RuntimeError:  # Python 3.11's pathlib: "Symlink loop from ..."
        raise ValueError(f"{where}: {path} is a loop of symlinks") from None


def resolve_inside(base: str | os.PathLike[str], relative: str, where: str) -> Path:
    """`base / relative` with every symlink resolved; ValueError naming `where` unless it stays inside `base`.

    The check is on the resolved path, not the text: `images/a.jpg` that is a symlink to a file outside
    `base` is refused like `../a.jpg`. `where` names the document and field the path came from (e.g.
    `scene.json: $.trajectories[0].frames[3].image`).
    """
    root = Path(base).resolve()
    target = _resolved(root / relative, where)
    if target != root and root not in target.parents:
        raise ValueError(f"{where}: {relative!r} resolves to {target}, outside the folder {root}")
    return target


def regular_file(path: Path, where: str, what: str = "file") -> Path:
    """`path` resolved, if it is a regular file (not a folder, device or FIFO); else an error naming `where`."""
    resolved = _resolved(path, where)
    if not resolved.exists():
        raise FileNotFoundError(f"{where}: {what} not found")
    if not resolved.is_file():
        raise ValueError(f"{where}: not a regular file")
    return resolved


def check_output_folder(
    out: Path, inputs: Sequence[tuple[str, Path]], own_files: tuple[str, ...], command: str
) -> None:
    """Refuse an output folder that would mix with an input or with unrelated files, before anything is written.

    `inputs` names each input (e.g. `[("capture folder", raw)]`): the output may not be one of them, lie inside
    one, or hold one (either way round, after resolving symlinks). An existing non-empty output folder must be
    an earlier output of the same `command`, recognised by one of `own_files` in it (a marker or document the
    command writes). Raises ValueError / FileExistsError / NotADirectoryError naming the folder.
    """
    if (out.exists() or out.is_symlink()) and not out.is_dir():
        raise NotADirectoryError(f"{out}: exists and is not a folder")
    target = out.resolve()
    for label, path in inputs:
        source = path.resolve()
        if target == source:
            raise ValueError(f"{out}: the output folder is the {label} {path}; choose another folder")
        if source in target.parents:
            raise ValueError(f"{out}: the output folder is inside the {label} {path}; choose a folder outside it")
        if target in source.parents:
            raise ValueError(f"{out}: the output folder holds the {label} {path}; choose a folder outside it")
    if out.is_dir() and any(out.iterdir()) and not any((out / name).exists() for name in own_files):
        names = ", ".join(own_files[:-1]) + " or " + own_files[-1] if len(own_files) > 1 else own_files[0]
        raise FileExistsError(
            f"{out}: folder is not empty and is not an earlier `{command}` output (it has no {names}); "
            "choose a new or empty folder"
        )
