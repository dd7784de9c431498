"""Export a processed scene under one experimental condition for a reconstruction method.

`export_scene(scene, out, ExportOptions(...))` writes nerfstudio's `transforms.json` or a binary COLMAP
model, the images, `eval_cameras.json` (the cameras every method is scored on) and `manifest.json`, with
poses already normalized by one `Normalization` shared by every condition of a benchmark.
"""

from pivot_testbed.export.api import ExportResult, export_scene
from pivot_testbed.export.condition import ExportCondition, ExportFormat, ExportOptions, Holdout, MixedModels, Roles
from pivot_testbed.export.nerfstudio import NERFSTUDIO_FLAGS
from pivot_testbed.export.normalization import (
    Normalization,
    compute_normalization,
    default_reference_condition,
    load_normalization,
)
from pivot_testbed.export.split import FrameSplit, SplitPlan, plan_split, resolve_roles

__all__ = [
    "NERFSTUDIO_FLAGS",
    "ExportCondition",
    "ExportFormat",
    "ExportOptions",
    "ExportResult",
    "FrameSplit",
    "Holdout",
    "MixedModels",
    "Normalization",
    "Roles",
    "SplitPlan",
    "compute_normalization",
    "default_reference_condition",
    "export_scene",
    "load_normalization",
    "plan_split",
    "resolve_roles",
]
