"""Declarative benchmark specifications (TOML), shipped as presets and editable by users."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from pivot_testbed.export.condition import PoseFit
from pivot_testbed.scene.conditions import PoseCondition
from pivot_testbed.scene.enums import IntrinsicsSource, UnregisteredPolicy
from pivot_testbed.scene.io import format_validation_error

PRESET_FAMILIES = ("BM1", "BM2", "BM3")
DEFAULT_MIN_PAIRED_FRAMES = 30


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ConditionSpec(_Model):
    poses: str
    """Pose condition, translation letter first: OO, OM, MO, MM, TT, ..."""
    intrinsics: IntrinsicsSource = IntrinsicsSource.OPTIMIZED
    eval_poses: str | None = None
    """Pose condition of the evaluation cameras when it differs from training's (default: the same)."""
    eval_at_reference: bool = False
    """BM2's decoupled view: score at the reference evaluation cameras (TT poses with the true intrinsics on a
    synthetic scene, OO with the optimized ones on a real one), their poses brought into the training poses' frame
    by the similarity fitted on the training cameras alone (label `<poses>-evalref-<intrinsics>`). The paper's
    number is the condition at its own poses (the default). The benchmark refines no evaluation pose; a method
    that can refine poses photometrically does so under its own option, which its settings record (and so the
    run's manifest and fingerprint), e.g. nerfacto's `camera_optimizer` (training cameras only)."""
    pose_fit: PoseFit = PoseFit.MATCHED
    """Optimized poses with intrinsics other than the optimized ones: `matched` (refit with those intrinsics held
    fixed, the default) or `reused` (the scene's optimized poses, as PIVOT v1 does; label `<poses>-reused-...`)."""

    @field_validator("poses", "eval_poses")
    @classmethod
    def _condition(cls, value: str | None) -> str | None:
        return None if value is None else PoseCondition.parse(value).code

    @model_validator(mode="after")
    def _one_evaluation(self) -> ConditionSpec:
        if self.eval_at_reference and self.eval_poses is not None:
            raise ValueError("give eval_poses or eval_at_reference = true, not both")
        if self.eval_at_reference and self.intrinsics is not IntrinsicsSource.OPTIMIZED:
            raise ValueError(
                f"eval_at_reference is BM2's view of a pose condition: it needs intrinsics = optimized, got "
                f"{self.intrinsics.value!r}"
            )
        return self

    @property
    def fits_poses_to_intrinsics(self) -> bool:
        """Whether `pose_fit` matters: optimized poses go with intrinsics other than the optimized ones."""
        return self.intrinsics is not IntrinsicsSource.OPTIMIZED and "O" in self.poses + (self.eval_poses or "")

    @property
    def reuses_poses(self) -> bool:
        """Whether optimized poses are paired with intrinsics they were not fitted with (`pose_fit = "reused"`)."""
        return self.pose_fit is PoseFit.REUSED and self.fits_poses_to_intrinsics

    @property
    def label(self) -> str:
        suffix = f"-eval{self.eval_poses}" if self.eval_poses else "-evalref" if self.eval_at_reference else ""
        reused = "-reused" if self.reuses_poses else ""
        return f"{self.poses}{suffix}{reused}-{self.intrinsics.value}"


class BenchmarkSpec(_Model):
    description: str = ""
    train: list[str] = Field(min_length=1)
    """Training trajectories (names or wildcards)."""
    eval: list[str] = Field(default_factory=list)
    """Unseen evaluation trajectories (names or wildcards; training trajectories are never unseen)."""
    holdout: float | None = Field(default=0.1, gt=0.0, lt=1.0)
    """Share of each training trajectory's usable frames held out as seen evaluation frames..."""
    every: int | None = Field(default=None, ge=2)
    """...or every n-th frame instead."""
    max_frames: int | None = Field(default=None, ge=1)
    """Frames per trajectory, evenly spaced (None: all)."""
    max_unseen_frames: int | None = Field(default=None, ge=1)
    """Frames per unseen trajectory, evenly spaced: an evaluation budget (None: all)."""
    unregistered: UnregisteredPolicy = UnregisteredPolicy.DROP
    conditions: list[ConditionSpec] = Field(min_length=1)
    min_paired_frames: int = Field(default=DEFAULT_MIN_PAIRED_FRAMES, ge=2)
    """Fewest evaluation frames a row of the report rests on before it is marked "under-powered" (the runs happen
    either way): in BM2 / BM3 the frames a condition and its reference both scored; in BM1 each group, the seen
    frames and the unseen frames (its interval resamples trajectories, so it also needs two of each)."""


