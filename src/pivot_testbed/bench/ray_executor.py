"""Benchmark runs as Ray tasks: one task per run, on a local or multi-node Ray cluster.

Each task is `runner.run_one`: it writes its results into its own run folder under the run root, which
must be storage every node sees (a shared file system), and its done marker last. A worker lost
mid-run (a killed process, a lost node) makes Ray retry the task (`max_retries`); the retried run finds
no done marker and redoes that run from scratch, and finished runs are never rerun. Collection reads
the run folders exactly as for the local executor.

Which Ray: an address given (`--ray-address`, else the `RAY_ADDRESS` environment variable) is a cluster to
connect to, checked first so that an address where no head node answers is an error naming it rather than
minutes of retries; without one, a local Ray starts for the runs and stops after them, with the CPUs and
GPUs this process may use, every socket on 127.0.0.1 (the address `local` asks for that explicitly).
"""

from __future__ import annotations

import os
import socket
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pivot_testbed.bench.methods.registry import method_spec
from pivot_testbed.bench.plan import RunPlan
from pivot_testbed.bench.runner import RunOutcome, benchmark_normalizations, run_one
from pivot_testbed.metrics import MetricSettings

LOCAL = "local"
"""The address that starts a Ray on this machine for the runs (what no address means)."""
ADDRESS_ENV = "RAY_ADDRESS"
PROBE_TIMEOUT_S = 5.0
"""How long a given HOST:PORT may take to accept a connection before it counts as unreachable."""
_LOOPBACK_ONLY_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
"""Ray's single-machine switch ("0": every node and worker binds to 127.0.0.1); read when ray is imported."""


class RayAddressError(ValueError):
    """No Ray cluster at the address given: the message names the address and where it came from."""


@dataclass(frozen=True)
class RayTarget:
    address: str
    """HOST:PORT, ray://HOST:PORT, auto (a running instance found by Ray) or local (start one)."""
    source: str
    """Where the address came from, for messages: `--ray-address`, `RAY_ADDRESS` or `default`."""


def ray_target(option: str | None, environ: Mapping[str, str] = os.environ) -> RayTarget:
    """The option when given, else RAY_ADDRESS when set, else a local Ray."""
    if option is not None and option.strip():
        return RayTarget(option.strip(), "--ray-address")
    if environ.get(ADDRESS_ENV, "").strip():
        return RayTarget(environ[ADDRESS_ENV].strip(), ADDRESS_ENV)
    return RayTarget(LOCAL, "default")


def local_resources() -> tuple[int, int]:
    """(CPUs, GPUs) this process may use: its CPU affinity (a batch job's share), the visible CUDA devices."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    if visible is not None:
        devices = [d.strip() for d in visible.split(",")]
        gpus = next((i for i, d in enumerate(devices) if not d or d.startswith("-")), len(devices))
    else:
        import torch

        gpus = torch.cuda.device_count()
    return cpus, gpus


def check_address(target: RayTarget) -> None:
    """A concrete address must accept a connection within PROBE_TIMEOUT_S (Ray itself retries for minutes).

    `local` and `auto` pass (Ray finds a running instance for `auto`, or says quickly that there is none).
    """
    address = target.address
    if address in {LOCAL, "auto"}:
        return
    scheme, has_scheme, rest = address.partition("://")
    host, _, port = (rest if has_scheme else address).rpartition(":")
    if (has_scheme and scheme != "ray") or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise RayAddressError(f"{target.source} {address!r}: expected HOST:PORT, ray://HOST:PORT, auto or local")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=PROBE_TIMEOUT_S):
            pass
    except OSError as error:
        reason = "timed out" if isinstance(error, TimeoutError) else error.strerror or str(error)
        raise RayAddressError(
            f"{target.source} {address!r}: no Ray head node answers at {host}:{port} ({reason}); start one there "
            f"(`ray start --head --port={port}`) or give no address to start a local Ray for the runs"
        ) from None


@contextmanager
def _loopback_only(active: bool) -> Iterator[None]:
    """While active, a Ray started from here binds to 127.0.0.1 only.

    Ray reads the switch when it is first imported (nothing in the package imports it before `run_all_ray`);
    where it was imported earlier, the local Ray binds as Ray chooses, and the line `_connect` returns says where.
    """
    if not active:
        yield
        return
    previous = os.environ.get(_LOOPBACK_ONLY_ENV)
    os.environ[_LOOPBACK_ONLY_ENV] = "0"
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop(_LOOPBACK_ONLY_ENV, None)
        else:
            os.environ[_LOOPBACK_ONLY_ENV] = previous


def _connect(target: RayTarget) -> str:
    """ray.init for the target; returns one line saying what it started or connected to."""
    import ray

    if target.address == LOCAL:
        cpus, gpus = local_resources()
        ray.init(
            address=LOCAL,
            num_cpus=cpus,
            num_gpus=gpus,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
        host = ray.get_runtime_context().gcs_address.rpartition(":")[0]
        return f"started a local Ray on {host} with {cpus} CPUs and {gpus} GPUs for these runs"
    check_address(target)
    try:
        ray.init(address=target.address, include_dashboard=False, log_to_driver=False, configure_logging=False)
    except ConnectionError as error:
        raise RayAddressError(f"{target.source} {target.address!r}: {error}") from None
    resources = ray.cluster_resources()
    return (
        f"connected to the Ray cluster at {target.address} ({target.source}): "
        f"{resources.get('CPU', 0):g} CPUs, {resources.get('GPU', 0):g} GPUs"
    )


def task_resources(plan: RunPlan, cpus_per_run: float) -> dict[str, float]:
    """What the run's Ray task asks for: one GPU when its method's spec says the run needs one (`MethodSpec.gpus`:
    always, or only when its options ask for CUDA, so a CPU-only cluster still schedules CPU runs), CPUs else."""
    wants_gpu = method_spec(plan.method).wants_gpu(plan.method_options)
    return {"num_cpus": cpus_per_run, "num_gpus": 1.0 if wants_gpu else 0.0}


def run_all_ray(
    plans: Sequence[RunPlan],
    run_root: Path,
    address: str | RayTarget | None = None,
    metric_settings: MetricSettings | None = None,
    cpus_per_run: float = 1.0,
    max_retries: int = 3,
    on_done: Callable[[RunOutcome], None] | None = None,
    on_connect: Callable[[str], None] | None = None,
) -> list[RunOutcome]:
    """Submit every plan as a Ray task and wait for all.

    `address`: a `RayTarget`, or an address as the option takes it (None or `local`: start a local Ray).
    Ray already initialised in this process is used as it is. `on_connect` gets the line of `_connect`.
    """
    target = address if isinstance(address, RayTarget) else RayTarget(address or LOCAL, "address")
    settings = metric_settings or MetricSettings()
    normalizations = benchmark_normalizations(plans)
    with _loopback_only(target.address == LOCAL):  # the raylet it starts inherits the setting
        import ray

        started_here = not ray.is_initialized()
        if started_here:
            line = _connect(target)
            if on_connect:
                on_connect(line)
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
        if started_here and ray.is_initialized():
            ray.shutdown()
