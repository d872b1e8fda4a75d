"""Resources before allocation (issue 14): the memory and work of a run, estimated from its
sizes and refused before anything is allocated when they exceed the machine or a stated limit.

A run of the implicit scheme (2.2) on N cells with n steps holds O(N) arrays (the banded step
matrix and its factors, the state, the friction workspace: at most ``BYTES_PER_CELL`` bytes per
cell, measured with tracemalloc for the fast, pde and clarabel paths: 400 to 960 bytes per cell),
records O(n) samples (y, z, u, energies: ``BYTES_PER_STEP``) and, with ``store_fields``, 2N + 1
values per stored time; its work is N·n cell-steps.

    check_run(cells=1e8, steps=10, name="cells")   # ValueError: cells = 1e+08 needs about 205 GB ...
    available_memory()                              # MemAvailable (bytes) or the stated limit

Limits: the memory available now (``/proc/meminfo`` MemAvailable, else ``os.sysconf``) or, if
smaller, the environment variable ``DRILL_MAX_MEMORY`` (bytes, or with a K/M/G/T suffix); the
work bound :data:`WORK_MAX` cell-steps (days of CPU), or ``DRILL_MAX_WORK``.
"""
from __future__ import annotations

import math
import os

__all__ = ["BYTES_PER_CELL", "BYTES_PER_STEP", "WORK_MAX", "available_memory", "work_limit", "per_step_bytes",
           "estimate", "check_run"]

#: bytes per grid cell of one run (measured peak 400-960 B/cell; twice that for the C solvers)
BYTES_PER_CELL = 2048
#: bytes per time step recorded (t, y, z, u, the energy terms, the step's diagnostics)
BYTES_PER_STEP = 200
#: largest work N·n (cell-steps) a run may ask for: about a day at 1e7 cell-steps per second
WORK_MAX = 1e12
#: the share of the available memory one run may take (the rest: the interpreter, other runs)
MEMORY_SHARE = 0.8

_SUFFIX = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def _env_size(name: str) -> float | None:
    raw = os.environ.get(name, "").strip().upper().removesuffix("B")
    if not raw:
        return None
    unit = raw[-1] if raw[-1] in _SUFFIX else ""
    try:
        v = float(raw[:-1] if unit else raw) * _SUFFIX[unit]
    except ValueError:
        raise ValueError(f"the environment variable {name} must be a size like 2G or 500M, got {raw!r}") from None
    if not v > 0:
        raise ValueError(f"the environment variable {name} must be > 0, got {raw!r}")
    return v


def available_memory() -> float:
    """Bytes one run may allocate: MEMORY_SHARE of MemAvailable (or of the free physical pages),
    capped by ``DRILL_MAX_MEMORY``; +inf when the platform reports nothing and no limit is set."""
    avail = math.inf
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = float(line.split()[1]) * 1024
                    break
    except OSError:
        try:
            avail = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            pass
    stated = _env_size("DRILL_MAX_MEMORY")
    return min(MEMORY_SHARE * avail, stated if stated is not None else math.inf)


def work_limit() -> float:
    """The largest work (cell-steps) of one run: ``DRILL_MAX_WORK`` or :data:`WORK_MAX`."""
    stated = _env_size("DRILL_MAX_WORK")
    return stated if stated is not None else WORK_MAX


def per_step_bytes(step_bytes: float | None = None, extra_step_bytes: float = 0.0) -> float:
    """The bytes a run keeps per time step: ``step_bytes`` (default :data:`BYTES_PER_STEP`; a plant
    that keeps more per step says so, :attr:`drill.numerics.plant.Plant.bytes_per_step`) plus
    ``extra_step_bytes`` (a control law's state, :attr:`drill.control.protocol.ControlLaw.bytes_per_step`)."""
    return (BYTES_PER_STEP if step_bytes is None else float(step_bytes)) + float(extra_step_bytes)


def estimate(cells: float, steps: float, stored: float = 0.0, *, step_bytes: float | None = None,
             extra_step_bytes: float = 0.0) -> tuple[float, float]:
    """(bytes, cell-steps) of a run with ``cells`` cells, ``steps`` steps and ``stored`` stored
    field snapshots (floats: the sizes of a study level may exceed any integer type);
    ``step_bytes``, ``extra_step_bytes``: the bytes kept per step (:func:`per_step_bytes`)."""
    per_step = per_step_bytes(step_bytes, extra_step_bytes)
    mem = BYTES_PER_CELL * cells + per_step * steps + 8.0 * (2 * cells + 1) * stored
    return mem, float(cells) * float(steps)


def _human(b: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if b < 1000 or unit == "PB":
            return f"{b:.3g} {unit}"
        b /= 1000
    return f"{b:.3g}"  # pragma: no cover


def check_run(cells: float, steps: float, stored: float = 0.0, *, name: str | None = None,
              what: str = "the run", step_bytes: float | None = None,
              extra_step_bytes: float = 0.0) -> tuple[float, float]:
    """Refuse ``what`` before allocating when its memory exceeds :func:`available_memory` or its
    work exceeds :func:`work_limit`: a ValueError naming ``name`` (the parameter to change;
    default the dominant one of cells, dt and store_fields), the sizes and the estimate.
    ``step_bytes``, ``extra_step_bytes`` as in :func:`estimate`.  Returns the estimate (bytes, cell-steps)."""
    mem, work = estimate(cells, steps, stored, step_bytes=step_bytes, extra_step_bytes=extra_step_bytes)
    if name is None:
        terms = {"cells": BYTES_PER_CELL * cells, "dt": per_step_bytes(step_bytes, extra_step_bytes) * steps,
                 "store_fields": 8.0 * (2 * cells + 1) * stored}
        name = max(terms, key=terms.get)
    sizes = f"cells = {cells:.6g}, {steps:.6g} steps" + (f", {stored:.6g} stored fields" if stored else "")
    cap = available_memory()
    if not mem <= cap:
        raise ValueError(f"{name}: {what} ({sizes}) needs about {_human(mem)} of memory, more than the "
                         f"{_human(cap)} available (MemAvailable, or DRILL_MAX_MEMORY); must be smaller")
    lim = work_limit()
    if not work <= lim:
        name = name if name != "store_fields" else "cells"
        raise ValueError(f"{name}: {what} ({sizes}) needs about {work:.3g} cell-steps of work, more than the "
                         f"limit {lim:.3g} (DRILL_MAX_WORK); must be smaller")
    return mem, work
