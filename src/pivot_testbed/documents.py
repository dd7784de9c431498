"""JSON documents as pydantic models: one reader, one writer and one error format for every file the project writes.

Each document's model lives in the package that writes it (`docs/documents.md` lists them); this module is
what they share. A reader validates the whole file with the model and reports every problem as
`<file>: <n> problems:` followed by one `<JSON path>: <message>` line each, the way `scene.json` is read; a
writer dumps the model (refusing NaN and infinity with the JSON path) and writes it atomically.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from pivot_testbed import jsonio
from pivot_testbed.fsutil import atomic_write_text

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"

DocumentModel = TypeVar("DocumentModel", bound=BaseModel)
Namer = Callable[[Any, tuple[int | str, ...]], str]
"""`(decoded document, location) -> " (trajectory 'x')"`: what a reader adds after a JSON path to name the item."""


class DocumentError(ValueError):
    """A document that cannot be used; `problems` lists each one as `<JSON path>: <message>`."""

    def __init__(self, path: Path, problems: list[str]) -> None:
        self.path = path
        self.problems = problems
        listing = "\n".join(f"  {p}" for p in problems)
        noun = "problem" if len(problems) == 1 else "problems"
        super().__init__(f"{path}: {len(problems)} {noun}:\n{listing}")


def json_path(loc: tuple[int | str, ...]) -> str:
    """`$.cameras[3].intrinsics` for pydantic's location `("cameras", 3, "intrinsics")`."""
    out = "$"
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else f".{part}"
    return out


def validation_problems(error: ValidationError, document: Any = None, named: Namer | None = None) -> list[str]:
    """One line per pydantic error: the JSON path (with what `named` says of it), the message and the value."""
    lines = []
    for item in error.errors(include_url=False):
        message = item["msg"].removeprefix("Value error, ")
        loc = tuple(item["loc"])
        where = json_path(loc) + ("" if named is None else named(document, loc))
        value = item.get("input")
        shown = "" if isinstance(value, dict | list) or value is None else f" (got {value!r})"
        lines.append(f"{where}: {message}{shown}" if where != "$" else message + shown)
    return lines


def decode_document(path: Path, error_type: type[DocumentError] = DocumentError) -> Any:
    """The decoded JSON of `path`; an `error_type` naming the file when it is missing or no JSON document."""
    try:
        return jsonio.read_json(path, str(path))
    except FileNotFoundError:
        raise error_type(path, ["file not found"]) from None
    except jsonio.JsonFileError as error:
        raise error_type(path, [str(error).removeprefix(f"{path}: ")]) from None


def parse_document(
    document: Any,
    path: Path,
    model: type[DocumentModel],
    named: Namer | None = None,
    error_type: type[DocumentError] = DocumentError,
) -> DocumentModel:
    """Validate a decoded document with `model`; every problem is reported with `path` and its JSON path."""
    if not isinstance(document, dict):
        raise error_type(path, ["$: expected a JSON object"])
    try:
        return model.model_validate(document)
    except ValidationError as error:
        raise error_type(path, validation_problems(error, document, named)) from None


def read_document(
    path: str | Path,
    model: type[DocumentModel],
    named: Namer | None = None,
    error_type: type[DocumentError] = DocumentError,
) -> DocumentModel:
    """Read and validate the document at `path` with `model` (a missing file is a `DocumentError` too)."""
    file = Path(path)
    return parse_document(decode_document(file, error_type), file, model, named, error_type)


def dump_document(document: BaseModel, what: str, indent: int | None = None) -> str:
    """The document as JSON text (keys in field order, a final newline); NaN or infinity is refused by JSON path.

    (The numbers are checked before pydantic's JSON mode, which would turn a NaN into `null`.)
    """
    where = jsonio.non_finite_path(document.model_dump())
    if where is not None:
        raise ValueError(f"{what}: not written: {where} is not a finite number (JSON has no NaN or infinity)")
    return jsonio.dumps(document.model_dump(mode="json"), what, indent=indent) + "\n"


def write_document(path: str | Path, document: BaseModel, indent: int | None = None) -> Path:
    """Write `document` to `path` atomically (see `dump_document`); returns the path."""
    file = Path(path)
    atomic_write_text(file, dump_document(document, str(file), indent))
    return file


def document_json_schema(model: type[BaseModel]) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of what `model` reads, as published in `schemas/`."""
    schema = model.model_json_schema(mode="validation")
    schema["$schema"] = JSON_SCHEMA_DIALECT
    return schema
