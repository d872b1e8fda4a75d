"""Would ``threadpoolctl.threadpool_limits(1)`` around the lean loop make the hand-made ``_dot``
(drill/stepper.py: ``np.einsum`` instead of BLAS ``ddot`` for vectors of 4096 or more entries)
unnecessary?  (issue 19; a measurement for the owner of drill/fastloop.py and drill/stepper.py,
which this script does not change.)

    PYTHONPATH=. python benchmarks/blas_threads.py [--repeat 7] [--json out.json]

Measures, as medians over ``--repeat`` runs, CPU time (``time.process_time``: what a threaded
``ddot`` that busy-waits its threads costs the machine) and wall time of

1. one dot product a.b of length n: ``np.dot`` with the BLAS's default threads, the hand-made
   ``_dot``, ``np.dot`` inside an outer ``threadpool_limits(1)``, and entering and leaving
   ``threadpool_limits(1)`` around each single call (its own cost);
2. the lean loop end to end (``drill.simulate``, the open-loop benchmark case at 20,000 and
   200,000 cells): as it is (``_dot``), with ``_dot`` replaced by plain ``np.dot`` (threaded
   BLAS), and with ``_dot`` or plain ``np.dot`` inside ``threadpool_limits(1)`` around the run;
   and what entering and leaving ``threadpool_limits(1)`` once costs.

The BLAS configuration (``threadpool_info()``) and the load average are printed with the numbers.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits


def _median_times(fun, repeat: int) -> tuple[float, float]:
    cpu, wall = [], []
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        fun()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return statistics.median(cpu), statistics.median(wall)


def dot_products(repeat: int) -> list[dict]:
    from drill.numerics import stepper

    rows = []
    for n in (1_000, 4_096, 20_000, 200_000, 1_000_000):
        a, b = np.random.default_rng(0).standard_normal((2, n))
        calls = max(20, int(2e7 // n))

        def plain():
            for _ in range(calls):
                float(np.dot(a, b))

        def hand():
            for _ in range(calls):
                stepper._dot(a, b)

        def limited_each():
            for _ in range(calls):
                with threadpool_limits(1):
                    float(np.dot(a, b))

        row = {"n": n, "calls": calls}
        row["np.dot threaded"] = _median_times(plain, repeat)
        row["_dot (einsum >= 4096)"] = _median_times(hand, repeat)
        with threadpool_limits(1):
            row["np.dot, limits(1) outside"] = _median_times(plain, repeat)
        row["limits(1) around each call"] = _median_times(limited_each, max(3, repeat // 2))
        for k, v in list(row.items()):
            if isinstance(v, tuple):
                row[k] = {"cpu_ns_per_call": 1e9 * v[0] / calls, "wall_ns_per_call": 1e9 * v[1] / calls}
        rows.append(row)
    return rows


def lean_loop(repeat: int) -> list[dict]:
    import drill
    from drill.numerics import fastloop
    from drill.numerics import stepper
    from drill.bench.cases import openloop_model, openloop_torque

    hand = fastloop._dot

    def plain(a, b):
        return float(np.dot(a, b))

    rows = []
    for cells, T in ((20_000, 0.05), (200_000, 0.005)):
        dt = 1.0 / cells

        def run():
            drill.simulate(openloop_model(), torque=openloop_torque, T=T, dt=dt, cells=cells)

        row = {"cells": cells, "steps": round(T / dt)}
        try:
            fastloop._dot = stepper._dot = hand
            row["_dot (as is)"] = _median_times(run, repeat)
            with threadpool_limits(1):
                row["_dot, limits(1) around the run"] = _median_times(run, repeat)
            fastloop._dot = stepper._dot = plain
            row["np.dot threaded"] = _median_times(run, repeat)
            with threadpool_limits(1):
                row["np.dot, limits(1) around the run"] = _median_times(run, repeat)
            row["limits(1) entered per run (cost)"] = _median_times(lambda: threadpool_limits(1).restore_original_limits(),
                                                                    repeat)
        finally:
            fastloop._dot = stepper._dot = hand
        for k, v in list(row.items()):
            if isinstance(v, tuple):
                row[k] = {"cpu_s": v[0], "wall_s": v[1]}
        rows.append(row)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--json", default=None)
    ap.add_argument("--only", choices=["dot", "loop"], default=None, help="one of the two measurements")
    a = ap.parse_args()
    ap_only = a.only
    out = {"blas": threadpool_info(), "load_average_start": os.getloadavg(), "repeat": a.repeat}
    if ap_only in (None, "dot"):
        out["dot"] = dot_products(a.repeat)
    if ap_only in (None, "loop"):
        out["lean_loop"] = lean_loop(a.repeat)
    out["load_average_end"] = os.getloadavg()
    text = json.dumps(out, indent=1)
    print(text)
    if a.json:
        with open(a.json, "w") as fh:
            fh.write(text)


if __name__ == "__main__":
    main()
