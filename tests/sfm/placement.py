"""A processed synthetic scene's optimized poses against the truth, for the mapper tests."""

from __future__ import annotations

import numpy as np

from pivot_testbed.geometry.errors import pose_errors
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.model import Scene
from pivot_testbed.synth.ground_truth import GroundTruth
from pivot_testbed.synth.truth_in_scene import true_poses_in_scene


def assert_placed_better_than_measured(scene: Scene, truth: GroundTruth) -> None:
    """The registered frames are placed in the world (not in a model frame of their own), and better than the
    measurements they were placed by: median centre error below the measured one's, median orientation error
    below half of it."""
    true_by_frame = true_poses_in_scene(scene, truth)
    frames = [f for f in scene.frames() if f.registered]
    true = np.array([true_by_frame[f.id] for f in frames])
    optimized = pose_errors(np.array([f.poses[PoseSource.OPTIMIZED].matrix for f in frames]), true)
    measured = pose_errors(np.array([f.poses[PoseSource.MEASURED].matrix for f in frames]), true)
    assert np.median(optimized.translation_m) < np.median(measured.translation_m)
    assert np.median(optimized.rotation_deg) < 0.5 * np.median(measured.rotation_deg)
