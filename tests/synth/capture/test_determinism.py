"""A capture is a function of its configuration: same seed, same bytes, however many render processes."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from pivot_testbed.synth.capture import write_capture
from pivot_testbed.synth.presets import SynthConfig, get_preset
from pivot_testbed.synth.render import render
from pivot_testbed.synth.sensors import true_intrinsics
from pivot_testbed.synth.trajectories import CATALOGUE
from pivot_testbed.synth.world import make_world

SMALL = replace(get_preset("tiny"), width=64)


def _files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_same_seed_same_bytes_with_one_or_two_render_processes(tmp_path: Path) -> None:
    one = write_capture(SynthConfig(SMALL, seed=4, workers=1), tmp_path / "one").out_dir
    two = write_capture(SynthConfig(SMALL, seed=4, workers=2), tmp_path / "two").out_dir
    first, second = _files(one), _files(two)
    assert first.keys() == second.keys()
    kinds = {Path(name).suffix for name in first}
    assert {".JPG", ".MP4", ".SRT", ".csv", ".json"} <= kinds
    for name in first:
        assert first[name] == second[name], name


def test_another_seed_gives_another_capture(tmp_path: Path) -> None:
    a = _files(write_capture(SynthConfig(SMALL, seed=4), tmp_path / "a").out_dir)
    b = _files(write_capture(SynthConfig(SMALL, seed=5), tmp_path / "b").out_dir)
    assert a["ground_truth.json"] != b["ground_truth.json"]


def test_render_is_deterministic() -> None:
    world = make_world(0, 40.0)
    intrinsics = true_intrinsics(CATALOGUE["traversal_forward_low"].lens_type, 160, 90)
    pose = np.eye(4)
    pose[:3, :3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]  # looking north, level
    pose[:3, 3] = [0.0, -30.0, 8.0]
    first, second = render(world, pose, intrinsics), render(world, pose, intrinsics)
    assert first.dtype == np.uint8 and first.shape == (90, 160, 3)
    assert np.array_equal(first, second) and first.std() > 10
