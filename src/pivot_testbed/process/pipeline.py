"""The stages of `pivot process`, each resumable.

After each stage the scene so far is saved atomically as `.pivot/<stage>.json` in the scene folder,
with the fingerprint of the inputs and settings in `.pivot/state.json`. A re-run after a kill
continues after the last finished stage; `from_stage` redoes from a stage on; changed settings or a
changed capture folder redo everything. The final `scene.json` is written only by the last stage, so
a failure never replaces a good scene with a partial one, and nothing already processed is lost.

Registration check: a trajectory with less than `config.min_trajectory_registration` of its frames
registered, or a scene under `config.min_scene_registration`, is a warning naming them (also recorded in
`scene.json` under `stats.registration_health`). With `strict`, it is a `RegistrationError` raised after
the stats stage and before the write stage: no `scene.json` is written (one from an earlier run stays as
it was), the stages done so far are kept, and a run without `strict` writes the scene at once.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict

from pivot_testbed import __version__, jsonio
from pivot_testbed.documents import DocumentError, decode_document, parse_document, write_document
from pivot_testbed.fsutil import atomic_write_text, check_output_folder
from pivot_testbed.process.config import ProcessConfig
from pivot_testbed.process.frames_stage import Progress, run_frames_stage
from pivot_testbed.process.measured import measured_poses
from pivot_testbed.process.outliers import Outlier, outlier_warning, trajectory_outliers
from pivot_testbed.process.raw_capture import GROUND_TRUTH_FILE, RawCapture, read_raw_capture
from pivot_testbed.process.sfm_stage import run_sfm_stage
from pivot_testbed.process.stats_stage import run_stats_stage
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.io import SCENE_FILE, dump_scene, load_scene, save_scene
from pivot_testbed.scene.model import Scene

STATE_DIR = ".pivot"
STATE_FILE = "state.json"
LOG_FILE = "process.log"
log = logging.getLogger("pivot_testbed.process")


class Stage(StrEnum):
    FRAMES = "frames"
    MEASURED = "measured"
    SFM = "sfm"
    STATS = "stats"
    WRITE = "write"


STAGES = list(Stage)


@dataclass
class ProcessReport:
    scene_dir: Path
    scene: Scene | None = None
    ran: list[Stage] = field(default_factory=list)
    skipped: list[Stage] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    """Wall-clock seconds per stage that ran, and per step of the sfm stage (`sfm.features` ...)."""
    cpu_seconds: dict[str, float] = field(default_factory=dict)
    """CPU seconds of this process (all threads), same keys: steadier than wall time on a shared machine."""
    warnings: list[str] = field(default_factory=list)
    ground_truth_attached: bool = False
    """The capture's `ground_truth.json` was added to the written scene as its `true` sources."""


@dataclass(frozen=True)
class ProcessCallbacks:
    """Where `process_capture`'s progress goes, for a caller that hands it on as one value."""

    on_image: Progress | None = None
    on_stage: Callable[[Stage], None] | None = None
    on_step: Callable[[str], None] | None = None


class RegistrationError(ValueError):
    """`--strict`: too few frames registered (the message names the trajectories and shares)."""


def _check_registration(scene: Scene, strict: bool) -> list[str]:
    """The registration check's problems; raises `RegistrationError` with them when `strict`."""
    health = scene.stats.registration_health if scene.stats is not None else None
    problems = [] if health is None else health.problems()
    if strict and problems:
        raise RegistrationError(
            "registration check failed (--strict; no scene.json written): "
            + "; ".join(problems)
            + ". Processing stopped after the stats stage; run again without --strict to write the scene as it is"
        )
    return problems


COLMAP_TIMINGS = tuple(f"sfm.{retry}{step}" for retry in ("", "retry.") for step in ("features", "matching", "mapping"))
"""The sub-timings of the sfm stage spent inside COLMAP (pycolmap calls)."""


def timing_summary(seconds: dict[str, float]) -> str:
    """One line: every timing, and the share of the stages' total spent outside COLMAP."""
    total = sum(v for k, v in seconds.items() if "." not in k)
    colmap = sum(seconds.get(k, 0.0) for k in COLMAP_TIMINGS)
    line = ", ".join(f"{k} {v:.1f} s" for k, v in seconds.items())
    if total > 0:
        line += f"; total {total:.1f} s, outside COLMAP {total - colmap:.1f} s ({(total - colmap) / total:.1%})"
    return line


def _fingerprint(raw_dir: Path, config: ProcessConfig) -> str:
    """Hash of the settings and of the capture folder's file list (names, sizes, modification times)."""
    digest = hashlib.sha256(json.dumps(config.as_dict(), sort_keys=True).encode())
    for path in sorted(p for p in raw_dir.rglob("*") if p.is_file()):
        stat = path.stat()
        digest.update(f"{path.relative_to(raw_dir)}:{stat.st_size}:{stat.st_mtime_ns}".encode())
    return digest.hexdigest()


