"""One world normalization per benchmark, shared by every condition.

Nerfstudio and gsplat re-centre and re-scale the world from all the cameras they are given, training and
evaluation alike: two conditions would then live in different worlds, and unseen trajectories would leak
into the scene scale. Exports are instead written already normalized, with one similarity computed from
the training frames of a *reference* condition and reused unchanged for every condition:

    x_export = scale * rotation @ (x_world - centre_m)

(`x_world` in the scene's ENU world, metres; `scale` in export units per metre). The default centre is the
mean of the reference training camera centres and the default scale makes them fit in [-1, 1] (the
largest absolute coordinate becomes 1), like nerfstudio's `center_method=poses` + `auto_scale_poses`; the
rotation is the identity, so the export keeps ENU axes (z up).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pivot_testbed.geometry.frames import make_pose
from pivot_testbed.jsonio import read_json
from pivot_testbed.scene.conditions import PoseCondition, select_pose
from pivot_testbed.scene.enums import PoseSource, UnregisteredPolicy
from pivot_testbed.scene.model import Scene, check_rotation

FloatArray = NDArray[np.float64]
_IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
DEFINITION = "x_export = scale * rotation @ (x_world - centre_m); x_world in the scene's ENU world (m)"


@dataclass(frozen=True)
class Normalization:
    """The similarity from the scene's ENU world to the export's world, and where it came from."""

    centre_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """World point (ENU, metres) that becomes the export's origin."""
    scale: float = 1.0
    """Export units per metre."""
    rotation: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]] = _IDENTITY
    """Rotation export_from_world (applied after removing the centre)."""
    reference_condition: str | None = None
    """Pose condition whose training camera centres defined it (None when given by hand)."""
    reference_trajectories: tuple[str, ...] = ()
    reference_frames: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scale) and self.scale > 0.0):
            raise ValueError(f"normalization scale must be a positive finite number, got {self.scale}")
        if not all(math.isfinite(c) for c in self.centre_m):
            raise ValueError(f"normalization centre must be finite, got {self.centre_m}")
        check_rotation(np.asarray(self.rotation, dtype=np.float64))

    @property
    def rotation_matrix(self) -> FloatArray:
        return np.asarray(self.rotation, dtype=np.float64)

    @property
    def export_from_world(self) -> FloatArray:
        """The (4, 4) similarity [s R | -s R c]."""
        rotation = self.rotation_matrix
        return make_pose(self.scale * rotation, -self.scale * rotation @ np.asarray(self.centre_m))

    def points_to_export(self, points_m: NDArray[np.floating[Any]]) -> FloatArray:
        """(N, 3) world points (m) -> export coordinates."""
        points = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
        return self.scale * (points - np.asarray(self.centre_m)) @ self.rotation_matrix.T

    def pose_to_export(self, world_from_cam: NDArray[np.floating[Any]]) -> FloatArray:
        """A rigid (..., 4, 4) `world_from_cam` -> rigid `export_from_cam` (same camera axes; only the
        camera centre is scaled, so the rotation stays orthonormal)."""
        pose = np.asarray(world_from_cam, dtype=np.float64)
        rotation = self.rotation_matrix
        centre = np.einsum("ij,...j->...i", rotation, pose[..., :3, 3] - np.asarray(self.centre_m))
        return make_pose(np.einsum("ij,...jk->...ik", rotation, pose[..., :3, :3]), self.scale * centre)

    def pose_from_export(self, export_from_cam: NDArray[np.floating[Any]]) -> FloatArray:
        """Inverse of `pose_to_export`: an exported pose back in the scene's ENU world."""
        pose = np.asarray(export_from_cam, dtype=np.float64)
        rotation_t = self.rotation_matrix.T
        centre = np.einsum("ij,...j->...i", rotation_t, pose[..., :3, 3] / self.scale) + np.asarray(self.centre_m)
        return make_pose(np.einsum("ij,...jk->...ik", rotation_t, pose[..., :3, :3]), centre)

    def as_dict(self) -> dict[str, Any]:
        return {
            "definition": DEFINITION,
            "centre_m": list(self.centre_m),
            "scale": self.scale,
            "rotation": [list(row) for row in self.rotation],
            "export_from_world": self.export_from_world.tolist(),
            "reference_condition": self.reference_condition,
            "reference_trajectories": list(self.reference_trajectories),
            "reference_frames": self.reference_frames,
        }

    @classmethod
    def from_arrays(
        cls,
        centre_m: ArrayLike,
        scale: float,
        rotation: ArrayLike | None = None,
        reference_condition: str | None = None,
        reference_trajectories: Sequence[str] = (),
        reference_frames: int = 0,
    ) -> Normalization:
        """Build from a (3,) centre (m), a scale (per m) and a (3, 3) rotation export_from_world (identity)."""
        centre = np.asarray(centre_m, dtype=np.float64)
        matrix = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
        if centre.shape != (3,) or matrix.shape != (3, 3):
            raise ValueError(
                f"normalization needs a (3,) centre and a (3, 3) rotation, got {centre.shape}, {matrix.shape}"
            )
        r = [(float(row[0]), float(row[1]), float(row[2])) for row in matrix]
        return cls(
            centre_m=(float(centre[0]), float(centre[1]), float(centre[2])),
            scale=float(scale),
            rotation=(r[0], r[1], r[2]),
            reference_condition=reference_condition,
            reference_trajectories=tuple(reference_trajectories),
            reference_frames=int(reference_frames),
        )

    @classmethod
    def from_dict(cls, document: dict[str, Any]) -> Normalization:
        """Read the `as_dict` form (the derived `export_from_world` and `definition` are ignored)."""
        try:
            return cls.from_arrays(
                centre_m=document["centre_m"],
                scale=float(document["scale"]),
                rotation=document["rotation"],
                reference_condition=document.get("reference_condition"),
                reference_trajectories=document.get("reference_trajectories", ()),
                reference_frames=document.get("reference_frames", 0),
            )
        except (KeyError, TypeError) as error:
            raise ValueError(f"not a normalization record ({error!r} missing or malformed)") from None


