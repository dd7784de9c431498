"""`--mapper global`: COLMAP's global mapper, placed by the priors and the same geo-registration (issue 22)."""

from __future__ import annotations

import shutil
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pivot_testbed.geometry.errors import pose_errors
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.pipeline import Stage, process_capture
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.sfm.mapping import GlobalMapperUnavailableError, Mapper, global_mapping_api
from pivot_testbed.synth.ground_truth import GroundTruth

from .placement import assert_placed_better_than_measured


def test_a_pycolmap_without_the_global_mapper_is_an_error_naming_its_version() -> None:
    older = types.ModuleType("pycolmap")
    older.__version__ = "3.11.1"  # type: ignore[attr-defined]
    older.incremental_mapping = lambda *args, **kwargs: {}  # type: ignore[attr-defined]
    with pytest.raises(GlobalMapperUnavailableError, match=r"installed pycolmap 3\.11\.1 lacks it"):
        global_mapping_api(older)


def test_the_installed_pycolmap_has_the_global_mapper() -> None:
    import pycolmap

    assert global_mapping_api(pycolmap) is pycolmap.global_mapping


def test_the_mapper_is_in_the_fingerprint_only_when_not_the_default() -> None:
    assert "mapper" not in ProcessConfig().as_dict()  # scenes processed before the option resume
    assert ProcessConfig(mapper=Mapper.GLOBAL).as_dict()["mapper"] == "global"


def test_global_mapping_registers_and_places_the_tiny_capture(
    colmap: Any, tiny_dir: Path, tiny_scene: Path, tiny_truth: GroundTruth, tmp_path: Path
) -> None:
    scene_dir = tmp_path / "tiny"
    shutil.copytree(tiny_scene, scene_dir)  # processed with the incremental mapper: the rerun redoes mapping
    report = process_capture(tiny_dir, scene_dir, ProcessConfig(mapper=Mapper.GLOBAL))
    assert Stage.SFM in report.ran
    scene = report.scene
    assert scene is not None and scene.stats is not None
    assert scene.provenance["process"]["mapper"] == "global"
    assert scene.provenance["sfm"]["mapper"] == "global"
    assert scene.stats.registered >= 0.95 * scene.stats.frames
    assert_placed_better_than_measured(scene, tiny_truth)


@pytest.mark.usefixtures("colmap")
def test_global_and_incremental_agree_on_real_photos(tmp_path: Path, fixtures_dir: Path) -> None:
    """The 18 real Brighton Beach photos (no ground truth): both mappers register every photo within 3 m of its
    GPS position, and place the photos where the other does to a metre and a few degrees (measured: 0.67 m /
    1.8 deg median; a nadir grid of 18 photos leaves the tilt weakly fixed)."""
    from tests.process.real_capture import TRAJECTORY, brighton_capture

    raw = brighton_capture(fixtures_dir, tmp_path / "raw")
    placed: dict[Mapper, dict[str, np.ndarray]] = {}
    for mapper in (Mapper.INCREMENTAL, Mapper.GLOBAL):
        scene = process_capture(raw, tmp_path / mapper.value, ProcessConfig(max_image_size=640, mapper=mapper)).scene
        assert scene is not None
        trajectory = scene.trajectory(TRAJECTORY)
        assert all(f.registered for f in trajectory.frames), mapper
        assert trajectory.stats is not None and trajectory.stats.translation_error_m is not None
        assert trajectory.stats.translation_error_m.median < 3.0, mapper  # optimized against the measured GPS
        placed[mapper] = {f.id: f.poses[PoseSource.OPTIMIZED].matrix for f in trajectory.frames}
    ids = sorted(placed[Mapper.INCREMENTAL])
    between = pose_errors(
        np.array([placed[Mapper.GLOBAL][i] for i in ids]), np.array([placed[Mapper.INCREMENTAL][i] for i in ids])
    )
    assert np.median(between.translation_m) < 1.0 and np.median(between.rotation_deg) < 3.0
