"""Run benchmark units: export, train, render, score, and write the run's results and manifest.

Each run lives in its own folder (`<benchmark>/<scene>/<method>/<condition>/seed-<n>/`). Its results
and manifest are written atomically, and `done.json` (with the run's fingerprint) last: a killed run
has no done marker, so the next invocation redoes exactly that run and collection never sees it
half-done. A finished run whose fingerprint matches is skipped.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import ValidationError

from pivot_testbed import __version__, jsonio
from pivot_testbed.bench.evaluate import FrameScore, score_renders
from pivot_testbed.bench.methods.protocol import Method, read_eval_cameras
from pivot_testbed.bench.methods.registry import method_by_name, method_spec
from pivot_testbed.bench.plan import RunPlan, split_camera
from pivot_testbed.bench.results import COLUMNS, DONE_FILE, RESULTS_FILE, write_table
from pivot_testbed.bench.run_documents import SCHEMA_VERSION as RUN_SCHEMA_VERSION
from pivot_testbed.bench.run_documents import (
    RunKey,
    RunManifest,
    RunScene,
    RunTrajectories,
    read_run_done,
    write_run_done,
    write_run_manifest,
)
from pivot_testbed.bench.spec import Spec
from pivot_testbed.distance.chamfer import ChamferParams, PoseSet, Variant, nearest_mean_distances
from pivot_testbed.distance.scene_matrix import scene_translation_scale_m
from pivot_testbed.documents import DocumentError
from pivot_testbed.export.api import ExportResult, export_scene
from pivot_testbed.export.condition import ExportCondition, ExportFormat, ExportOptions, Holdout, MixedModels, Roles
from pivot_testbed.export.normalization import Normalization, compute_normalization
from pivot_testbed.export.split import FrameSplit, PlannedFrame
from pivot_testbed.fsutil import atomic_write_text, check_output_folder, file_sha256
from pivot_testbed.metrics import ImageMetrics, MetricSettings
from pivot_testbed.scene.conditions import PoseCondition, select_pose
from pivot_testbed.scene.enums import UnregisteredPolicy
from pivot_testbed.scene.io import load_scene, scene_file
from pivot_testbed.sfm.refit import REFIT_VERSION


@dataclass(frozen=True)
class RunOutcome:
    plan: RunPlan
    folder: Path
    skipped: bool
    seconds: float


def _git_commit() -> str | None:
    try:
        done = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    if done.returncode != 0:
        return None
    return done.stdout.strip() or None


def fingerprint(plan: RunPlan, method: Method, metrics: MetricSettings) -> str:
    """What the run's results depend on: the plan, the method's settings, the metrics, the scene file, and for
    optimized poses refit with other intrinsics the refit's implementation version."""
    document: dict[str, object] = {
        "plan": plan.key,
        "train": plan.train,
        "eval": plan.eval,
        "spec": plan.spec.model_dump(mode="json"),
        "method": method.settings(),
        "metrics": metrics.as_dict(),
        "scene": file_sha256(scene_file(plan.scene_dir)),
    }
    if plan.condition.fits_poses_to_intrinsics and not plan.condition.reuses_poses:
        document["pose_refit_version"] = REFIT_VERSION
    return hashlib.sha256(json.dumps(document, sort_keys=True, default=str).encode()).hexdigest()


def is_finished(folder: Path, expected: str) -> bool:
    """True if the run in `folder` has results and a done marker with the `expected` fingerprint.

    A done marker that is no `RunDone` (another layout, cut off) is an unfinished run: it is redone.
    """
    if not (folder / DONE_FILE).is_file() or not (folder / RESULTS_FILE).is_file():
        return False
    try:
        return read_run_done(folder).fingerprint == expected
    except DocumentError:
        return False


def export_options(plan: RunPlan, method: Method) -> ExportOptions:
    condition = plan.condition
    spec = method_spec(plan.method)
    evaluated, eval_intrinsics = condition.eval_poses, None
    if plan.eval_reference is not None:
        evaluated, eval_intrinsics = split_camera(plan.eval_reference)
    return ExportOptions(
        format=ExportFormat(spec.export_format),
        condition=ExportCondition(
            poses=PoseCondition.parse(condition.poses),
            intrinsics=condition.intrinsics,
            eval_poses=None if evaluated is None else PoseCondition.parse(evaluated),
            unregistered=plan.spec.unregistered,
            pose_fit=condition.pose_fit,
            eval_intrinsics=eval_intrinsics,
            eval_aligned=plan.eval_reference is not None,
        ),
        roles=Roles(
            train=plan.train,
            eval=plan.eval,
            holdout=Holdout(fraction=None if plan.spec.every else plan.spec.holdout, every=plan.spec.every),
            seed=plan.seed,
            max_frames=plan.spec.max_frames,
            max_unseen_frames=plan.spec.max_unseen_frames,
        ),
        mixed_models=MixedModels(spec.mixed_models),
        downscales=spec.downscales(method.settings()),
    )


