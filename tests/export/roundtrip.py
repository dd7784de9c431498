"""Reading exports back independently of the writers: undo a similarity, expected poses from the scene."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from pivot_testbed.scene.conditions import PoseCondition, select_pose
from pivot_testbed.scene.enums import UnregisteredPolicy
from pivot_testbed.scene.model import Scene


def read_json(path: Path) -> Any:
    return json.loads(path.read_text(encoding="utf-8"))


def undo_similarity(similarity_3x4: Any, export_from_cam: np.ndarray) -> np.ndarray:
    """world_from_cam from an exported rigid pose and the similarity export_from_world = [s R | t]."""
    similarity = np.asarray(similarity_3x4, dtype=np.float64)
    scale = float(np.cbrt(np.linalg.det(similarity[:, :3])))
    rotation, translation = similarity[:, :3] / scale, similarity[:, 3]
    out = np.eye(4)
    out[:3, :3] = rotation.T @ export_from_cam[:3, :3]
    out[:3, 3] = rotation.T @ (export_from_cam[:3, 3] - translation) / scale
    return out


def undo_points(similarity_3x4: Any, points: np.ndarray) -> np.ndarray:
    similarity = np.asarray(similarity_3x4, dtype=np.float64)
    return np.linalg.solve(similarity[:, :3], (points - similarity[:, 3]).T).T


def expected_poses(scene: Scene, manifest: dict[str, Any]) -> dict[str, np.ndarray]:
    """Each exported frame's `world_from_cam` as `select_pose` gives it under the frame's recorded condition."""
    policy = UnregisteredPolicy(manifest["condition"]["unregistered"])
    frames = {f.id: f for f in scene.frames()}
    out = {}
    for record in manifest["frames"]:
        if record["image"] is None:
            continue
        chosen = select_pose(frames[record["id"]], PoseCondition.parse(record["pose_condition"]), policy)
        assert chosen is not None
        out[record["id"]] = chosen.world_from_cam
    return out
