"""The Ray executor on a real local cluster (127.0.0.1): a worker killed mid-run, the same results as local."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest

from pivot_testbed.bench.plan import resolve
from pivot_testbed.bench.ray_executor import run_all_ray
from pivot_testbed.bench.results import collect
from pivot_testbed.bench.runner import RunOutcome, run_all
from pivot_testbed.bench.spec import parse_spec
from pivot_testbed.scene.io import load_scene

SPEC = """
name = "ray-small"
[benchmarks.BM2]
train = ["orbit_inward_*"]
holdout = 0.15
conditions = [{ poses = "OO" }, { poses = "MM" }]
"""
RAY = Path(os.environ.get("VIRTUAL_ENV", Path(__file__).resolve().parents[2] / ".venv")) / "bin" / "ray"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.fixture()
def ray_cluster(monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """`ray start --head` on 127.0.0.1 with 2 CPUs; its sockets in a short temporary folder (AF_UNIX limit).

    Ray's token authentication is off for this throwaway loopback cluster (a token would be written to the
    home folder); real clusters keep it on.
    """
    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")
    if not RAY.is_file():
        pytest.fail(f"the ray command is missing at {RAY}: install the test extras")
    temp = Path(tempfile.mkdtemp(prefix="ray"))
    port = _free_port()
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    start = [str(RAY), "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}", "--num-cpus=2",
             "--num-gpus=0", "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp}"]  # fmt: skip
    subprocess.run(start, check=True, capture_output=True, env=env, timeout=120)
    try:
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([str(RAY), "stop", "--force"], capture_output=True, env=env, timeout=120, check=False)
        shutil.rmtree(temp, ignore_errors=True)


def _run_one_workers() -> list[int]:
    """PIDs of Ray workers executing a benchmark run (Ray titles them `ray::run_one`)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                command = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if command.startswith(b"ray::run_one"):
                pids.append(int(entry.name))
    return pids


@pytest.mark.slow
def test_ray_results_equal_local_after_a_worker_is_killed(
    ray_cluster: str, tiny_scene: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    plans = resolve(parse_spec(SPEC, "ray.toml"), load_scene(tiny_scene), tiny_scene).runs
    killed: list[int] = []

    def kill_one_worker() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            workers = _run_one_workers()
            if workers:
                time.sleep(2.0)  # mid-run: the export is written, training under way
                os.kill(workers[0], signal.SIGKILL)
                killed.append(workers[0])
            time.sleep(0.1)

    killer = threading.Thread(target=kill_one_worker)
    killer.start()
    outcomes: list[RunOutcome] = run_all_ray(plans, tmp_path / "ray", address=ray_cluster)
    killer.join()
    assert killed, "no Ray worker was seen running a benchmark"
    assert len(outcomes) == len(plans) and not any(o.skipped for o in outcomes)

    monkeypatch.setenv("PIVOT_CACHE_DIR", str(tmp_path / "local-cache"))  # features matched afresh, not Ray's
    run_all(plans, tmp_path / "local")
    on_ray, local = collect(tmp_path / "ray"), collect(tmp_path / "local")
    pd.testing.assert_frame_equal(on_ray, local)

    again = run_all_ray(plans, tmp_path / "ray", address=ray_cluster)
    assert all(o.skipped for o in again)  # finished runs are never rerun
