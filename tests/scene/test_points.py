"""The sparse point cloud round-trips through binary PLY."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pivot_testbed.scene.points import PointCloud, read_points_ply, write_points_ply


def test_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    cloud = PointCloud(rng.normal(scale=30.0, size=(500, 3)), rng.integers(0, 256, (500, 3), dtype=np.uint8))
    write_points_ply(tmp_path / "points.ply", cloud)
    back = read_points_ply(tmp_path / "points.ply")
    np.testing.assert_allclose(back.positions_m, cloud.positions_m, atol=1e-5)  # float32 in the file
    np.testing.assert_array_equal(back.colors_rgb, cloud.colors_rgb)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="point cloud not found"):
        read_points_ply(tmp_path / "missing.ply")
    (tmp_path / "bad.ply").write_bytes(b"ply\nformat nonsense\n")
    with pytest.raises(ValueError, match=r"bad\.ply: not a readable PLY"):
        read_points_ply(tmp_path / "bad.ply")
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        PointCloud(np.zeros((4, 2)), np.zeros((4, 3), np.uint8))
