"""Read a pivot export's `eval_cameras.json`, validated against the JSON Schema pivot publishes for it.

The plugin runs in nerfstudio's environment, which has no `pivot_testbed`, so it carries a copy of
`schemas/eval-cameras.schema.json` (`eval-cameras.schema.json` beside this module; a test in the main
environment keeps the copy equal to the published file). Every problem is reported as pivot reports it:
`<file>: <n> problems:` and one `<JSON path>: <message>` line each.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator

SCHEMA_FILE = Path(__file__).with_name("eval-cameras.schema.json")
EVAL_CAMERAS = "eval_cameras.json"


class EvalCamerasError(ValueError):
    """`eval_cameras.json` is missing, not JSON or not as its schema says; the message names file and JSON path."""

    def __init__(self, path: Path, problems: list[str]) -> None:
        self.path = path
        self.problems = problems
        listing = "\n".join(f"  {p}" for p in problems)
        noun = "problem" if len(problems) == 1 else "problems"
        super().__init__(f"{path}: {len(problems)} {noun}:\n{listing}")


def _json_path(parts: Iterable[str | int]) -> str:
    out = "$"
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else f".{part}"
    return out


def _validator() -> Draft202012Validator:
    return Draft202012Validator(json.loads(SCHEMA_FILE.read_text(encoding="utf-8")))


def read_eval_cameras_document(export: Path) -> dict[str, Any]:
    """The decoded `eval_cameras.json` of `export`, once it has passed the schema."""
    path = export / EVAL_CAMERAS
    if not path.is_file():
        raise EvalCamerasError(path, [f"not found (is {export} a pivot export?)"])
    try:
        document = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as error:
        raise EvalCamerasError(path, [f"not UTF-8 text (byte {error.start}: {error.reason})"]) from None
    except json.JSONDecodeError as error:
        raise EvalCamerasError(
            path, [f"not valid JSON: {error.msg} at line {error.lineno} column {error.colno}"]
        ) from None
    except RecursionError:
        raise EvalCamerasError(path, ["JSON nested too deeply to read"]) from None
    errors = sorted(_validator().iter_errors(document), key=lambda e: [str(p) for p in e.absolute_path])
    if errors:
        raise EvalCamerasError(path, [f"{_json_path(e.absolute_path)}: {e.message}" for e in errors])
    return document
