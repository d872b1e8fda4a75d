"""The progress of one run's time loop (issue 28): a ``tqdm`` bar over the steps of
:func:`drill.simulate`, and the chunks every plant's loop runs in so that the bar is true.

``simulate(..., progress=...)``:

* ``None`` (the default, "auto"): a bar on stderr only when stderr is a terminal, the run is
  not in a worker process of a pool (a sweep's cases: their bars would garble the sweep's own),
  it has at least :data:`AUTO_MIN_STEPS` steps, and its loop has been running for
  :data:`AUTO_DELAY` = 2 s (the bar is made then, at the count reached: a run that ends sooner
  draws nothing, so a study of many short runs stays quiet and no time estimate is needed);
* ``True``: a bar from the first chunk on (on a terminal redrawn in place; on a file or a pipe
  plain lines at most every 5 s, :func:`drill._io.progress_bar`);
* ``False``: none.

Inside another bar (a study's bar over its runs) the run's bar goes below it and is removed when
the run ends (``leave=False``).  :func:`progress_default` sets what ``None`` means for the
runs inside a ``with`` block (the CLI's ``--progress`` / ``--no-progress``).

Chunks (:func:`steps`): a plant's loop runs the steps a..b−1 of one chunk, then the bar moves by
b − a.  The compiled loops (the PDE plant's lean loop :meth:`drill.numerics.fastloop.LeanLoop.run`,
the layered plant's :func:`drill.numerics.layered_kernels.run`) carry their whole state from one
call to the next, so a chunked run gives the bits of the unchunked one (tests/drill/test_progress.py
asserts equality for every plant).  The size starts at :data:`FIRST_CHUNK` steps; each next one
is what the last chunk's rate says takes :data:`CHUNK_SECONDS` (at most 16 times the last), so a
run of any cost per step gets about ten updates a second after two or three short chunks (a
20 000-step layered run of 1000 cells, 0.03 s, is 4 calls instead of 1);
the loops run in chunks whether or not a bar is shown, so that the results never depend on it
and Ctrl-C reaches a compiled loop at the next chunk boundary (a compiled call does not return to
the interpreter, where KeyboardInterrupt is raised, before it ends).

Cost (2-core machine shared at load ~8, 2026-12-23): a boundary of the layered plant's compiled
loop is one more call, 35-42 µs; the generator 19 µs per run.  A 20 000-step run of 1000 cells,
timed chunks against one call (:func:`chunking` (10**9)), alternating in one process, paired
ratios of the loop's CPU time: the PDE plant 0.98 (median of 11, interquartile 0.97-1.00), with
the bar drawn 1.01 (0.99-1.04); the layered plant (0.04 s of loop) 1.03 (1.01-1.08) and 1.01
(0.99-1.03), where the four calls' 0.2 ms are 0.5 %: within the noise.
"""
from __future__ import annotations

import contextlib
import contextvars
import sys
import time
from typing import Iterator, Sequence

__all__ = ["loop_bar", "steps", "progress_default", "progress_flag", "chunking", "AUTO_DELAY", "AUTO_MIN_STEPS"]

#: auto mode: seconds of loop before the bar is drawn
AUTO_DELAY = 2.0
#: auto mode: runs with fewer steps never get a bar
AUTO_MIN_STEPS = 100
#: the first chunk's steps, and the wall time a chunk aims at (seconds)
FIRST_CHUNK = 64
CHUNK_SECONDS = 0.1
_MAX_CHUNK = 1 << 22
_GROWTH = 16

_DEFAULT: contextvars.ContextVar = contextvars.ContextVar("drill_progress_default", default=None)
_FORCED: contextvars.ContextVar = contextvars.ContextVar("drill_progress_chunks", default=None)


def progress_flag(progress) -> bool | None:
    """``progress`` checked: None, True or False (a ValueError naming it otherwise)."""
    if progress is None or progress is True or progress is False:
        return progress
    raise ValueError(f"progress must be None (a bar on a terminal for a long run), True or False, got {progress!r}")


