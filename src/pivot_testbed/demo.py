"""`pivot demo` as a function: the main job on the embedded default, end to end (`run_demo`).

A synthetic scene is captured (as `pivot synth --preset demo`), processed (as `pivot process`, with its
ground truth attached afterwards for the TT and true-intrinsics conditions), run through BM1-BM3 with the
built-in method and, beside it, the oracle (the true world through the same cameras: what each
condition's camera errors cost when nothing adapts to them) (as `pivot bench run all --method builtin
--method oracle --max-unseen-frames 12 --holdout 0.45 --jobs 2`), and reported (as `pivot bench report`).
Every step resumes: a second run reuses what the first one finished.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

# The stages are imported when the demo runs, so that `pivot demo --help` reads these constants quickly.
if TYPE_CHECKING:
    from pivot_testbed.bench.workflow import BenchmarkPlan, BenchmarkResult, RunCallbacks
    from pivot_testbed.process.config import ProcessConfig
    from pivot_testbed.process.pipeline import ProcessCallbacks, ProcessReport
    from pivot_testbed.synth.capture import CaptureResult, ProgressCallback
    from pivot_testbed.synth.presets import SynthConfig

DEMO_FEATURES = 1500
"""SIFT features per 640-pixel demo image (4K drone photos keep the default 8192)."""
DEMO_GLOBAL_BA_RATIO = 1.7
"""Global bundle adjustment after the model grew 1.7x (the default 1.4): the demo's images are small."""
DEMO_METHODS = ("builtin", "oracle")
"""The oracle costs the demo about a minute and a half of CPU (ray-tracing 138 frames) and shows the size of
each condition's effect apart from the reconstruction's own errors."""
DEMO_UNSEEN_FRAMES = 12
"""BM1 renders 12 frames of each unseen trajectory, not all (60 of the demo's 124): the demo's time budget."""
DEMO_HOLDOUT = 0.45
"""Share of each training trajectory held out: the demo's trajectories are short (36 frames per inward orbit),
so PIVOT v1's 10% would leave 7 evaluation frames in BM2 / BM3; 45% gives 32, over `min_paired_frames` (30)."""


class DemoHooks(Protocol):
    """What `run_demo` tells as it goes (the `pivot demo` command prints it); `QuietHooks` tells nothing."""

    def step(self, title: str) -> None:
        """A step starts, e.g. `2/4 pivot process (ground truth attached afterwards)`."""

    def synthesizing(self, config: SynthConfig) -> AbstractContextManager[ProgressCallback | None]: ...

    def synthesized(self, result: CaptureResult, config: SynthConfig) -> None: ...

    def processing(self) -> AbstractContextManager[ProcessCallbacks]: ...

    def processed(self, report: ProcessReport) -> None: ...

    def note(self, note: str) -> None:
        """What the benchmark spec dropped or adapted on the demo scene."""

    def benchmarking(self, plan: BenchmarkPlan) -> AbstractContextManager[RunCallbacks]: ...

    def benchmarked(self, plan: BenchmarkPlan, result: BenchmarkResult) -> None: ...

    def reported(self, path: Path) -> None: ...


class QuietHooks:
    """Hooks that show nothing (a demo run from Python)."""

    def step(self, title: str) -> None:
        pass

    @contextmanager
    def synthesizing(self, config: SynthConfig) -> Iterator[ProgressCallback | None]:
        yield None

    def synthesized(self, result: CaptureResult, config: SynthConfig) -> None:
        pass

    @contextmanager
    def processing(self) -> Iterator[ProcessCallbacks]:
        from pivot_testbed.process.pipeline import ProcessCallbacks

        yield ProcessCallbacks()

    def processed(self, report: ProcessReport) -> None:
        pass

    def note(self, note: str) -> None:
        pass

    @contextmanager
    def benchmarking(self, plan: BenchmarkPlan) -> Iterator[RunCallbacks]:
        from pivot_testbed.bench.workflow import RunCallbacks

        yield RunCallbacks()

    def benchmarked(self, plan: BenchmarkPlan, result: BenchmarkResult) -> None:
        pass

    def reported(self, path: Path) -> None:
        pass