class ProcessState(BaseModel):
    """`.pivot/state.json`: the stages done (in order) for the settings and capture files of `fingerprint`.

    Each stage's scene is `.pivot/<stage>.json`, a `scene.json` document.
    """

    model_config = ConfigDict(extra="forbid")

    fingerprint: str
    completed: list[Stage]


class _State:
    def __init__(self, scene_dir: Path, fingerprint: str) -> None:
        self.folder = scene_dir / STATE_DIR
        self.file = self.folder / STATE_FILE
        self.fingerprint = fingerprint
        self.completed: list[str] = []
        if self.file.is_file():
            document = decode_document(self.file)
            try:
                state = parse_document(document, self.file, ProcessState)
            except DocumentError:  # another layout: nothing is resumed, every stage runs again
                return
            if state.fingerprint == fingerprint:
                self.completed = [stage.value for stage in state.completed]

    def snapshot(self, stage: Stage) -> Path:
        return self.folder / f"{stage.value}.json"

    def finish(self, stage: Stage, scene: Scene) -> None:
        atomic_write_text(self.snapshot(stage), dump_scene(scene))
        self.completed = [s for s in self.completed if STAGES.index(Stage(s)) < STAGES.index(stage)]
        self.completed.append(stage.value)
        write_document(
            self.file, ProcessState(fingerprint=self.fingerprint, completed=[Stage(s) for s in self.completed])
        )

    def resume_point(self, from_stage: Stage | None) -> tuple[int, Scene | None]:
        """Index of the first stage to run, and the scene the stage before it left."""
        done = 0
        while done < len(STAGES) and STAGES[done].value in self.completed:
            done += 1
        if from_stage is not None:
            done = min(done, STAGES.index(from_stage))
        if done == 0:
            return 0, None
        return done, load_scene(self.snapshot(STAGES[done - 1]))


def run_measured_stage(scene: Scene, config: ProcessConfig) -> tuple[Scene, list[str]]:
    """Measured poses of every frame; gross outliers (`process.outliers`) are warned about, recorded in the
    provenance (`measured_outliers`) and, with `config.drop_outliers`, left without a measured pose."""
    out = scene.model_copy(deep=True)
    found: list[Outlier] = []
    for trajectory in out.trajectories:
        readings = [f.raw for f in trajectory.frames]
        if any(r is None for r in readings):
            missing = next(f.id for f in trajectory.frames if f.raw is None)
            raise ValueError(f"frame {missing}: no device readings")
        ids = [f.id for f in trajectory.frames]
        present = [r for r in readings if r is not None]
        poses = measured_poses(
            present,
            ids,
            out.origin,
            config.yaw_source,
            config.default_horizontal_accuracy_m,
            config.default_vertical_accuracy_m,
            config.takeoff_height_m,
        )
        outliers = trajectory_outliers(
            ids,
            present,
            [f.timestamp for f in trajectory.frames],
            trajectory.metadata.capture_device,
            config.default_horizontal_accuracy_m,
            config.default_vertical_accuracy_m,
            config.takeoff_height_m,
        )
        dropped = {o.frame for o in outliers} if config.drop_outliers else set()
        for frame, pose in zip(trajectory.frames, poses, strict=True):
            frame.poses.pop(PoseSource.MEASURED, None)
            if frame.id not in dropped:
                frame.poses[PoseSource.MEASURED] = pose
        found.extend(outliers)
    out.provenance.pop("measured_outliers", None)
    if not found:
        return Scene.model_validate(out.model_dump()), []
    out.provenance["measured_outliers"] = {
        "dropped": config.drop_outliers,
        "frames": {o.frame: list(o.reasons) for o in found},
    }
    return Scene.model_validate(out.model_dump()), [outlier_warning(found, config.drop_outliers)]


def default_scene_name(raw_dir: Path, scene_dir: Path) -> str:
    """The name a scene gets without `--name`: from the capture's metadata, else the scene folder's name.

    The only capture that names itself is a synthetic one: its `ground_truth.json` records the preset and
    the seed it was made from (`synth-demo-seed0`); nothing of the truth itself is read. A real capture's
    files (the v1 catalogue, photos, videos, logs) carry no scene name, and its folder is most often called
    `raw` or `capture`, so the name is that of the folder the scene is written to.
    """
    truth = raw_dir / GROUND_TRUTH_FILE
    if truth.is_file():
        try:
            generator = jsonio.read_json(truth)["generator"]
            return f"synth-{generator['preset']}-seed{int(generator['seed'])}"
        except (ValueError, KeyError, TypeError):
            log.warning("%s: no generator preset and seed; the scene is named after its folder", truth)
    return scene_dir.resolve().name


def check_scene_name(name: str) -> str:
    """A scene name is one path component: benchmark runs are filed under it (`BM1/<scene>/...`)."""
    if not name.strip() or set(name) == {"."} or any(c in name for c in "/\\"):
        raise ValueError(
            f"scene name {name!r}: expected a non-empty name without / or \\, not only dots (it names folders)"
        )
    return name