@contextlib.contextmanager
def progress_default(progress: bool | None) -> Iterator[None]:
    """``with progress_default(True | False | None):`` the runs inside take this for
    ``progress=None`` (the CLI's ``--progress`` / ``--no-progress``; None: auto)."""
    token = _DEFAULT.set(progress_flag(progress))
    try:
        yield
    finally:
        _DEFAULT.reset(token)


@contextlib.contextmanager
def chunking(sizes: int | Sequence[int]) -> Iterator[None]:
    """``with chunking(sizes):`` the loops inside run in chunks of these sizes (steps; the last
    one repeated) instead of the timed ones: for tests that chunk boundaries do not change a
    result, and for measuring the cost of a boundary."""
    seq = [sizes] if isinstance(sizes, int) else list(sizes)
    if not seq or any(not isinstance(s, int) or isinstance(s, bool) or s < 1 for s in seq):
        raise ValueError(f"sizes must be a positive integer or a non-empty sequence of them, got {sizes!r}")
    token = _FORCED.set(tuple(seq))
    try:
        yield
    finally:
        _FORCED.reset(token)


def _is_tty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def _in_worker() -> bool:
    import multiprocessing

    return multiprocessing.parent_process() is not None


def loop_bar(progress: bool | None, total: int, label: str, *, stream=None):
    """The bar of a run of ``total`` steps (module docstring), or None for no bar."""
    progress = progress_flag(progress)
    if progress is None:
        progress = _DEFAULT.get()
    stream = sys.stderr if stream is None else stream
    if progress is False or total <= 0:
        return None
    if progress is None:
        if total < AUTO_MIN_STEPS or not _is_tty(stream) or _in_worker():
            return None
        return _Delayed(total, label, stream)
    return _bar(total, label, stream)


def _bar(total: int, label: str, stream):
    from drill._io import progress_bar
    from tqdm import tqdm as _tqdm

    nested = bool(getattr(_tqdm, "_instances", None))      # below a study's bar: removed at the end
    return progress_bar(total, label=label, unit="step", stream=stream, leave=not nested)


class _Delayed:
    """The auto mode's bar: counts the steps and makes the ``tqdm`` bar only once the loop has run
    for :data:`AUTO_DELAY` (a short run imports and draws nothing), started at that count with the
    loop's clock (its elapsed time, rate and time left are the run's)."""

    def __init__(self, total: int, label: str, stream):
        self.total, self.label, self.stream = total, label, stream
        self.delay = AUTO_DELAY
        self.n, self.bar = 0, None
        self.t0 = time.perf_counter()

    def update(self, k: int) -> None:
        if self.bar is not None:
            self.bar.update(k)
            return
        self.n += k
        if time.perf_counter() - self.t0 >= self.delay:
            self.bar = _bar(self.total, self.label, self.stream)
            # the loop's clock (tqdm's own attributes: the rate is n / elapsed since the loop began)
            start = getattr(self.bar, "_time", time.time)() - (time.perf_counter() - self.t0)
            self.bar.start_t = self.bar.last_print_t = start
            self.bar.update(self.n)

    def unpause(self) -> None:
        """The clock starts again (after a compile that is not the loop's)."""
        if self.bar is None:
            self.t0 = time.perf_counter()
        else:
            self.bar.unpause()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False


def steps(start: int, stop: int, bar=None) -> Iterator[tuple[int, int]]:
    """The chunks (a, b) of the steps start..stop−1 (module docstring); after each chunk the bar
    (if any) moves by b − a."""
    forced = _FORCED.get()
    size, i = FIRST_CHUNK, 0
    a = start
    clock = time.perf_counter
    while a < stop:
        if forced is not None:
            size = forced[min(i, len(forced) - 1)]
            i += 1
        b = min(stop, a + size)
        t0 = clock()
        yield a, b
        if bar is not None:
            bar.update(b - a)
        if forced is None and b - a == size:     # the next size from this chunk's rate, growing at most 16-fold
            el = clock() - t0
            grow = _GROWTH if el * _GROWTH <= CHUNK_SECONDS else CHUNK_SECONDS / el
            size = max(1, min(_MAX_CHUNK, int(size * grow)))
        a = b
