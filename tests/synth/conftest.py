"""Shared worlds for the synthetic-world tests (built once per session: `make_world` is deterministic)."""

from __future__ import annotations

import pytest

from pivot_testbed.synth.world import World, make_world


@pytest.fixture(scope="session")
def world() -> World:
    """The default 60 m world of seed 0."""
    return make_world(0)