def _whole_trajectory_poses(
    export: ExportResult, trajectory: str, eval_condition: PoseCondition, unregistered: UnregisteredPolicy
) -> np.ndarray:
    """Every frame of `trajectory` that has a pose under the evaluation condition (the scored frames at their
    exported poses, the others, training and skipped frames included, as the evaluation condition gives them and,
    where the export aligned the evaluation poses, mapped the same way): the trajectory as flown."""
    alignment = export.plan.eval_alignment
    poses = []
    for planned in export.plan.frames:
        if planned.frame.trajectory_name != trajectory:
            continue
        if planned.split.is_eval and planned.pose is not None:
            poses.append(planned.pose.world_from_cam)
            continue
        chosen = select_pose(planned.frame, eval_condition, unregistered)
        if chosen is not None:
            world_from_cam = chosen.world_from_cam
            poses.append(world_from_cam if alignment is None else alignment.train_from_eval.apply_poses(world_from_cam))
    return np.array(poses)


def distance_columns(
    export: ExportResult, unregistered: UnregisteredPolicy, params: ChamferParams
) -> dict[str, dict[str, float]]:
    """Per evaluation frame, against the training poses used: `chamfer_trajectory_*` = D(the frame's whole
    trajectory -> training), the paper's definition; `chamfer_scored_*` = D(the frames of its trajectory and role
    that are scored -> training), which differs when an evaluation budget scores only some frames; and
    `nearest_*`, the frame's own term."""
    exported = [f for f in export.plan.exported if f.pose is not None]
    train = [f.pose.world_from_cam for f in exported if f.split is FrameSplit.TRAIN and f.pose is not None]
    reference = PoseSet.from_poses(np.array(train))
    groups: dict[tuple[str, str], list[PlannedFrame]] = {}
    for frame in exported:
        if frame.split.is_eval:
            groups.setdefault((frame.frame.trajectory_name, frame.split.value), []).append(frame)
    out: dict[str, dict[str, float]] = {}
    for (trajectory, _), frames in groups.items():
        poses = PoseSet.from_poses(np.array([f.pose.world_from_cam for f in frames if f.pose is not None]))
        per_frame = nearest_mean_distances(poses, reference, params)
        flown = _whole_trajectory_poses(export, trajectory, frames[0].condition, unregistered)
        whole = nearest_mean_distances(PoseSet.from_poses(flown), reference, params)
        for i, frame in enumerate(frames):
            out[frame.frame.id] = {}
            for variant in Variant:
                out[frame.frame.id][f"chamfer_trajectory_{variant.value}"] = float(whole[variant].mean())
                out[frame.frame.id][f"chamfer_scored_{variant.value}"] = float(per_frame[variant].mean())
                out[frame.frame.id][f"nearest_{variant.value}"] = float(per_frame[variant][i])
    return out


def results_table(plan: RunPlan, scores: Sequence[FrameScore], distances: dict[str, dict[str, float]]) -> pd.DataFrame:
    rows = [
        {
            **plan.key,
            "trajectory": s.trajectory,
            "frame_id": s.frame_id,
            "role": s.role,
            "psnr": s.psnr,
            "ssim": s.ssim,
            "lpips": s.lpips,
            **distances[s.frame_id],
        }
        for s in scores
    ]
    return pd.DataFrame(rows, columns=[*COLUMNS, *RUN_COLUMNS])


RUN_COLUMNS = ["label", "eval_reference", "pose_fit"]
"""Columns beside `results.COLUMNS`: the condition's label (`ConditionSpec.label`), the reference evaluation poses
of an `eval_at_reference` row (its `eval_condition` is "ref"), and whether optimized poses were refit with the
intrinsics (`matched`) or reused."""


