"""How ``drill bench`` times a run, robust to a busy 2-core machine (issue 15).

* :func:`timed` -- CPU and wall time of a call as the **median** over repeats (3 runs of a call
  that takes less than a second, 1 of a longer one), with the spread (min, max) of the CPU times;
* :func:`interleaved` -- a ratio of two calls measured in alternation (A, B, A, B, ...), so that a
  change of the machine's load during the measurement hits both sides alike; the ratio of the
  medians and its spread (the ratios of the individual pairs).

Both run under one BLAS thread (:func:`drill._io.single_threaded`): the toolkit and its peers
are timed with the same thread count, and OpenBLAS's busy-waiting threads do not inflate the CPU
time of either side.
"""
from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from typing import Any, Callable

__all__ = ["Timing", "timed", "interleaved"]


@dataclass
class Timing:
    """Median CPU and wall seconds of ``runs`` runs and the CPU spread (min, max)."""

    cpu: float
    wall: float
    runs: int
    cpu_min: float
    cpu_max: float

    @property
    def spread(self) -> list[float]:
        return [self.cpu_min, self.cpu_max]


def _once(fun: Callable[[], Any]) -> tuple[Any, float, float]:
    c0, w0 = time.process_time(), time.perf_counter()
    r = fun()
    return r, time.process_time() - c0, time.perf_counter() - w0


def timed(fun: Callable[[], Any], repeat_below: float = 1.0, repeats: int = 3) -> tuple[Any, Timing]:
    """Run ``fun`` ``repeats`` times when the first run takes less than ``repeat_below`` CPU
    seconds, else once; return (the result of the first run, its :class:`Timing`)."""
    from drill._io import single_threaded

    with single_threaded():
        out, c, w = _once(fun)
        cs, ws = [c], [w]
        if c < repeat_below:
            for _ in range(repeats - 1):
                _, c, w = _once(fun)
                cs.append(c)
                ws.append(w)
    return out, Timing(statistics.median(cs), statistics.median(ws), len(cs), min(cs), max(cs))


def interleaved(a: Callable[[], Any], b: Callable[[], Any], repeats: int = 3) -> dict:
    """CPU(a)/CPU(b) from ``repeats`` alternating runs a, b, a, b, ...: the medians of both, the
    ratio of the medians and the spread (min, max) of the pairwise ratios."""
    from drill._io import single_threaded

    ca, cb = [], []
    with single_threaded():
        for _ in range(repeats):
            ca.append(_once(a)[1])
            cb.append(_once(b)[1])
    pair = [x / y for x, y in zip(ca, cb) if y > 0]
    ma, mb = statistics.median(ca), statistics.median(cb)
    return {"a_cpu_s": ma, "b_cpu_s": mb, "ratio": ma / mb if mb > 0 else float("nan"),
            "ratio_spread": [min(pair), max(pair)] if pair else None, "repeats": repeats,
            "a_cpu_all": ca, "b_cpu_all": cb}
