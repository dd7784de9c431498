"""The benchmark workflow under `pivot bench run`: a spec and scenes -> runs -> one results table.

Two steps, so that everything that can be wrong (the spec, a scene, a method's options) fails before a run
folder is written: `plan_benchmarks` resolves the spec on every scene and checks each method's options;
`run_benchmarks` claims the run folder, runs what is not finished yet (here, `jobs` at a time, or one Ray
task per run) and gathers every finished run's rows into `<out>/results.parquet`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from pivot_testbed.bench.methods.registry import method_by_name
from pivot_testbed.bench.plan import RunPlan, resolve
from pivot_testbed.bench.ray_executor import RayTarget, check_address, run_all_ray
from pivot_testbed.bench.results import RESULTS_FILE, collect, write_table
from pivot_testbed.bench.runner import RunOutcome, claim_run_root, run_all
from pivot_testbed.bench.spec import Spec, load_spec, parse_method_option
from pivot_testbed.metrics import MetricSettings
from pivot_testbed.scene.io import load_scene, scene_file


@dataclass(frozen=True)
class BenchmarkPlan:
    """What `run_benchmarks` runs: the spec as adjusted, the scene folders and every run on them."""

    spec: Spec
    scene_dirs: tuple[Path, ...]
    """Each scene's folder (the folder of its `scene.json`)."""
    runs: tuple[RunPlan, ...]
    notes: tuple[str, ...]
    """What was dropped or adapted on each scene (trajectories it lacks, methods needing ground truth)."""


@dataclass(frozen=True)
class BenchmarkResult:
    out: Path
    """The run folder: one subfolder per run, `results.parquet` beside them."""
    outcomes: tuple[RunOutcome, ...]
    """Each run of the plan, in the order it finished (skipped: it was already done)."""
    table: pd.DataFrame
    """Every finished run's rows in the folder (also runs of earlier plans of the same spec)."""

    @property
    def results_file(self) -> Path:
        return self.out / RESULTS_FILE


@dataclass(frozen=True)
class RunCallbacks:
    """What `run_benchmarks` reports to: `on_start(total)` once the run folder is claimed, `on_done` after each
    run, `on_connect` with Ray's line about the cluster it joined."""

    on_start: Callable[[int], None] | None = None
    on_done: Callable[[RunOutcome], None] | None = None
    on_connect: Callable[[str], None] | None = None


def plan_benchmarks(
    spec: str | Spec,
    scenes: Sequence[Path],
    methods: Sequence[str] | None = None,
    *,
    max_unseen_frames: int | None = None,
    holdout: float | None = None,
    method_options: Sequence[str] = (),
    on_note: Callable[[str], None] | None = None,
) -> BenchmarkPlan:
    """Every (benchmark, scene, condition, method, seed) of `spec` on `scenes`.

    `spec` is `BM1`, `BM2`, `BM3`, `all`, a TOML spec file or a `Spec`; `methods` replaces the spec's;
    `max_unseen_frames` and `holdout` apply to every benchmark; `method_options` are `METHOD.KEY=VALUE` texts
    merged into the spec's method options. `on_note` hears each scene's notes as it is resolved. Raises
    ValueError when nothing is left to run, or when a method refuses its options.
    """
    chosen = load_spec(spec) if isinstance(spec, str) else spec
    if max_unseen_frames is not None:
        chosen = chosen.with_unseen_budget(max_unseen_frames)
    if holdout is not None:
        chosen = chosen.with_holdout(holdout)
    for text in method_options:
        chosen = chosen.with_method_options(parse_method_option(text))
    runs: list[RunPlan] = []
    notes: list[str] = []
    scene_dirs = tuple(scene_file(scene_dir).parent for scene_dir in scenes)
    for scene_dir in scenes:
        resolved = resolve(chosen, load_scene(scene_dir), scene_file(scene_dir).parent, list(methods or []) or None)
        for note in resolved.notes:
            if on_note is not None:
                on_note(note)
        notes.extend(resolved.notes)
        runs.extend(resolved.runs)
    if not runs:
        raise ValueError("nothing to run: the notes above say what was dropped from the spec on each scene")
    for run in {(p.method, p.benchmark): p for p in runs}.values():  # bad options fail here, not mid-run
        method_by_name(run.method, benchmark=run.benchmark, **run.method_options)
    return BenchmarkPlan(chosen, scene_dirs, tuple(runs), tuple(notes))


def run_benchmarks(
    plan: BenchmarkPlan,
    out: Path,
    *,
    jobs: int = 1,
    metric_settings: MetricSettings | None = None,
    ray: RayTarget | None = None,
    callbacks: RunCallbacks | None = None,
) -> BenchmarkResult:
    """Run the plan into the run folder `out` (finished runs are not redone) and write `out/results.parquet`.

    `ray` runs one Ray task per run on that cluster (its address is checked before the folder is written),
    else `jobs` processes here.
    """
    callbacks = callbacks or RunCallbacks()
    if ray is not None:
        check_address(ray)  # an unreachable cluster fails here, before the run folder is written
    claim_run_root(out, plan.spec, plan.scene_dirs)
    settings = metric_settings or MetricSettings()
    outcomes: list[RunOutcome] = []

    def done(outcome: RunOutcome) -> None:
        outcomes.append(outcome)
        if callbacks.on_done is not None:
            callbacks.on_done(outcome)

    if callbacks.on_start is not None:
        callbacks.on_start(len(plan.runs))
    if ray is not None:
        run_all_ray(plan.runs, out, ray, settings, on_done=done, on_connect=callbacks.on_connect)
    else:
        run_all(plan.runs, out, jobs=jobs, metric_settings=settings, on_done=done)
    table = collect(out)
    write_table(out / RESULTS_FILE, table)
    return BenchmarkResult(out, tuple(outcomes), table)
