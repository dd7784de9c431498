"""`pivot bench run | score | collect | report`: the PIVOT benchmarks BM1-BM3."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.markup import escape

from pivot_testbed import jsonio
from pivot_testbed.cli.errors import user_errors
from pivot_testbed.progress import show_progress

if TYPE_CHECKING:
    from pivot_testbed.bench.ray_executor import RayTarget
    from pivot_testbed.bench.runner import RunOutcome
    from pivot_testbed.bench.workflow import BenchmarkPlan, BenchmarkResult, RunCallbacks

console = Console()


class Executor(StrEnum):
    LOCAL = "local"
    RAY = "ray"


bench_app = typer.Typer(help="Run, score, collect and report the PIVOT benchmarks BM1-BM3.", no_args_is_help=True)

RunDir = Annotated[Path, typer.Option("--out", help="Run folder: one subfolder per run, results beside them.")]


@bench_app.command("run")
@user_errors
def run(
    spec: Annotated[str, typer.Argument(help="BM1, BM2, BM3, all (the shipped preset), or a TOML spec file.")],
    scene: Annotated[list[Path], typer.Option(help="Processed scene folder (repeatable).")],
    out: RunDir,
    method: Annotated[
        list[str] | None, typer.Option(help="Method(s) to run (default: the spec's), e.g. builtin.")
    ] = None,
    jobs: Annotated[int, typer.Option(help="Runs in parallel, each in its own process.", min=1)] = 1,
    lpips_net: Annotated[str, typer.Option(help="LPIPS backbone: alex (nerfstudio, gsplat) or vgg.")] = "alex",
    executor: Annotated[Executor, typer.Option(help="local: processes on this machine; ray: one Ray task per run.")] = (
        Executor.LOCAL
    ),
    ray_address: Annotated[
        str | None,
        typer.Option(
            "--ray-address",
            "--address",
            help="Ray cluster for --executor ray: HOST:PORT, ray://HOST:PORT or auto (a running instance); "
            "default: RAY_ADDRESS when set, else a local Ray started for the runs (local: that, always).",
            show_default=False,
        ),
    ] = None,
    method_option: Annotated[
        list[str] | None,
        typer.Option(
            "--method-option",
            help="METHOD.KEY=VALUE (a TOML value), merged into the spec's method_options table (repeatable), "
            "e.g. nerfacto.max_num_iterations=500.",
        ),
    ] = None,
    max_unseen_frames: Annotated[
        int | None,
        typer.Option(help="Evaluate at most this many frames per unseen trajectory, evenly spaced.", min=1),
    ] = None,
    holdout: Annotated[
        float | None,
        typer.Option(
            help="Hold out this share of each training trajectory's frames in every benchmark (0-1).",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Run every (benchmark, scene, condition, method, seed) of a spec; finished runs are not redone."""
    from pivot_testbed.bench.ray_executor import ray_target
    from pivot_testbed.bench.workflow import plan_benchmarks, run_benchmarks
    from pivot_testbed.metrics import MetricSettings

    if ray_address is not None and executor is not Executor.RAY:
        raise ValueError(f"--ray-address {ray_address!r} is for --executor ray (this run's executor: {executor})")
    target = ray_target(ray_address) if executor is Executor.RAY else None
    plan = plan_benchmarks(
        spec,
        scene,
        method,
        max_unseen_frames=max_unseen_frames,
        holdout=holdout,
        method_options=method_option or [],
        on_note=print_note,
    )
    settings = MetricSettings(lpips_net=lpips_net)  # type: ignore[arg-type]
    with runs_progress(plan, target) as callbacks:
        result = run_benchmarks(plan, out, jobs=jobs, metric_settings=settings, ray=target, callbacks=callbacks)
    print_runs(plan, result)


def print_note(note: str) -> None:
    console.print(f"[yellow]note:[/] {escape(note)}", highlight=False)


@contextmanager
def runs_progress(plan: BenchmarkPlan, target: RayTarget | None = None) -> Iterator[RunCallbacks]:
    """The runs bar (lines in a log) and a line per finished run while `run_benchmarks` runs the plan."""
    from pivot_testbed.bench.workflow import RunCallbacks

    with show_progress(console) as shown:
        finished = 0

        def done(outcome: RunOutcome) -> None:
            nonlocal finished
            finished += 1
            state = "already done" if outcome.skipped else f"{outcome.seconds:.0f} s"
            shown.print(f"{outcome.plan.relative_dir}: {state}")
            shown.update("runs", finished, len(plan.runs))

        def connected(line: str) -> None:
            defaulted = target is not None and target.source == "default"
            given = " (no --ray-address given, no RAY_ADDRESS set)" if defaulted else ""
            shown.print(f"ray: {line}{given}")

        yield RunCallbacks(on_start=lambda total: shown.update("runs", 0, total), on_done=done, on_connect=connected)


