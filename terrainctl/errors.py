"""Error classes shared by the whole package; the CLI maps them to exit codes.

Exit code table (documented in docs/cli.md):
  0 ok, 1 internal error, 2 usage (including an output that cannot or must not be written),
  3 unreadable or invalid input, 4 required channel missing, 5 not enough data,
  128 + N killed by signal N (130 SIGINT, 143 SIGTERM, 129 SIGHUP).
"""

from __future__ import annotations

import contextlib
from typing import Any, Iterator

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_USAGE = 2
EXIT_INPUT = 3
EXIT_CHANNEL = 4
EXIT_NOT_ENOUGH_DATA = 5


class TerrainctlError(Exception):
    """Base class: a problem the user can act on, reported as one line."""

    exit_code = EXIT_INTERNAL


class UsageError(TerrainctlError):
    """Bad options or option combinations."""

    exit_code = EXIT_USAGE


class OutputError(UsageError):
    """An output that must not be written (a folder or an input at the target) or cannot be
    (read-only folder, disk full, a file where a folder should be, a name too long)."""


class Interrupted(BaseException):
    """A termination signal (SIGINT/SIGTERM/SIGHUP) turned into an exception, so ``finally``
    blocks (temporaries, worker processes) run; not an Exception, so no ``except Exception``
    swallows it."""

    def __init__(self, signum: int) -> None:
        import signal
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.exit_code = 128 + signum


@contextlib.contextmanager
def interrupts_redelivered() -> Iterator[None]:
    """Inside, an Interrupted that the interpreter could not raise (the signal handler ran in
    a callback the interpreter calls for itself, such as an import lock's weakref callback or a
    finalizer, where an exception is printed as "Exception ignored" and dropped) is not lost:
    the same signal is sent again from a helper thread, and the main thread takes it at its
    next ordinary step."""
    import os
    import sys
    import threading
    default_hook = sys.unraisablehook

    def _hook(info: Any) -> None:
        exc = info.exc_value
        if isinstance(exc, Interrupted):
            threading.Timer(0.01, os.kill, (os.getpid(), exc.signum)).start()
        else:
            default_hook(info)
    sys.unraisablehook = _hook
    try:
        yield
    finally:
        sys.unraisablehook = default_hook


class InputError(TerrainctlError):
    """A file that does not exist, cannot be read, or holds invalid content."""

    exit_code = EXIT_INPUT


class ProfileError(InputError):
    """A profile file that does not parse or maps to unknown channels/units."""


class ModelFileError(InputError):
    """A model/calibration file with a wrong schema, version or checksum."""


class ChannelMissingError(TerrainctlError):
    """A channel a computation needs is not in the log."""

    exit_code = EXIT_CHANNEL


class NotEnoughDataError(TerrainctlError):
    """The log holds too little of what the analysis needs (e.g. no turning)."""

    exit_code = EXIT_NOT_ENOUGH_DATA
