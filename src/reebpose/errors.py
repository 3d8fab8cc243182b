"""One small error hierarchy; the CLI turns any of these into a message and exit code 1."""

from __future__ import annotations


class ReebposeError(Exception):
    """Base of every error reebpose raises on purpose (bad input, failed frame, ...)."""


class FormatError(ReebposeError):
    """A file is missing, unreadable, or does not follow ``formats.md``.

    The message names the file, what was expected and what came.
    """


class InputError(ReebposeError):
    """The input is well formed but cannot be used (an empty grid, no person found, ...)."""


class EstimationError(ReebposeError):
    """A frame could be read but no pose could be fitted to it."""


class MissingDependencyError(ReebposeError):
    """An optional package is needed for this feature; the message says how to install it."""


def require(module: str, extra: str):
    """Import an optional heavy package, or raise with the install hint."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependencyError(
            f"this feature needs the '{module}' package: pip install 'reebpose[{extra}]'"
        ) from exc
