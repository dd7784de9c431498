"""PIVOT testbed: multi-trajectory scenes with measured and optimized poses and intrinsics."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("pivot-testbed")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
