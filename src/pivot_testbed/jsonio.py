"""JSON documents in and out: every reader names the file, every writer refuses NaN and infinity.

Python's `json` writes NaN and infinity as the bare words `NaN` and `Infinity`, which are not JSON (most
readers, `jq` and JavaScript's `JSON.parse` among them, refuse the document). Every document this package
writes goes through `dumps`, which refuses them with the JSON path of the first one. `read_json` turns each
way a file can fail to be a JSON document (not UTF-8, not JSON, nested too deep for the decoder, unreadable)
into one ValueError naming the file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any


class JsonFileError(ValueError):
    """A file that is not a readable JSON document; the message names the file and what is wrong."""


def non_finite_path(document: Any, where: str = "$") -> str | None:
    """The JSON path of the first NaN or infinite number in `document`, or None if it has none."""
    stack: list[tuple[str, Any]] = [(where, document)]
    while stack:
        here, value = stack.pop()
        if isinstance(value, float) and not math.isfinite(value):
            return f"{here} ({value})"
        if isinstance(value, dict):
            stack.extend((f"{here}.{key}", item) for key, item in reversed(list(value.items())))
        elif isinstance(value, list | tuple):
            stack.extend((f"{here}[{i}]", item) for i, item in reversed(list(enumerate(value))))
    return None


def dumps(document: Any, what: str, **options: Any) -> str:
    """`json.dumps(document, allow_nan=False, **options)`; a ValueError naming `what` and the JSON path of a NaN."""
    try:
        return json.dumps(document, allow_nan=False, **options)
    except ValueError as error:
        where = non_finite_path(document)
        if where is None:
            raise
        raise ValueError(
            f"{what}: not written: {where} is not a finite number (JSON has no NaN or infinity)"
        ) from error


def loads(text: str | bytes, what: str) -> Any:
    """Decode JSON text; a JsonFileError naming `what` (the file) for text that is not a JSON document."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise JsonFileError(
            f"{what}: not valid JSON: {error.msg} at line {error.lineno} column {error.colno}"
        ) from None
    except UnicodeDecodeError as error:
        raise JsonFileError(f"{what}: not UTF-8 text (byte {error.start}: {error.reason})") from None
    except RecursionError:
        raise JsonFileError(f"{what}: JSON nested too deeply to read") from None


def read_json(path: str | Path, what: str | None = None) -> Any:
    """Read and decode the JSON file at `path`; errors name the file (`what`, default the path).

    A missing file raises FileNotFoundError, any other failure a JsonFileError (a ValueError) or OSError
    naming the file.
    """
    label = what or str(path)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise FileNotFoundError(f"{label}: file not found") from None
    except IsADirectoryError:
        raise JsonFileError(f"{label}: is a folder, expected a JSON file") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise JsonFileError(f"{label}: not UTF-8 text (byte {error.start}: {error.reason})") from None
    return loads(text, label)