def run_one(plan: RunPlan, run_root: Path, normalization: Normalization, metric_settings: MetricSettings) -> RunOutcome:
    """Run (or skip, if finished with the same fingerprint) one unit of work."""
    method = method_by_name(plan.method, benchmark=plan.benchmark, **plan.method_options)
    folder = run_root / plan.relative_dir
    expected = fingerprint(plan, method, metric_settings)
    if is_finished(folder, expected):
        return RunOutcome(plan, folder, skipped=True, seconds=0.0)
    if folder.exists():
        shutil.rmtree(folder)  # a cut-off or outdated run is redone from scratch
    folder.mkdir(parents=True)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    export = export_scene(plan.scene_dir, folder / "export", export_options(plan, method), normalization)
    timings["export_s"] = time.perf_counter() - start
    mark = time.perf_counter()
    method.train(export.out, folder / "work", plan.seed)
    timings["train_s"] = time.perf_counter() - mark
    cameras = read_eval_cameras(export.out)
    if not cameras:
        raise ValueError(f"{plan.relative_dir}: the export has no evaluation camera")
    mark = time.perf_counter()
    method.render(export.out, folder / "work", cameras, folder / "renders")
    timings["render_s"] = time.perf_counter() - mark
    mark = time.perf_counter()
    metrics = ImageMetrics(metric_settings)
    scores = score_renders(export.out, folder / "renders", cameras, metrics)
    timings["score_s"] = time.perf_counter() - mark

    scene = load_scene(plan.scene_dir)
    params = ChamferParams(scale_t_m=scene_translation_scale_m(scene))
    write_table(
        folder / RESULTS_FILE, results_table(plan, scores, distance_columns(export, plan.spec.unregistered, params))
    )
    manifest = RunManifest(
        schema_version=RUN_SCHEMA_VERSION,
        run=RunKey.model_validate(plan.key),
        trajectories=RunTrajectories(train=list(plan.train), eval=list(plan.eval)),
        spec=plan.spec.model_dump(mode="json"),
        package=f"pivot-testbed {__version__}",
        git_commit=_git_commit(),
        scene=RunScene(path=str(plan.scene_dir), scene_json_sha256=file_sha256(scene_file(plan.scene_dir))),
        images_sha256={c.id: file_sha256(export.out / c.image) for c in cameras},
        method={"name": method.name, **method.settings()},
        metrics=metrics.as_dict(),
        chamfer=params.as_dict() | {"pose_source": "as the condition chose, in the scene's ENU world"},
        normalization=normalization.as_dict(),
        export_counts={k: v.as_dict() for k, v in export.plan.counts().items()},
        pose_refit=export.manifest["pose_refit"],
        eval_alignment=export.manifest["eval_alignment"],
        timings=timings | {"total_s": time.perf_counter() - start},
    )
    write_run_manifest(folder, manifest)
    write_run_done(folder, expected)
    return RunOutcome(plan, folder, skipped=False, seconds=time.perf_counter() - start)


SPEC_FILE = "spec.json"


def claim_run_root(run_root: Path, spec: Spec, scene_dirs: Sequence[Path] = ()) -> None:
    """Record the spec a run folder belongs to; a folder made by another spec is an error.

    So is a run folder that is, holds or lies inside one of `scene_dirs`, or a non-empty folder that is no run
    folder (it has no `spec.json`).
    """
    check_output_folder(run_root, [("scene folder", Path(s)) for s in scene_dirs], (SPEC_FILE,), "pivot bench run")
    document = spec.model_dump(mode="json")
    marker = run_root / SPEC_FILE
    if marker.is_file():
        existing = jsonio.read_json(marker)
        if not isinstance(existing, dict):
            raise ValueError(f"{marker}: expected a JSON object (the spec of the run folder)")
        try:
            same = Spec.model_validate(existing).identity() == spec.identity()
        except ValidationError:  # a folder of another schema
            same = False
        if not same:
            raise ValueError(
                f"{run_root}: this run folder belongs to another spec ({existing.get('name')!r}, "
                f"benchmarks {sorted(existing.get('benchmarks', {}))}); use a new --out folder"
            )
        return
    run_root.mkdir(parents=True, exist_ok=True)
    atomic_write_text(marker, jsonio.dumps(document, str(marker), indent=1) + "\n")


def benchmark_normalizations(plans: Sequence[RunPlan]) -> dict[tuple[str, str], Normalization]:
    """One normalization per (benchmark, scene), from its training trajectories: identical for its conditions."""
    out: dict[tuple[str, str], Normalization] = {}
    for plan in plans:
        key = (plan.benchmark, plan.scene_name)
        if key not in out:
            out[key] = compute_normalization(load_scene(plan.scene_dir), plan.train)
    return out


def run_all(
    plans: Sequence[RunPlan],
    run_root: Path,
    jobs: int = 1,
    metric_settings: MetricSettings | None = None,
    on_done: Callable[[RunOutcome], None] | None = None,
) -> list[RunOutcome]:
    """Run every plan, `jobs` at a time in separate processes (1: in this process)."""
    settings = metric_settings or MetricSettings()
    normalizations = benchmark_normalizations(plans)
    outcomes: list[RunOutcome] = []
    if jobs <= 1:
        for plan in plans:
            outcome = run_one(plan, run_root, normalizations[(plan.benchmark, plan.scene_name)], settings)
            outcomes.append(outcome)
            if on_done:
                on_done(outcome)
        return outcomes
    with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
        futures = [
            pool.submit(run_one, plan, run_root, normalizations[(plan.benchmark, plan.scene_name)], settings)
            for plan in plans
        ]
        for future in as_completed(futures):
            outcome = future.result()
            outcomes.append(outcome)
            if on_done:
                on_done(outcome)
    return outcomes
