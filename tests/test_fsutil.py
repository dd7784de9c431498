"""The shared file utilities: link-or-copy replaces its target atomically, file hashes, the cache folder."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest

from pivot_testbed.fsutil import CACHE_ENV, cache_dir, file_sha256, link_or_copy


def test_link_or_copy_replaces_an_existing_target_and_leaves_no_temporary_file(tmp_path: Path) -> None:
    source, target = tmp_path / "a.jpg", tmp_path / "out" / "a.jpg"
    source.write_bytes(b"new")
    target.parent.mkdir()
    target.write_bytes(b"old, longer")
    linked = link_or_copy(source, target)
    assert target.read_bytes() == b"new"
    assert linked == (os.stat(source).st_ino == os.stat(target).st_ino)
    assert sorted(p.name for p in target.parent.iterdir()) == ["a.jpg"]


def test_link_or_copy_refuses_a_missing_source(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="file not found"):
        link_or_copy(tmp_path / "missing.jpg", tmp_path / "out.jpg")
    assert not (tmp_path / "out.jpg").exists()


def test_file_sha256_reads_in_blocks_and_agrees_with_hashlib(tmp_path: Path) -> None:
    data = bytes(range(256)) * 9000  # 2.2 MiB: three blocks
    (tmp_path / "big.bin").write_bytes(data)
    assert file_sha256(tmp_path / "big.bin") == hashlib.sha256(data).hexdigest()


def test_cache_dir_prefers_the_explicit_variable_then_xdg_then_home(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CACHE_ENV, "/explicit")
    monkeypatch.setenv("XDG_CACHE_HOME", "/xdg")
    assert cache_dir() == Path("/explicit")
    monkeypatch.delenv(CACHE_ENV)
    assert cache_dir() == Path("/xdg/pivot-testbed")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", "/home/someone")
    assert cache_dir() == Path("/home/someone/.cache/pivot-testbed")
