"""What every reader and writer shares: file-naming errors, JSON in and out, format headers.

A reader wraps its work in ``reading(path, "what it expected")``: any failure inside
becomes a ``ReebposeError`` whose message starts with the file's path, so bytes of any
kind give either a result or a clear error, never a raw numpy / zipfile / PIL traceback.
"""

from __future__ import annotations

import json
import math
import os
import textwrap
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError, ReebposeError
from .atomic import atomic_write_text

FORMAT_VERSION = 1


@contextmanager
def reading(path: str | os.PathLike, expected: str) -> Iterator[None]:
    """Turn any failure while reading ``path`` into an error naming the file.

    A ``ReebposeError`` from the core validators keeps its class and gains the path;
    anything else (a corrupt zip, a truncated PNG, ...) becomes a ``FormatError``
    saying what ``expected`` the file should have been.
    """
    try:
        yield
    except ReebposeError as exc:
        if str(exc).startswith(str(path)):
            raise
        raise type(exc)(f"{path}: {exc}") from exc
    except FileNotFoundError as exc:
        raise FormatError(f"{path}: file not found (expected {expected})") from exc
    except IsADirectoryError as exc:
        raise FormatError(f"{path}: is a directory (expected {expected})") from exc
    except Exception as exc:  # corrupt input can raise anything from the parsing libraries
        raise FormatError(f"{path}: not a valid {expected}: {type(exc).__name__}: {exc}"[:1000]) from exc


def read_json(path: str | os.PathLike, expected: str) -> Any:
    """Parse a UTF-8 JSON file; errors name the file, and the line and column of bad JSON."""
    path = Path(path)
    with reading(path, expected):
        text = path.read_bytes().decode("utf-8")
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise FormatError(f"{path}: malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from exc
        except RecursionError as exc:
            raise FormatError(f"{path}: malformed JSON: nested too deeply") from exc


def check_header(path: Path, data: Any, expected_format: str) -> dict:
    """Check ``data`` is an object with ``"format": expected_format`` and a known ``"version"``."""
    if not isinstance(data, dict):
        raise FormatError(f"{path}: expected a JSON object with \"format\": \"{expected_format}\", got {_kind(data)}")
    found = data.get("format")
    if found != expected_format:
        raise FormatError(f"{path}: expected \"format\": \"{expected_format}\", found {_found(data, 'format')}")
    version = data.get("version")
    if isinstance(version, bool) or version != FORMAT_VERSION:
        raise FormatError(f"{path}: unknown format version: expected \"version\": {FORMAT_VERSION}, found {_found(data, 'version')}")
    return data


def _found(data: dict, key: str) -> str:
    return json.dumps(data[key])[:80] if key in data else "none"


def _kind(value: Any) -> str:
    names = {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}
    return names.get(type(value), "a number")


def require_field(data: Mapping, key: str, where: str = "") -> Any:
    """``data[key]``, or a FormatError naming the place and the missing field (use inside ``reading``)."""
    if key not in data:
        raise FormatError(f"{where + ' ' if where else ''}missing required field \"{key}\"")
    return data[key]


def require_list(value: Any, what: str) -> list:
    """``value`` if it is a JSON list, else a FormatError saying what it was."""
    if not isinstance(value, list):
        raise FormatError(f"{what} must be a list, got {_kind(value)}")
    return value


def name_order(data: Mapping, names_key: str, wanted: tuple[str, ...]) -> list[int]:
    """Where each of ``wanted`` stands in the list ``data[names_key]`` (files may order names freely)."""
    names = require_list(require_field(data, names_key), f'"{names_key}"')
    missing = [n for n in wanted if n not in names]
    if missing:
        raise FormatError(f"\"{names_key}\" lacks {missing}; expected all of {list(wanted)}")
    return [names.index(n) for n in wanted]


def positive_number(value: Any, what: str) -> float:
    """``value`` as a float if it is a finite number > 0 (not a bool), else a FormatError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise FormatError(f"{what} must be a positive number, got {value!r:.60}")
    return float(value)


def to_jsonable(value: Any) -> Any:
    """Plain JSON values from numpy arrays/scalars, tuples, paths; non-finite floats become null.

    JSON has no NaN; writing ``null`` keeps the files readable by strict parsers (browsers).
    """
    if value is None or isinstance(value, (str, bool, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "biu" or (value.dtype.kind == "f" and np.isfinite(value).all()):
            return value.tolist()  # the common case, without a Python loop
        return to_jsonable(value.tolist())
    if isinstance(value, (dict, Mapping)):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    return str(value)


def dumps(value: Any, depth: int = 2) -> str:
    """JSON with the outer ``depth`` levels one item a line (lists of plain values stay on one line)."""
    flat = isinstance(value, list) and not any(isinstance(v, (dict, list)) for v in value)
    if depth <= 0 or flat or not isinstance(value, (dict, list)) or not value:
        return json.dumps(value, separators=(", ", ": "), allow_nan=False)
    if isinstance(value, dict):
        items, brackets = [f"{json.dumps(k)}: {dumps(v, depth - 1)}" for k, v in value.items()], "{}"
    else:
        items, brackets = [dumps(v, depth - 1) for v in value], "[]"
    return brackets[0] + "\n" + textwrap.indent(",\n".join(items), "  ") + "\n" + brackets[1]


def write_json(path: str | os.PathLike, value: Any, depth: int = 2) -> Path:
    """Write ``value`` (after ``to_jsonable``) as a JSON file, atomically."""
    return atomic_write_text(path, dumps(to_jsonable(value), depth) + "\n")
