"""`MethodSpec`: everything the benchmark needs to know about a method before building it, in one record.

The planner (which methods a scene can run), the runner (which export a method reads) and the Ray executor
(which runs need a GPU) read the spec; the method itself is imported only when a run builds it, from the
spec's `factory` import string. So the spec module imports nothing of the methods, of torch or of the export
package: its export format and mixed-model policy are the string values of `ExportFormat` and `MixedModels`
(the runner turns them into those enums; a test keeps the value sets equal).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Any, Literal, get_args

from pivot_testbed.entry_points import PluginError, check_import_string, import_object

if TYPE_CHECKING:
    from pivot_testbed.bench.methods.protocol import Method

ExportFormatName = Literal["colmap", "nerfstudio"]
"""The values of `export.condition.ExportFormat`."""
MixedModelsPolicy = Literal["error", "per-frame", "undistort"]
"""The values of `export.condition.MixedModels`."""


class Gpus(StrEnum):
    """When a run of the method needs a GPU (what its Ray task asks for)."""

    NEVER = "never"
    ALWAYS = "always"
    WHEN_ASKED = "when-asked"
    """Only when the run's options say `device = "cuda..."` (CPU by default, so CPU-only clusters run it)."""


class Environment(StrEnum):
    """Which Python environment the method trains in."""

    CORE = "core"
    """This package's own environment."""
    NERFSTUDIO = "nerfstudio"
    """The separate nerfstudio environment (`nerfstudio_env()`), driven through subprocesses."""


class MethodSpecError(PluginError):
    """A spec with a bad field."""


@dataclass(frozen=True)
class MethodSpec:
    """A method's name and capabilities, and where its factory is (see the module docstring)."""

    name: str
    factory: str
    """`package.module:attribute` (the attribute may be dotted, `module:Class.from_options`): a callable taking
    the run's method options as keyword arguments (and `benchmark=` when `takes_benchmark`), returning a `Method`."""
    export_format: ExportFormatName
    mixed_models: MixedModelsPolicy = "error"
    """How a nerfstudio export holds mixed perspective / fisheye cameras for this method's reader."""
    needs_ground_truth: bool = False
    """Runs on synthetic scenes only (the oracle): the plan drops it on the others and says so."""
    takes_benchmark: bool = False
    """The factory also gets the run's benchmark family (`benchmark="BM1"`), for defaults that differ per family."""
    gpus: Gpus = Gpus.NEVER
    environment: Environment = Environment.CORE
    downscale_setting: str | None = None
    """The key of `method.settings()` whose integer n > 1 asks the export for `images_<n>/` (None: no downscale)."""

    def __post_init__(self) -> None:
        if not self.name or self.name != self.name.strip() or any(c in self.name for c in "/\\"):
            raise MethodSpecError(f"method name must be a non-empty word without slashes, got {self.name!r}")
        check_import_string(self.factory, f"method {self.name!r}: factory")
        for field_name, value, allowed in (
            ("export_format", self.export_format, get_args(ExportFormatName)),
            ("mixed_models", self.mixed_models, get_args(MixedModelsPolicy)),
        ):
            if value not in allowed:
                raise MethodSpecError(f"method {self.name!r}: {field_name} must be one of {allowed}, got {value!r}")
        for field_name, kind in (("gpus", Gpus), ("environment", Environment)):
            try:
                object.__setattr__(self, field_name, kind(getattr(self, field_name)))
            except ValueError:
                known = [k.value for k in kind]
                raise MethodSpecError(
                    f"method {self.name!r}: {field_name} must be one of {known}, got {getattr(self, field_name)!r}"
                ) from None

    def load_factory(self) -> Callable[..., Method]:
        """Import the factory; PluginError naming the method and the import string when that fails."""
        target = import_object(self.factory, f"method {self.name!r}: factory")
        if not callable(target):
            raise MethodSpecError(f"method {self.name!r}: its factory {self.factory!r} is not callable")
        factory: Callable[..., Method] = target
        return factory

    def wants_gpu(self, options: Mapping[str, Any]) -> bool:
        """Whether a run with these method options needs a GPU."""
        if self.gpus is Gpus.WHEN_ASKED:
            return str(options.get("device", "cpu")).startswith("cuda")
        return self.gpus is Gpus.ALWAYS

    def downscales(self, settings: Mapping[str, Any]) -> tuple[int, ...]:
        """The `images_<n>/` folders the export needs for a method with these `settings()`."""
        if self.downscale_setting is None:
            return ()
        factor = settings.get(self.downscale_setting)
        if isinstance(factor, bool) or not isinstance(factor, int) or factor < 1:
            raise MethodSpecError(
                f"method {self.name!r}: setting {self.downscale_setting!r} must be a positive integer, got {factor!r}"
            )
        return (factor,) if factor > 1 else ()
