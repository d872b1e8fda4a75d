"""How ``drill bench`` times a run, robust to a busy 2-core machine (issue 15).

* :func:`cpu_time` -- CPU and wall seconds of one call;
* :func:`timed` -- CPU and wall time of a call as the **median** over repeats (3 runs of a call
  that takes less than a second, 1 of a longer one), with the spread (min, max) of the CPU times;
* :func:`alternating` -- several calls run in turn, the CPU seconds of each run;
* :func:`interleaved` -- a ratio of two calls measured in alternation (A, B, A, B, ...), so that a
  change of the machine's load during the measurement hits both sides alike; the ratio of the
  medians and its spread (the ratios of the individual pairs).

The one home of timing in ``drill bench`` and ``benchmarks/`` (issue 26).  All run under one BLAS
thread (:func:`drill._io.single_threaded`; ``single_thread=False`` to keep the caller's): the
toolkit and its peers are timed with the same thread count, and OpenBLAS's busy-waiting threads
do not inflate the CPU time of either side.
"""
from __future__ import annotations

import contextlib
import math
import statistics
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping

__all__ = ["Timing", "cpu_time", "timed", "alternating", "interleaved"]


@dataclass
class Timing:
    """Median CPU and wall seconds of ``runs`` runs, the CPU spread (min, max), and the runs that
    raised one of the exceptions :func:`timed` was asked to count (not timed)."""

    cpu: float
    wall: float
    runs: int
    cpu_min: float
    cpu_max: float
    failures: int = 0

    @property
    def spread(self) -> list[float]:
        return [self.cpu_min, self.cpu_max]


def cpu_time(fun: Callable[[], Any]) -> tuple[Any, float, float]:
    """(result, CPU seconds, wall seconds) of one call ``fun()``: ``time.process_time()`` and
    ``time.perf_counter()`` around it."""
    c0, w0 = time.process_time(), time.perf_counter()
    r = fun()
    return r, time.process_time() - c0, time.perf_counter() - w0


def _threads(single_thread: bool):
    from drill._io import single_threaded

    return single_threaded() if single_thread else contextlib.nullcontext()


def timed(fun: Callable[[], Any], repeat_below: float = 1.0, repeats: int = 3, *, single_thread: bool = True,
          catch: tuple = ()) -> tuple[Any, Timing]:
    """Run ``fun`` ``repeats`` times when the first run takes less than ``repeat_below`` CPU
    seconds (``math.inf``: always), else once; return (the result of the first run that
    returned, its :class:`Timing`).  A run raising one of the exceptions ``catch`` is counted in
    ``Timing.failures`` and not timed (all failed: the times are nan, the result None).
    ``single_thread``: under one BLAS thread (:func:`drill._io.single_threaded`)."""
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    out, cs, ws, fails = None, [], [], 0
    with _threads(single_thread):
        for k in range(repeats):
            try:
                r, c, w = cpu_time(fun)
            except catch:
                fails += 1
                continue
            if not cs:
                out = r
            cs.append(c)
            ws.append(w)
            if k == 0 and c >= repeat_below:
                break
    if not cs:
        nan = float("nan")
        return None, Timing(nan, nan, 0, nan, nan, fails)
    return out, Timing(statistics.median(cs), statistics.median(ws), len(cs), min(cs), max(cs), fails)


def alternating(funs: Mapping[str, Callable[[], Any]], repeats: int = 3, *, repeat_below: float = math.inf,
                single_thread: bool = True) -> tuple[dict[str, list[float]], dict[str, Any]]:
    """Run the calls ``funs`` in turn (f1, f2, ..., f1, f2, ...) ``repeats`` times (once when the
    first round takes ``repeat_below`` CPU seconds or more): the CPU seconds of every run per
    name, and the result of each name's first run."""
    cpu: dict[str, list[float]] = {k: [] for k in funs}
    first: dict[str, Any] = {}
    with _threads(single_thread):
        for i in range(repeats):
            for k, f in funs.items():
                r, c, _ = cpu_time(f)
                cpu[k].append(c)
                first.setdefault(k, r)
            if i == 0 and sum(v[0] for v in cpu.values()) >= repeat_below:
                break
    return cpu, first


def interleaved(a: Callable[[], Any], b: Callable[[], Any], repeats: int = 3, keep: bool = False,
                repeat_below: float = math.inf) -> dict:
    """CPU(a)/CPU(b) from ``repeats`` alternating runs a, b, a, b, ... (:func:`alternating`; one
    pair when it takes ``repeat_below`` CPU seconds or more): the medians of both, the ratio of the
    medians and the spread (min, max) of the pairwise ratios, ``repeats`` the pairs run;
    ``keep``: also ``"results"``, the (a, b) results of the first pair."""
    cpu, first = alternating({"a": a, "b": b}, repeats, repeat_below=repeat_below)
    ca, cb = cpu["a"], cpu["b"]
    pair = [x / y for x, y in zip(ca, cb) if y > 0]
    ma, mb = statistics.median(ca), statistics.median(cb)
    out = {"a_cpu_s": ma, "b_cpu_s": mb, "ratio": ma / mb if mb > 0 else float("nan"),
           "ratio_spread": [min(pair), max(pair)] if pair else None, "repeats": len(ca),
           "a_cpu_all": ca, "b_cpu_all": cb}
    if keep:
        out["results"] = (first["a"], first["b"])
    return out
