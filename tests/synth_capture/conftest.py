"""The `tiny` capture, built once per session and shared by the tests that read it."""

from __future__ import annotations

from pathlib import Path

import pytest

from pivot_testbed.synth.capture import CaptureResult, write_capture
from pivot_testbed.synth.ground_truth import GroundTruth, read_ground_truth
from pivot_testbed.synth.presets import SynthConfig, get_preset


@pytest.fixture(scope="session")
def tiny_capture(tmp_path_factory: pytest.TempPathFactory) -> CaptureResult:
    """The `tiny` preset, seed 0, written to a session temporary folder."""
    out = tmp_path_factory.mktemp("synth") / "tiny"
    return write_capture(SynthConfig(get_preset("tiny"), seed=0), out)


@pytest.fixture(scope="session")
def tiny_dir(tiny_capture: CaptureResult) -> Path:
    return tiny_capture.out_dir


@pytest.fixture(scope="session")
def tiny_truth(tiny_dir: Path) -> GroundTruth:
    return read_ground_truth(tiny_dir)
