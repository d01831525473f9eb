"""A stop signal whose handler ran inside an interpreter callback (an import lock's weakref
callback, a finalizer) is dropped by Python with an "Exception ignored" traceback; inside
``interrupts_redelivered`` it is sent again and raised at the next ordinary step."""

from __future__ import annotations

import signal
import time

import pytest

from terrainctl.errors import Interrupted, interrupts_redelivered


class _RaisesInFinalizer:
    def __del__(self) -> None:
        raise Interrupted(signal.SIGUSR1)


def _handler(signum: int, _frame: object) -> None:
    raise Interrupted(signum)


def _wait(seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        time.sleep(0.01)


def test_an_interrupt_lost_in_a_finalizer_is_sent_again(capsys):
    old = signal.signal(signal.SIGUSR1, _handler)
    try:
        with pytest.raises(Interrupted) as info, interrupts_redelivered():
            _RaisesInFinalizer()            # dropped at once: __del__ raises, Python ignores it
            _wait(5.0)
        assert info.value.signum == signal.SIGUSR1
    finally:
        signal.signal(signal.SIGUSR1, old)
    assert "Traceback" not in capsys.readouterr().err