def _attach_log(scene_dir: Path) -> logging.Handler:
    scene_dir.mkdir(parents=True, exist_ok=True)
    handler = logging.FileHandler(scene_dir / LOG_FILE, encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    return handler


def process_capture(
    raw_dir: Path,
    scene_dir: Path,
    config: ProcessConfig | None = None,
    from_stage: Stage | None = None,
    scene_name: str | None = None,
    progress: Progress | None = None,
    on_stage: Callable[[Stage], None] | None = None,
    on_step: Callable[[str], None] | None = None,
    strict: bool = False,
    attach_ground_truth: bool = False,
) -> ProcessReport:
    """Run (or resume) every stage; returns the final scene and what ran.

    `progress` follows the images of the frames stage, `on_stage` each stage as it starts, `on_step` each
    step of the sfm stage (`features`, `matching`, `mapping`, `georegistration`) as it starts. `strict`
    makes the registration check an error (module docstring). `attach_ground_truth` (synthetic captures)
    adds the true poses and intrinsics of the capture's `ground_truth.json` to the written scene as its
    `true` sources, after the last stage: no stage reads them.
    """
    config = config or ProcessConfig()
    check_output_folder(
        Path(scene_dir), [("capture folder", Path(raw_dir))], (STATE_DIR, SCENE_FILE, LOG_FILE), "pivot process"
    )
    raw = read_raw_capture(raw_dir, config.calibration_files)
    name = check_scene_name(scene_name) if scene_name is not None else default_scene_name(raw_dir, scene_dir)
    handler = _attach_log(scene_dir)
    try:
        state = _State(scene_dir, _fingerprint(raw_dir, config))
        first, scene = state.resume_point(from_stage)
        report = ProcessReport(scene_dir=scene_dir, skipped=STAGES[:first])
        for stage in STAGES[first:]:
            if stage is Stage.WRITE and scene is not None:
                _check_registration(scene, strict)
            if on_stage:
                on_stage(stage)
            log.info("stage %s: start", stage.value)
            start, cpu = time.perf_counter(), time.process_time()
            scene = _run_stage(stage, scene, raw, scene_dir, name, config, report, progress, on_step)
            report.seconds[stage.value] = time.perf_counter() - start
            report.cpu_seconds[stage.value] = time.process_time() - cpu
            state.finish(stage, scene)
            report.ran.append(stage)
            log.info("stage %s: done in %.1f s", stage.value, report.seconds[stage.value])
        if scene is not None and scene.name != name:  # resumed with another name: renaming redoes no stage
            log.info("renamed the scene from %r to %r", scene.name, name)
            scene = scene.model_copy(update={"name": name})
            save_scene(scene, scene_dir)
            state.finish(STAGES[-1], scene)
        if attach_ground_truth and scene is not None:
            scene = _with_ground_truth(raw_dir, scene_dir)
            report.ground_truth_attached = True
        report.scene = scene
        if scene is not None:
            report.warnings.extend(scene.provenance.get("sfm", {}).get("warnings", []))
            report.warnings.extend(_check_registration(scene, strict))
        log.info("timings: %s", timing_summary(report.seconds))
        log.info("CPU timings: %s", timing_summary(report.cpu_seconds))
        for warning in report.warnings:
            log.warning(warning)
        return report
    except Exception as error:
        log.error("failed: %s", error)
        raise
    finally:
        log.removeHandler(handler)
        handler.close()


def _with_ground_truth(raw_dir: Path, scene_dir: Path) -> Scene:
    """The written scene with the capture's ground truth attached, saved over it."""
    from pivot_testbed.synth.ground_truth import read_ground_truth  # synthetic captures only: loaded when asked
    from pivot_testbed.synth.truth_in_scene import attach_ground_truth

    scene = attach_ground_truth(load_scene(scene_dir), read_ground_truth(raw_dir))
    save_scene(scene, scene_dir)
    return scene


def _run_stage(
    stage: Stage,
    scene: Scene | None,
    raw: RawCapture,
    scene_dir: Path,
    scene_name: str,
    config: ProcessConfig,
    report: ProcessReport,
    progress: Progress | None,
    on_step: Callable[[str], None] | None,
) -> Scene:
    if stage is Stage.FRAMES:
        scene, warnings = run_frames_stage(raw, scene_dir, scene_name, config, progress)
        report.warnings.extend(warnings)
        return scene
    assert scene is not None
    if stage is Stage.MEASURED:
        scene, warnings = run_measured_stage(scene, config)
        report.warnings.extend(warnings)
        return scene
    if stage is Stage.SFM:
        scene, timings = run_sfm_stage(scene, scene_dir, config, on_step)
        report.seconds.update({f"sfm.{k}": v for k, v in timings.wall_s.items()})
        report.cpu_seconds.update({f"sfm.{k}": v for k, v in timings.cpu_s.items()})
        return scene
    if stage is Stage.STATS:
        return run_stats_stage(scene, config.min_trajectory_registration, config.min_scene_registration)
    provenance: dict[str, Any] = dict(scene.provenance)
    provenance.update({"package": f"pivot-testbed {__version__}", "process": config.as_dict(), "raw": str(raw.root)})
    final = scene.model_copy(update={"provenance": provenance})
    save_scene(final, scene_dir)
    return final