def print_runs(plan: BenchmarkPlan, result: BenchmarkResult) -> None:
    console.print(f"{len(plan.runs)} runs, {len(result.table)} frame rows: {result.results_file}")


SCORE_FORMATS = {".csv": "csv", ".parquet": "parquet"}
"""`bench score --output` suffixes, and the table format each writes."""


@bench_app.command("score")
@user_errors
def score(
    export: Annotated[Path, typer.Argument(help="The export the method read (holds eval_cameras.json).")],
    renders: Annotated[Path, typer.Argument(help="Folder of renders: <frame id>.png for every evaluation camera.")],
    output: Annotated[
        Path, typer.Option("--output", "-o", help="Where to write the per-frame table (.parquet or .csv).")
    ],
    lpips_net: Annotated[str, typer.Option(help="LPIPS backbone: alex or vgg.")] = "alex",
) -> None:
    """Score a folder of renders made by any method against the export's evaluation cameras.

    Renders are 8-bit RGB or RGBA; 16-bit, greyscale and palette renders are converted (said on the console),
    anything else is an error naming the file.
    """
    import pandas as pd

    from pivot_testbed.bench.evaluate import score_renders
    from pivot_testbed.bench.methods.protocol import read_eval_cameras
    from pivot_testbed.bench.results import write_table
    from pivot_testbed.fsutil import atomic_write_text
    from pivot_testbed.metrics import ImageMetrics, MetricSettings

    table_format = SCORE_FORMATS.get(output.suffix.lower())
    if table_format is None:  # checked before any scoring: minutes of LPIPS are not spent on a table not written
        raise ValueError(
            f"--output {output}: expected a {' or '.join(SCORE_FORMATS)} file (the formats written), "
            f"got {output.suffix or 'no suffix'!r}"
        )
    if output.is_dir():
        raise ValueError(f"--output {output}: is a folder; expected a {' or '.join(SCORE_FORMATS)} file")
    cameras = read_eval_cameras(export)
    metrics = ImageMetrics(MetricSettings(lpips_net=lpips_net))  # type: ignore[arg-type]
    conversions: list[str] = []
    with show_progress(console, transient=True) as shown:
        scores = score_renders(
            export,
            renders,
            cameras,
            metrics,
            progress=lambda done, total: shown.update("scored", done, total),
            on_conversion=conversions.append,
        )
    for line in conversions:
        console.print(f"converted: {escape(line)}", highlight=False, soft_wrap=True)
    table = pd.DataFrame([s.__dict__ for s in scores])
    output.parent.mkdir(parents=True, exist_ok=True)
    if table_format == "csv":
        atomic_write_text(output, table.to_csv(index=False))
    else:
        write_table(output, table)
    means = table.groupby("role")[["psnr", "ssim", "lpips"]].mean()
    console.print(means.to_string(float_format=lambda v: f"{v:.4f}"))
    console.print(jsonio.dumps({"metrics": metrics.as_dict()}, "the metric settings"))


@bench_app.command("collect")
@user_errors
def collect_command(run_dir: Annotated[Path, typer.Argument(help="A run folder of `pivot bench run`.")]) -> None:
    """Gather every finished run's rows into RUN_DIR/results.parquet (partial runs are left out)."""
    from pivot_testbed.bench.results import collect, write_table

    table = collect(run_dir)
    write_table(run_dir / "results.parquet", table)
    console.print(f"{len(table)} frame rows from {table.groupby(['benchmark', 'condition']).ngroups} runs")


@bench_app.command("report")
@user_errors
def report(run_dir: Annotated[Path, typer.Argument(help="A run folder of `pivot bench run`.")]) -> None:
    """Tables (Markdown, CSV, LaTeX), figures and report.md for a run folder."""
    from pivot_testbed.bench.report import write_report

    print_report_path(write_report(run_dir))


def print_report_path(path: Path) -> None:
    console.print(f"report: {path}")
