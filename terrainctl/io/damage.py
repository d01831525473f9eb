"""Damaged input: reported (a warning per file) or, with ``--strict``, refused (exit 3).

Readers call :func:`damaged`; the CLI decides how it reaches the user: ``cli.common`` turns
the :class:`DamagedInputWarning` into one ``terrainctl: warning:`` line on stderr and sets
strict mode for the command's duration from its ``--strict`` option.
"""

from __future__ import annotations

import contextlib
import contextvars
import warnings
from typing import Iterator

from ..errors import InputError

# Per command run (a ContextVar: batch workers and Dask threads run commands side by side).
_STRICT: contextvars.ContextVar[bool] = contextvars.ContextVar("terrainctl_strict", default=False)


class DamagedInputWarning(UserWarning):
    """Input that was read, but only after dropping or guessing over damaged parts."""


@contextlib.contextmanager
def strict_reading(strict: bool) -> Iterator[None]:
    token = _STRICT.set(bool(strict))
    try:
        yield
    finally:
        _STRICT.reset(token)


def is_strict() -> bool:
    return _STRICT.get()


def damaged(message: str) -> str:
    """Refuse (strict) or warn about damaged input; returns ``message`` for the log's warnings."""
    if _STRICT.get():
        raise InputError(f"{message} (refused with --strict)")
    warnings.warn(message, DamagedInputWarning, stacklevel=2)
    return message
