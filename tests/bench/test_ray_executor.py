"""The Ray executor: which Ray it uses, a clear error for an address where none answers, and, on a real local
cluster (127.0.0.1), a worker killed mid-run with the same results as local."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from pivot_testbed.bench.plan import resolve
from pivot_testbed.bench.ray_executor import RayAddressError, RayTarget, check_address, ray_target, run_all_ray
from pivot_testbed.bench.results import collect
from pivot_testbed.bench.runner import RunOutcome, run_all
from pivot_testbed.bench.spec import parse_spec
from pivot_testbed.cli.main import app
from pivot_testbed.scene.example import example_scene
from pivot_testbed.scene.io import load_scene, save_scene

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


def test_the_address_is_the_option_else_ray_address_else_a_local_ray() -> None:
    environ = {"RAY_ADDRESS": "head:6379"}
    assert ray_target("10.0.0.5:6379", environ) == RayTarget("10.0.0.5:6379", "--ray-address")
    assert ray_target(None, environ) == RayTarget("head:6379", "RAY_ADDRESS")
    assert ray_target(None, {}) == RayTarget("local", "default")
    assert ray_target(None, {"RAY_ADDRESS": " "}) == RayTarget("local", "default")
    assert ray_target("local", environ) == RayTarget("local", "--ray-address")  # a local Ray even with RAY_ADDRESS


def test_an_address_where_no_head_node_answers_is_an_error_naming_it() -> None:
    port = _free_port()  # nothing listens there
    with pytest.raises(RayAddressError, match=rf"RAY_ADDRESS '127.0.0.1:{port}': no Ray head node answers at"):
        check_address(RayTarget(f"127.0.0.1:{port}", "RAY_ADDRESS"))
    for malformed in ("head", "head:port", "http://head:8265", "head:70000"):
        with pytest.raises(RayAddressError, match=r"expected HOST:PORT, ray://HOST:PORT, auto or local"):
            check_address(RayTarget(malformed, "--ray-address"))
    check_address(RayTarget("local", "default"))  # nothing to reach
    check_address(RayTarget("auto", "--ray-address"))  # Ray looks it up itself


def test_bench_run_refuses_an_unreachable_address_naming_it_before_writing(tmp_path: Path) -> None:
    save_scene(example_scene(frames_per_trajectory=4), tmp_path / "scene")
    out, port = tmp_path / "runs", _free_port()
    command = ["bench", "run", "BM2", "--scene", str(tmp_path / "scene"), "--method", "builtin", "--out", str(out),
               "--executor", "ray"]  # fmt: skip
    given = CliRunner().invoke(app, [*command, "--ray-address", f"127.0.0.1:{port}"])
    assert given.exit_code == 2, given.output
    assert f"--ray-address '127.0.0.1:{port}': no Ray head node answers" in " ".join(given.output.split())
    from_environment = CliRunner().invoke(app, command, env={"RAY_ADDRESS": f"127.0.0.1:{port}"})
    assert from_environment.exit_code == 2, from_environment.output
    assert f"RAY_ADDRESS '127.0.0.1:{port}'" in from_environment.output
    assert "Traceback" not in given.output + from_environment.output
    assert not out.exists()
    local = CliRunner().invoke(app, ["bench", "run", "BM2", "--scene", str(tmp_path / "scene"), "--out", str(out),
                                     "--ray-address", "auto"])  # fmt: skip
    assert local.exit_code == 2 and "--ray-address 'auto' is for --executor ray" in local.output


@pytest.mark.slow
def test_without_an_address_a_local_ray_starts_on_loopback_with_this_job_s_cpus(tmp_path: Path) -> None:
    """In a fresh process (Ray reads its loopback switch at import), as `pivot bench run --executor ray` does."""
    temp = Path(tempfile.mkdtemp(prefix="ray"))  # short: Ray's AF_UNIX socket paths
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    env.update(RAY_AUTH_MODE="disabled", RAY_USAGE_STATS_ENABLED="0", RAY_TMPDIR=str(temp), CUDA_VISIBLE_DEVICES="")
    code = (
        "import sys\n"
        "from pathlib import Path\n"
        "from pivot_testbed.bench.ray_executor import run_all_ray\n"
        "def connected(line):\n"
        "    import ray\n"
        "    print(line)\n"
        "    print(sorted({node['NodeManagerAddress'] for node in ray.nodes()}))\n"
        "run_all_ray([], Path(sys.argv[1]), on_connect=connected)\n"
        "import ray\n"
        "print(ray.is_initialized())\n"
    )
    try:
        done = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True,
                              env=env, timeout=300, check=False)  # fmt: skip
    finally:
        shutil.rmtree(temp, ignore_errors=True)
    assert done.returncode == 0, done.stderr[-3000:]
    cpus = len(os.sched_getaffinity(0))
    assert done.stdout.splitlines() == [
        f"started a local Ray on 127.0.0.1 with {cpus} CPUs and 0 GPUs for these runs",
        "['127.0.0.1']",
        "False",  # stopped after the runs
    ]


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


def test_a_task_asks_for_a_gpu_only_for_a_method_that_will_use_one() -> None:
    from dataclasses import replace

    from pivot_testbed.bench.ray_executor import task_resources

    spec = parse_spec(
        'name = "t"\nmethods = ["builtin"]\n[benchmarks.BM2]\ntrain = ["orbit_inward_low"]\n'
        'conditions = [{ poses = "OO" }]\n',
        "gpu.toml",
    )
    [plan] = resolve(spec, example_scene(), Path("scene")).runs
    gpus = {
        (method, device): task_resources(replace(plan, method=method, method_options=options), 1.0)["num_gpus"]
        for method, device, options in (
            ("builtin", None, {}),
            ("nerfacto", None, {}),
            ("gsplat", "cpu", {}),
            ("gsplat", "cuda", {"device": "cuda"}),
        )
    }
    assert gpus == {("builtin", None): 0.0, ("nerfacto", None): 1.0, ("gsplat", "cpu"): 0.0, ("gsplat", "cuda"): 1.0}
