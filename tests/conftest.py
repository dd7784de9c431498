"""Test-wide settings: every cache goes to a temporary folder, never the user's home."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

_CACHE_ROOT = Path(tempfile.mkdtemp(prefix="pivot-test-cache-"))
for _var, _sub in (("XDG_CACHE_HOME", "xdg"), ("TORCH_HOME", "torch"), ("MPLCONFIGDIR", "mpl")):
    os.environ[_var] = str(_CACHE_ROOT / _sub)
os.environ.setdefault("PIVOT_CACHE_DIR", str(_CACHE_ROOT / "pivot"))
os.environ.setdefault("MPLBACKEND", "Agg")

FIXTURES = Path(__file__).resolve().parents[1].parent / "shared" / "fixtures"


@pytest.fixture(scope="session")
def fixtures_dir() -> Path:
    """The shared real-data fixtures (`../shared/fixtures` beside the checkout)."""
    if not FIXTURES.is_dir():
        pytest.fail(f"shared fixtures not found at {FIXTURES}")
    return FIXTURES
