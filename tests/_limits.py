"""Shared by the bad-input catalogue and the fuzzing: a hang fails the test."""
from __future__ import annotations

import contextlib
import signal


@contextlib.contextmanager
def time_limit(seconds: int = 20):
    """Raise TimeoutError inside the block after ``seconds`` (SIGALRM; POSIX, main thread)."""
    def handler(signum, frame):
        raise TimeoutError(f"input hung for more than {seconds} s")

    old = signal.signal(signal.SIGALRM, handler)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
