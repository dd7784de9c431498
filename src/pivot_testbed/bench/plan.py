"""A spec resolved against a scene: the independent runs, and what was dropped and why."""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pivot_testbed.bench.methods.registry import method_spec
from pivot_testbed.bench.spec import BenchmarkSpec, ConditionSpec, Spec
from pivot_testbed.scene.conditions import PoseCondition
from pivot_testbed.scene.enums import IntrinsicsSource, PoseSource
from pivot_testbed.scene.model import Scene


@dataclass(frozen=True)
class RunPlan:
    """One (benchmark, scene, condition, method, seed): an independent, resumable unit of work."""

    benchmark: str
    scene_name: str
    scene_dir: Path
    method: str
    seed: int
    condition: ConditionSpec
    train: tuple[str, ...]
    eval: tuple[str, ...]
    spec: BenchmarkSpec
    method_options: dict[str, Any] = field(default_factory=dict)
    """The spec's options for this method (its factory's keyword arguments)."""
    eval_reference: str | None = None
    """With `eval_at_reference`: the scene's reference evaluation camera (`TT-true` where the scene has true
    poses, else `OO-optimized`), its poses aligned onto the training poses; its rows say `eval_condition = "ref"`."""

    @property
    def relative_dir(self) -> Path:
        return Path(self.benchmark) / self.scene_name / self.method / self.condition.label / f"seed-{self.seed}"

    @property
    def key(self) -> dict[str, object]:
        evaluated = "ref" if self.eval_reference else self.condition.eval_poses or self.condition.poses
        return {
            "benchmark": self.benchmark,
            "scene": self.scene_name,
            "method": self.method,
            "condition": self.condition.poses,
            "eval_condition": evaluated,
            "intrinsics": self.condition.intrinsics.value,
            "seed": self.seed,
            "label": self.condition.label,
            "eval_reference": self.eval_reference,
            "pose_fit": "reused" if self.condition.reuses_poses else "matched",
        }


@dataclass(frozen=True)
class ResolvedBenchmark:
    runs: list[RunPlan]
    notes: list[str]
    """What was adapted: trajectories the scene lacks, conditions needing absent sources."""


def _match(patterns: list[str], names: list[str]) -> tuple[list[str], list[str]]:
    """Names matching any pattern (in scene order), and the patterns that matched nothing."""
    matched = [n for n in names if any(fnmatch.fnmatchcase(n, p) for p in patterns)]
    unmatched = [p for p in patterns if not any(fnmatch.fnmatchcase(n, p) for n in names)]
    return matched, unmatched


def _is_wildcard(pattern: str) -> bool:
    return any(c in pattern for c in "*?[")


def _check_named(spec: Spec, family: str, benchmark: BenchmarkSpec, scene: Scene) -> None:
    """Under `absent_trajectories = "error"`, every trajectory the benchmark names outright is in the scene."""
    names = set(scene.trajectory_names)
    absent = [p for p in [*benchmark.train, *benchmark.eval] if not _is_wildcard(p) and p not in names]
    if absent and spec.absent_trajectories == "error":
        raise ValueError(
            f"spec {spec.name!r}, {family}: {', '.join(absent)} not in scene {scene.name!r} (it has "
            f'{", ".join(scene.trajectory_names)}); fix the names, or set absent_trajectories = "drop" to run '
            "without them"
        )


def reference_eval_camera(scene: Scene) -> str:
    """The evaluation camera BM2 scores every condition at besides its own, as `<poses>-<intrinsics>`: the true
    camera on a synthetic scene (`TT-true`), else the best estimate of it (`OO-optimized`, fitted together)."""
    return "TT-true" if PoseSource.TRUE in scene.pose_sources() else "OO-optimized"


def split_camera(camera: str) -> tuple[str, IntrinsicsSource]:
    """`TT-true` -> ("TT", IntrinsicsSource.TRUE)."""
    poses, _, intrinsics = camera.partition("-")
    return poses, IntrinsicsSource(intrinsics)


def _missing_source(scene: Scene, condition: ConditionSpec, train: list[str]) -> str | None:
    sources = scene.pose_sources()
    if condition.eval_at_reference:
        reference, reference_intrinsics = split_camera(reference_eval_camera(scene))
        if (condition.poses, condition.intrinsics) == (reference, reference_intrinsics):
            return f"the reference evaluation camera ({reference}-{reference_intrinsics.value}) is its own"
        if reference_intrinsics not in scene.intrinsics_sources():
            return f"the scene has no {reference_intrinsics.value} intrinsics to evaluate with"
    for code in filter(None, (condition.poses, condition.eval_poses)):
        for source in PoseCondition.parse(code).sources:
            if source not in sources:
                return f"the scene has no {source.value} poses"
    if condition.intrinsics is IntrinsicsSource.TRUE and IntrinsicsSource.TRUE not in scene.intrinsics_sources():
        return "the scene has no true intrinsics"
    lacking = [t for t in train if condition.intrinsics not in scene.trajectory(t).intrinsics]
    if lacking:
        return f"{', '.join(lacking)} lack {condition.intrinsics.value} intrinsics"
    if PoseSource.OPTIMIZED in PoseCondition.parse(condition.poses).sources and not any(
        f.registered for t in train for f in scene.trajectory(t).frames
    ):
        return "no training frame is registered"
    if condition.fits_poses_to_intrinsics and not condition.reuses_poses and scene.sfm_model is None:
        return (
            f"optimized poses matched to the {condition.intrinsics.value} intrinsics need the scene's COLMAP model, "
            'which it does not record (pose_fit = "reused" pairs them with the optimized poses as they are)'
        )
    return None


def resolve(spec: Spec, scene: Scene, scene_dir: Path, methods: list[str] | None = None) -> ResolvedBenchmark:
    """Every run of `spec` on `scene`; raises when a benchmark has nothing left to train on."""
    names = scene.trajectory_names
    runs: list[RunPlan] = []
    notes: list[str] = []
    chosen = list(methods or spec.methods)
    if PoseSource.TRUE not in scene.pose_sources():
        for method in [m for m in chosen if method_spec(m).needs_ground_truth]:
            notes.append(f"method {method} dropped on scene {scene.name!r}: it needs a synthetic scene's ground truth")
            chosen.remove(method)
    for family, benchmark in spec.benchmarks.items():
        _check_named(spec, family, benchmark, scene)
        train, absent = _match(benchmark.train, names)
        if absent:
            notes.append(f"{family}: training trajectories not in scene {scene.name!r}: {', '.join(absent)}")
        if not train:
            raise ValueError(
                f"{family}: none of the training trajectories {benchmark.train} is in scene {scene.name!r} "
                f"(it has {', '.join(names)})"
            )
        evaluated, absent_eval = _match(benchmark.eval, [n for n in names if n not in train])
        explicit_absent = [p for p in absent_eval if not _is_wildcard(p)]
        if explicit_absent:
            notes.append(f"{family}: evaluation trajectories not in scene: {', '.join(explicit_absent)}")
        for condition in benchmark.conditions:
            reason = _missing_source(scene, condition, train)
            if reason:
                notes.append(f"{family}: condition {condition.label} dropped: {reason}")
                continue
            for method in chosen:
                for seed in spec.seeds:
                    runs.append(
                        RunPlan(
                            family,
                            scene.name,
                            scene_dir,
                            method,
                            seed,
                            condition,
                            tuple(train),
                            tuple(evaluated),
                            benchmark,
                            spec.method_options.get(method, {}),
                            reference_eval_camera(scene) if condition.eval_at_reference else None,
                        )
                    )
    return ResolvedBenchmark(runs, notes)