@dataclass(frozen=True)
class DemoResult:
    capture_dir: Path
    scene_dir: Path
    runs_dir: Path
    capture: CaptureResult | None
    """None where an earlier demo's capture (its `ground_truth.json` present) was reused."""
    process: ProcessReport
    benchmarks: BenchmarkResult
    report: Path
    """`runs/report.md` (its tables and figures in `runs/report/`)."""


def demo_process_config() -> ProcessConfig:
    """`pivot process` with `--max-num-features 1500 --global-ba-ratio 1.7`, its other options left as they are."""
    from pivot_testbed.process.config import ProcessConfig
    from pivot_testbed.sfm.mapping import MappingOptions

    return ProcessConfig(max_num_features=DEMO_FEATURES, mapping=MappingOptions(global_ba_ratio=DEMO_GLOBAL_BA_RATIO))


def run_demo(
    out: Path,
    *,
    preset: str = "demo",
    seed: int = 0,
    jobs: int = 2,
    max_unseen_frames: int = DEMO_UNSEEN_FRAMES,
    gsplat: bool = False,
    hooks: DemoHooks | None = None,
) -> DemoResult:
    """Capture (unless `out/capture` holds one), process, benchmark and report under `out`.

    `preset` and `seed` choose the synthetic capture (`tiny` for a quick look), `jobs` the benchmark runs in
    parallel, `max_unseen_frames` the frames evaluated per unseen trajectory; `gsplat` adds the gsplat method.
    """
    from pivot_testbed.bench.report import write_report
    from pivot_testbed.bench.workflow import plan_benchmarks, run_benchmarks
    from pivot_testbed.metrics import MetricSettings
    from pivot_testbed.process.pipeline import process_capture
    from pivot_testbed.synth.capture import write_capture
    from pivot_testbed.synth.configure import synth_config
    from pivot_testbed.synth.ground_truth import GROUND_TRUTH_NAME

    hooks = hooks or QuietHooks()
    capture_dir, scene_dir, runs_dir = out / "capture", out / "scene", out / "runs"
    captured = None
    if not (capture_dir / GROUND_TRUTH_NAME).is_file():
        hooks.step(f"1/4 pivot synth --preset {preset}")
        config = synth_config(preset, seed)
        with hooks.synthesizing(config) as progress:
            captured = write_capture(config, capture_dir, overwrite=capture_dir.exists(), progress=progress)
        hooks.synthesized(captured, config)
    hooks.step("2/4 pivot process (ground truth attached afterwards)")
    with hooks.processing() as callbacks:
        processed = process_capture(
            capture_dir,
            scene_dir,
            demo_process_config(),
            progress=callbacks.on_image,
            on_stage=callbacks.on_stage,
            on_step=callbacks.on_step,
            attach_ground_truth=True,
        )
    hooks.processed(processed)
    methods = [*DEMO_METHODS, *(["gsplat"] if gsplat else [])]
    hooks.step(f"3/4 pivot bench run all {' '.join(f'--method {m}' for m in methods)}")
    plan = plan_benchmarks(
        "all", [scene_dir], methods, max_unseen_frames=max_unseen_frames, holdout=DEMO_HOLDOUT, on_note=hooks.note
    )
    with hooks.benchmarking(plan) as run_callbacks:
        benchmarks = run_benchmarks(
            plan, runs_dir, jobs=jobs, metric_settings=MetricSettings(lpips_net="alex"), callbacks=run_callbacks
        )
    hooks.benchmarked(plan, benchmarks)
    hooks.step("4/4 pivot bench report")
    report = write_report(runs_dir)
    hooks.reported(report)
    return DemoResult(capture_dir, scene_dir, runs_dir, captured, processed, benchmarks, report)
