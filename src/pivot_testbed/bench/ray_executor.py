"""Benchmark runs as Ray tasks: one task per run, on a local or multi-node Ray cluster.

Each task is `runner.run_one`: it writes its results into its own run folder under the run root, which
must be storage every node sees (a shared file system), and its done marker last. A worker lost
mid-run (a killed process, a lost node) makes Ray retry the task (`max_retries`); the retried run finds
no done marker and redoes that run from scratch, and finished runs are never rerun. Collection reads
the run folders exactly as for the local executor.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from pivot_testbed.bench.plan import RunPlan
from pivot_testbed.bench.runner import RunOutcome, benchmark_normalizations, run_one
from pivot_testbed.metrics import MetricSettings

GPU_METHODS = frozenset({"nerfacto", "splatfacto", "gsplat"})
"""Methods whose task asks Ray for a GPU; every other method asks for CPUs only."""


def task_resources(plan: RunPlan, cpus_per_run: float) -> dict[str, float]:
    return {"num_cpus": cpus_per_run, "num_gpus": 1.0 if plan.method in GPU_METHODS else 0.0}


def run_all_ray(
    plans: Sequence[RunPlan],
    run_root: Path,
    address: str | None = "auto",
    metric_settings: MetricSettings | None = None,
    cpus_per_run: float = 1.0,
    max_retries: int = 3,
    on_done: Callable[[RunOutcome], None] | None = None,
) -> list[RunOutcome]:
    """Submit every plan as a Ray task and wait for all; `address` as for `ray.init` (None: a local cluster)."""
    import ray

    settings = metric_settings or MetricSettings()
    normalizations = benchmark_normalizations(plans)
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        remote = ray.remote(max_retries=max_retries, retry_exceptions=False)(run_one)
        pending: dict[Any, RunPlan] = {
            remote.options(**task_resources(plan, cpus_per_run)).remote(
                plan, run_root.resolve(), normalizations[(plan.benchmark, plan.scene_name)], settings
            ): plan
            for plan in plans
        }
        outcomes: list[RunOutcome] = []
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                pending.pop(ref)
                outcome = ray.get(ref)
                outcomes.append(outcome)
                if on_done:
                    on_done(outcome)
        return outcomes
    finally:
        if started_here:
            ray.shutdown()
