"""What `pivot demo` prints of each step: what the step's own command prints, under a rule naming it."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console

from pivot_testbed.cli import bench_command, process_command, synth_command

if TYPE_CHECKING:
    from pivot_testbed.bench.workflow import BenchmarkPlan, BenchmarkResult, RunCallbacks
    from pivot_testbed.process.pipeline import ProcessCallbacks, ProcessReport
    from pivot_testbed.synth.capture import CaptureResult, ProgressCallback
    from pivot_testbed.synth.presets import SynthConfig


console = Console()


class ConsoleHooks:
    """`pivot_testbed.demo.DemoHooks` on the console."""

    def step(self, title: str) -> None:
        console.rule(title)

    @contextmanager
    def synthesizing(self, config: SynthConfig) -> Iterator[ProgressCallback | None]:
        with synth_command.synth_progress(config) as progress:
            yield progress

    def synthesized(self, result: CaptureResult, config: SynthConfig) -> None:
        synth_command.print_capture(result, config)

    @contextmanager
    def processing(self) -> Iterator[ProcessCallbacks]:
        with process_command.process_progress() as callbacks:
            yield callbacks

    def processed(self, report: ProcessReport) -> None:
        process_command.print_process_report(report)

    def note(self, note: str) -> None:
        bench_command.print_note(note)

    @contextmanager
    def benchmarking(self, plan: BenchmarkPlan) -> Iterator[RunCallbacks]:
        with bench_command.runs_progress(plan) as callbacks:
            yield callbacks

    def benchmarked(self, plan: BenchmarkPlan, result: BenchmarkResult) -> None:
        bench_command.print_runs(plan, result)

    def reported(self, path: Path) -> None:
        bench_command.print_report_path(path)
