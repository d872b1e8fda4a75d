"""Shared helpers of the benchmark scripts: timing, error metrics, CSV and table output."""
from __future__ import annotations

import csv
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
ROOT = HERE.parent
for p in (str(HERE), str(ROOT)):
    if p not in sys.path:
        sys.path.insert(0, p)


@dataclass
class Row:
    """One benchmark measurement."""

    method: str
    variant: str
    resolution: str          # cells / grid points / steps, as text
    dt: float = float("nan")
    steps: int = 0
    wall_s: float = float("nan")
    per_step_us: float = float("nan")
    err_sup: float = float("nan")
    err_T: float = float("nan")
    completed: bool = True
    note: str = ""
    extra: dict = field(default_factory=dict)


def timed(fun, *, repeat_below: float = 0.3, max_repeat: int = 3):
    """Run ``fun()``; if it took less than ``repeat_below`` s run it again (up to max_repeat
    times in all) and keep the fastest wall time.  Returns (result, best wall time)."""
    best = np.inf
    out = None
    for i in range(max_repeat):
        t0 = time.perf_counter()
        out = fun()
        best = min(best, time.perf_counter() - t0)
        if best >= repeat_below:
            break
    return out, best


def errors(t, y, t_ref, y_ref, T: float):
    """(sup over the method's own time points of |y − y_ref|, |y(T) − y_ref(T)|); the reference
    is linearly interpolated (its grid is much finer than any method's)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    yr = np.interp(t, t_ref, y_ref)
    sup = float(np.max(np.abs(y - yr)))
    if abs(t[-1] - T) > 1e-9 * max(1.0, T):
        return sup, float("nan")
    return sup, float(abs(y[-1] - np.interp(T, t_ref, y_ref)))


def write_csv(rows: list[Row], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = [k for k in asdict(rows[0]) if k != "extra"]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            d = asdict(r)
            d.pop("extra")
            w.writerow(d)


def _fmt(x, spec):
    if isinstance(x, float) and not np.isfinite(x):
        return "-"
    return format(x, spec)


def print_table(rows: list[Row], title: str) -> None:
    print(f"\n{title}")
    head = (f"{'method':<22}{'variant':<24}{'resolution':>12}{'dt':>10}{'steps':>8}"
            f"{'wall [s]':>10}{'us/step':>10}{'sup|y-yref|':>13}{'|y(T)-yref|':>13}  note")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r.method:<22}{r.variant:<24}{r.resolution:>12}{_fmt(r.dt, '.3g'):>10}"
              f"{r.steps:>8d}{_fmt(r.wall_s, '.3g'):>10}{_fmt(r.per_step_us, '.4g'):>10}"
              f"{_fmt(r.err_sup, '.2e'):>13}{_fmt(r.err_T, '.2e'):>13}  {r.note}")
