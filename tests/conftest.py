"""Test-wide settings: every cache goes to a temporary folder, never the user's home."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from pivot_testbed.synth.capture import CaptureResult
    from pivot_testbed.synth.ground_truth import GroundTruth

_CACHE_ROOT = Path(tempfile.mkdtemp(prefix="pivot-test-cache-"))
for _var, _sub in (("XDG_CACHE_HOME", "xdg"), ("TORCH_HOME", "torch"), ("MPLCONFIGDIR", "mpl")):
    os.environ[_var] = str(_CACHE_ROOT / _sub)
os.environ.setdefault("PIVOT_CACHE_DIR", str(_CACHE_ROOT / "pivot"))
os.environ.setdefault("MPLBACKEND", "Agg")

FIXTURES = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def fixtures_dir() -> Path:
    """The real-data fixtures shipped in the repository (`tests/data`, sources and licences in its README)."""
    return FIXTURES


@pytest.fixture(scope="session")
def tiny_capture(tmp_path_factory: pytest.TempPathFactory) -> CaptureResult:
    """The `tiny` synthetic capture (preset tiny, seed 0), written once per session."""
    from pivot_testbed.synth.capture import write_capture
    from pivot_testbed.synth.presets import SynthConfig, get_preset

    out = tmp_path_factory.mktemp("synth") / "tiny"
    return write_capture(SynthConfig(get_preset("tiny"), seed=0), out)


@pytest.fixture(scope="session")
def tiny_dir(tiny_capture: CaptureResult) -> Path:
    return tiny_capture.out_dir


@pytest.fixture(scope="session")
def tiny_truth(tiny_dir: Path) -> GroundTruth:
    from pivot_testbed.synth.ground_truth import read_ground_truth

    return read_ground_truth(tiny_dir)


@pytest.fixture(scope="session")
def tiny_scene(tiny_dir: Path, tiny_truth: GroundTruth, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny capture processed (default settings) with its ground truth attached; read-only for tests."""
    from pivot_testbed.process.pipeline import process_capture
    from pivot_testbed.scene.io import save_scene
    from pivot_testbed.synth.truth_in_scene import attach_ground_truth

    scene_dir = tmp_path_factory.mktemp("scenes") / "tiny"
    report = process_capture(tiny_dir, scene_dir)
    assert report.scene is not None
    save_scene(attach_ground_truth(report.scene, tiny_truth), scene_dir)
    return scene_dir


@pytest.fixture(scope="session")
def colmap() -> Any:
    """pycolmap, logging to stderr (no glog files in /tmp), warnings and errors only: for tests that run COLMAP.

    Asking for it is also what puts a test in the `heavy` lane (see `HEAVY_FIXTURES`).
    """
    import pycolmap

    pycolmap.logging.logtostderr = True
    pycolmap.logging.minloglevel = 2
    return pycolmap


HEAVY_FIXTURES = frozenset(
    {
        "colmap",  # a test that runs COLMAP itself
        "tiny_scene",  # the tiny capture processed by COLMAP
        "ns_env",  # the nerfstudio environment
        "browser",  # headless Chromium
    }
)
"""Fixtures that make a test `heavy` (COLMAP, a trained method, nerfstudio, a browser) when a test uses them, directly
or through the fixtures it uses; `make test-fast` runs `pytest -m "not heavy"`."""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark `heavy` every test whose fixture closure (pytest's `fixturenames`: every fixture it needs, transitively)
    meets `HEAVY_FIXTURES`, so nobody has to keep the fast lane's list by hand."""
    for item in items:
        if HEAVY_FIXTURES.intersection(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.heavy)
