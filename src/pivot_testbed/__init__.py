"""PIVOT testbed: multi-trajectory scenes with measured and optimized poses and intrinsics."""

from functools import cache

# Pillow must load its zlib before pycolmap does: in the other order Pillow's PNG encoder crashes the
# process (free(): invalid pointer in ImagingZipEncode; pycolmap 4.2's wheel brings its own zlib).
# Importing the package first is enough; tests/test_import_order.py pins it.
import PIL.Image  # noqa: F401  (import for its side effect)

__all__ = ["__version__"]


@cache
def _installed_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pivot-testbed")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
        return "0.0.0+unknown"


def __getattr__(name: str) -> str:
    """`__version__`, read from the installed metadata when first asked for: importlib.metadata costs every
    command about 0.1 s at start-up, and only a few need the version."""
    if name == "__version__":
        return _installed_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
