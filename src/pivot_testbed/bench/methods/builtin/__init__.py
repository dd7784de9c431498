"""The built-in reconstruction method (`BuiltinMethod`): fixed-pose COLMAP triangulation (`sparse`), plane-sweep
stereo (`dense`), a background map by direction (`environment`), kept as a point cloud (`cloud`) and rendered as
splatted discs (`splat`, `splat_kernel`), reading the export's COLMAP model and images (`training_views`).
How and why: docs/builtin-method.md.
"""

from pivot_testbed.bench.methods.builtin.method import BuiltinMethod, BuiltinSettings

__all__ = ["BuiltinMethod", "BuiltinSettings"]