def default_reference_condition(scene: Scene) -> PoseCondition:
    """`OO` when the scene has COLMAP-optimized poses, else `MM`."""
    source = PoseSource.OPTIMIZED if PoseSource.OPTIMIZED in scene.pose_sources() else PoseSource.MEASURED
    return PoseCondition(source, source)


def compute_normalization(
    scene: Scene, train_trajectories: Sequence[str], reference: PoseCondition | None = None
) -> Normalization:
    """Centre on the mean reference camera centre of the training trajectories and scale them into [-1, 1].

    The reference frames are every frame of the training trajectories that has the reference condition's
    sources (unregistered frames are left out, none falls back), whatever the split later holds out, so the
    result depends only on the scene, the training trajectories and the reference condition.
    """
    condition = reference or default_reference_condition(scene)
    names = tuple(dict.fromkeys(train_trajectories))
    if not names:
        raise ValueError("normalization: no training trajectory given")
    centres = []
    for name in names:
        for frame in scene.trajectory(name).frames:
            chosen = select_pose(frame, condition, UnregisteredPolicy.DROP)
            if chosen is not None:
                centres.append(chosen.world_from_cam[:3, 3])
    if not centres:
        raise ValueError(
            f"normalization: no frame of {', '.join(names)} has {condition.code} poses (the reference condition)"
        )
    positions = np.asarray(centres)
    centre = positions.mean(axis=0)
    extent = float(np.abs(positions - centre).max())
    return Normalization.from_arrays(
        centre_m=centre,
        scale=1.0 / extent if extent > 0.0 else 1.0,
        reference_condition=condition.code,
        reference_trajectories=names,
        reference_frames=len(centres),
    )


def load_normalization(path: str | Path) -> Normalization:
    """The normalization of an earlier export: its folder, its `manifest.json`, or a JSON file of the record."""
    file = Path(path)
    if file.is_dir():
        file = file / "manifest.json"
    if not file.exists():
        raise FileNotFoundError(f"{file}: normalization file not found")
    document = read_json(file)
    record = document.get("normalization", document) if isinstance(document, dict) else None
    if not isinstance(record, dict):
        raise ValueError(f"{file}: no normalization record")
    try:
        return Normalization.from_dict(record)
    except ValueError as error:
        raise ValueError(f"{file}: {error}") from None
