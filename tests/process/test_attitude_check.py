"""A placement whose rotation disagrees with the measured attitudes beyond their error model is a warning."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pivot_testbed.process.sfm_stage import _image_name, attitude_disagreement
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.model import Scene
from pivot_testbed.scene.points import PointCloud
from pivot_testbed.sfm.georegister import GeoRegistrationOptions
from pivot_testbed.sfm.results import SfmResult


@pytest.fixture(scope="module")
def scene() -> Scene:
    return example_scene(frames_per_trajectory=10)


def _placed(scene: Scene, rotvec_deg: list[float]) -> SfmResult:
    """The scene's true poses as a model, turned about the world origin by `rotvec_deg` (a misplacement)."""
    turn = np.eye(4)
    turn[:3, :3] = Rotation.from_rotvec(rotvec_deg, degrees=True).as_matrix()
    poses = {_image_name(f.image): turn @ f.poses[PoseSource.TRUE].matrix for f in scene.frames()}
    return SfmResult(
        world_from_cam=poses,
        camera_of_image=dict.fromkeys(poses, 1),
        intrinsics={},
        points=PointCloud(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.uint8)),
        point_errors_px=np.zeros(0),
        track_lengths=np.zeros(0, dtype=np.int64),
        mean_reprojection_error_px=0.0,
        mean_track_length=0.0,
    )


def test_a_model_placed_32_degrees_off_warns_and_a_good_one_does_not(scene: Scene) -> None:
    good = attitude_disagreement(scene, _placed(scene, [0.0, 0.0, 0.0]), GeoRegistrationOptions())
    assert good is not None and "warning" not in good
    assert good["tilt_deg"] < 1.0 and abs(good["yaw_deg"]) < 1.0  # the example's 2-degree attitude noise averages out
    tilted = attitude_disagreement(scene, _placed(scene, [32.0, 0.0, 0.0]), None)
    assert tilted is not None and tilted["tilt_deg"] == pytest.approx(32.0, abs=1.0)
    assert f"{tilted['tilt_deg']:.1f} deg of tilt" in tilted["warning"]
    assert "beyond the 2.5 / 10.0 deg they allow" in tilted["warning"]
    assert "--no-georegister" in tilted["warning"]
    turned = attitude_disagreement(scene, _placed(scene, [0.0, 0.0, -12.0]), GeoRegistrationOptions())
    assert turned is not None and turned["yaw_deg"] == pytest.approx(12.0, abs=1.0) and "warning" in turned
    within = attitude_disagreement(scene, _placed(scene, [0.0, 0.0, -6.0]), GeoRegistrationOptions())
    assert within is not None and "warning" not in within  # 6 deg of yaw: inside 5 x the 2-degree compass bias
    looser = attitude_disagreement(
        scene, _placed(scene, [0.0, 0.0, -12.0]), GeoRegistrationOptions(yaw_bias_sigma_deg=5.0)
    )
    assert looser is not None and "warning" not in looser and looser["yaw_bound_deg"] == 25.0