class Spec(_Model):
    schema_version: int = 1
    name: str
    absent_trajectories: Literal["error", "drop"] = "error"
    """What a trajectory named outright (no wildcard) that a scene lacks does: `error` (the default: a
    mistyped name is not quietly a smaller benchmark) or `drop` (the shipped preset, PIVOT v1's list adapted
    to each scene, every drop said). A wildcard matching nothing is only said either way."""
    methods: list[str] = Field(default_factory=lambda: ["builtin"], min_length=1)
    seeds: list[int] = Field(default_factory=lambda: [0], min_length=1)
    benchmarks: dict[str, BenchmarkSpec] = Field(min_length=1)
    method_options: dict[str, dict[str, Any]] = Field(default_factory=dict)
    """Options per method name, given to its factory: `[method_options.nerfacto] max_num_iterations = 500`."""

    def identity(self) -> dict[str, Any]:
        """What decides a run folder's results: everything but `absent_trajectories`, which only decides whether
        a scene lacking a named trajectory is an error (the runs both policies allow are the same)."""
        return self.model_dump(mode="json", exclude={"absent_trajectories"})

    def only(self, families: list[str]) -> Spec:
        missing = [f for f in families if f not in self.benchmarks]
        if missing:
            raise ValueError(
                f"spec {self.name!r} has no benchmark {', '.join(missing)} (it has {list(self.benchmarks)})"
            )
        return self.model_copy(update={"benchmarks": {f: self.benchmarks[f] for f in families}})

    def with_unseen_budget(self, frames: int) -> Spec:
        """This spec with at most `frames` evaluated per unseen trajectory in every benchmark."""
        benchmarks = {k: b.model_copy(update={"max_unseen_frames": frames}) for k, b in self.benchmarks.items()}
        return self.model_copy(update={"benchmarks": benchmarks})

    def with_holdout(self, share: float) -> Spec:
        """This spec with `share` of each training trajectory's frames held out as seen frames in every benchmark
        (replacing `holdout` / `every`): how the demo reaches `min_paired_frames` on its short trajectories."""
        if not 0.0 < share < 1.0:
            raise ValueError(f"holdout: expected a share of frames between 0 and 1 (exclusive), got {share}")
        update = {"holdout": share, "every": None}
        benchmarks = {k: b.model_copy(update=update) for k, b in self.benchmarks.items()}
        return self.model_copy(update={"benchmarks": benchmarks})

    def with_method_options(self, overrides: dict[str, dict[str, Any]]) -> Spec:
        """This spec with `overrides` merged into its method options (nested tables merged key by key)."""
        merged = {name: dict(options) for name, options in self.method_options.items()}
        for name, options in overrides.items():
            merged[name] = _merge(merged.get(name, {}), options)
        return self.model_copy(update={"method_options": merged})


def _merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in update.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def parse_method_option(text: str) -> dict[str, dict[str, Any]]:
    """`METHOD.KEY[.SUBKEY]=VALUE` (the VALUE a TOML value, else taken as a string) as a method-options table.

    `nerfacto.max_num_iterations=500` -> {"nerfacto": {"max_num_iterations": 500}};
    `builtin.dense.max_width_px=160` -> {"builtin": {"dense": {"max_width_px": 160}}}.
    """
    path, sep, raw = text.partition("=")
    keys = path.strip().split(".")
    if not sep or len(keys) < 2 or not all(k.strip() for k in keys):
        raise ValueError(f"method option {text!r}: expected METHOD.KEY=VALUE, e.g. nerfacto.max_num_iterations=500")
    try:
        value: Any = tomllib.loads(f"value = {raw.strip()}")["value"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    for key in reversed(keys[1:]):
        value = {key.strip(): value}
    return {keys[0].strip(): value}


def parse_spec(text: str, where: str) -> Spec:
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{where}: not valid TOML: {error}") from None
    try:
        return Spec.model_validate(document)
    except ValidationError as error:
        raise ValueError(f"{where}: " + "; ".join(format_validation_error(error, document))) from None


def preset_spec() -> Spec:
    text = resources.files("pivot_testbed.bench").joinpath("presets/pivot.toml").read_text(encoding="utf-8")
    return parse_spec(text, "preset pivot.toml")


def load_spec(name_or_path: str) -> Spec:
    """`BM1`, `BM2`, `BM3`, `all` (the shipped preset), or the path of a TOML spec."""
    if name_or_path == "all":
        return preset_spec()
    if name_or_path in PRESET_FAMILIES:
        return preset_spec().only([name_or_path])
    path = Path(name_or_path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such spec file (or use BM1, BM2, BM3, all)")
    return parse_spec(path.read_text(encoding="utf-8"), str(path))
