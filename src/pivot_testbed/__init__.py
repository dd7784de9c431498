"""PIVOT testbed: multi-trajectory scenes with measured and optimized poses and intrinsics."""

from importlib.metadata import PackageNotFoundError, version

# Pillow must load its zlib before pycolmap does: in the other order Pillow's PNG encoder crashes the
# process (free(): invalid pointer in ImagingZipEncode; pycolmap 4.2's wheel brings its own zlib).
# Importing the package first is enough; tests/test_import_order.py pins it.
import PIL.Image  # noqa: F401  (import for its side effect)

try:
    __version__ = version("pivot-testbed")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
