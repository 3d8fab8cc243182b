"""Subcommands of the CLI, and the one helper that turns config dataclasses into flags."""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import re
from typing import Any, TypeVar

P = TypeVar("P")

_COMMENT = re.compile(r"^\s*(\w+)\s*:[^=]*=.*?#\s*(.*)$")


def _field_help(cls: type) -> dict[str, str]:
    """The ``# why`` comment beside each field in ``config.py`` becomes its flag's help."""
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):  # pragma: no cover - frozen apps without sources
        return {}
    return {m.group(1): m.group(2) for m in map(_COMMENT.match, source.splitlines()) if m}


def add_params(parser: argparse.ArgumentParser, cls: type, prefix: str = "", skip: tuple[str, ...] = ()) -> None:
    """Add one ``--flag`` per field of the params dataclass ``cls``, its default taken from ``cls``."""
    helps = _field_help(cls)
    group = parser.add_argument_group(f"{cls.__name__} (defaults from reebpose.config)")
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        default = f.default
        flag = "--" + (prefix + f.name).replace("_", "-")
        dest = "_param_" + cls.__name__ + "_" + f.name
        # argparse %-formats help strings: a literal % in a config comment must not break --help
        text = f"{helps.get(f.name, '')} (default: {default})".strip().replace("%", "%%")
        if isinstance(default, bool):
            group.add_argument(flag, dest=dest, action=argparse.BooleanOptionalAction, default=None, help=text)
        elif isinstance(default, tuple):  # numbers separated by commas, as many as the default has
            group.add_argument(flag, dest=dest, type=_numbers(len(default)), default=None, metavar=f.name.upper(), help=text)
        else:
            kind = type(default) if default is not None else str
            group.add_argument(flag, dest=dest, type=kind, default=None, metavar=f.name.upper(), help=text)


def _numbers(count: int):
    """An argparse type: ``count`` comma-separated numbers -> a tuple of floats."""
    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(x) for x in text.split(","))
        except ValueError:
            values = ()
        if len(values) != count:
            raise argparse.ArgumentTypeError(f"expected {count} numbers separated by commas, got {text!r}")
        return values
    return parse


def params_from(args: argparse.Namespace, cls: type[P], **overrides: Any) -> P:
    """The params object: the dataclass defaults, replaced by any flag the user gave."""
    given = {}
    for f in dataclasses.fields(cls):
        value = getattr(args, "_param_" + cls.__name__ + "_" + f.name, None)
        if value is not None:
            given[f.name] = value
    given.update(overrides)
    return cls(**given)
