"""The one home of a run's inputs (issue 26): the top torque u(t) = G φ_ξ(0, t) of the open loop
(paper (1.1)), the stored fields, and the history y on [−ω, 0] of the delayed output that the
closed loop (4.3) needs (Assumption 4.1 (iv)).  Every entry point (:func:`drill.simulate` and its
aliases ``drill.characteristics.simulate``, ``drill.numerics.layered.simulate``,
``drill.control.closed_loop.simulate_closed_loop``, the studies' :func:`drill.studies.marching.march`)
reads them here, and the numbers are validated by :mod:`monotone.numbers` (no bools, strings or
complex numbers as numbers; the messages name the parameter and the condition).

    u = torque_input(torque, grid)        # None, a number, a callable of t, or n + 1 samples
    mask = field_mask(store_fields, grid) # None, True, an integer stride, or an array of times
    yh = history(y_hist, default=y0)      # None, a number or a callable of t <= 0
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from monotone.numbers import is_real_number, real_array, real_number

__all__ = ["torque_input", "field_indices", "field_mask", "stored_count", "history"]

_TORQUE_KINDS = "None, a number or a callable of t (or an array of n + 1 samples on the time grid)"


def _checked(name: str, fn: Callable[[float], object]) -> Callable[[float], float]:
    """``fn`` with its value checked at every call: a finite real number (a string, an array, a
    bool or NaN from the user's callable is named here, not by float() deep in a step)."""
    isfinite = math.isfinite

    def checked(t: float) -> float:
        v = fn(t)
        if type(v) is float and isfinite(v):     # the fast path: the loops call this every step
            return v
        return real_number(f"{name}({t:g})", v, kind=f"a finite number ({name} must return one)")

    return checked


def torque_input(torque, grid=None) -> Callable[[float], float]:
    """The top torque of an open-loop run as a function of t (called at the grid's times):

    * None: u = 0;
    * a real number: constant (a string, bool or complex number is a ValueError);
    * a callable of t: its values checked (a finite real number at every call);
    * an array of ``grid.n + 1`` finite real samples: u(t_k) = torque[k] (needs ``grid``).
    """
    if torque is None:
        return lambda t: 0.0
    if callable(torque):
        return _checked("torque", torque)
    if isinstance(torque, (str, bytes)) or np.ndim(torque) == 0:
        c = real_number("torque", torque, kind=_TORQUE_KINDS)
        return lambda t: c
    samples = real_array("torque (an array of samples)", torque)
    if grid is None:
        raise ValueError("torque given as an array needs the time grid of the run (samples at t_k)")
    if samples.shape != (grid.n + 1,):
        raise ValueError(f"torque given as an array must have one sample per time step, length "
                         f"{grid.n + 1} = ceil(T/dt) + 1, got shape {samples.shape}")
    if not np.all(np.isfinite(samples)):
        i = int(np.flatnonzero(~np.isfinite(samples))[0])
        raise ValueError(f"torque given as an array must be finite, got torque[{i}] = {samples[i]} "
                         f"at t = {grid.t[i]:g}")
    vals, h = samples.tolist(), grid.h
    return lambda t: vals[int(round(t / h))]


def _stride(store_fields) -> int | None:
    """The stride of ``store_fields`` given as an integer (not a bool), else None."""
    if isinstance(store_fields, (bool, np.bool_)) or not isinstance(store_fields, (int, np.integer)):
        return None
    if store_fields < 1:
        raise ValueError(f"store_fields as an integer stride must be >= 1, got {store_fields}")
    return int(store_fields)


def stored_count(store_fields, n: int) -> int:
    """How many field snapshots ``store_fields`` asks for on a grid of n steps (for the memory
    budget, before the grid is allocated); validates like :func:`field_indices`."""
    if store_fields is None or isinstance(store_fields, (bool, np.bool_)):
        return n + 1 if store_fields else 0
    s = _stride(store_fields)
    if s is not None:
        return n // s + 2
    return int(np.size(real_array("store_fields (times)", store_fields)))


def field_indices(store_fields, t: np.ndarray) -> np.ndarray | None:
    """The sample indices where the fields (τ, v) are stored: None or False (none), True
    (``numpy.True_`` too: every sample), an integer stride (every stride-th sample and the last),
    or an array of times in [0, T] (the nearest samples)."""
    n = t.size
    if store_fields is None or isinstance(store_fields, (bool, np.bool_)):
        return np.arange(n) if store_fields else None
    s = _stride(store_fields)
    if s is not None:
        idx = np.arange(0, n, s)
        return idx if idx[-1] == n - 1 else np.append(idx, n - 1)
    ts = np.atleast_1d(real_array("store_fields (times)", store_fields))
    if not np.all(np.isfinite(ts)) or np.any(ts < t[0] - 1e-12) or np.any(ts > t[-1] + 1e-12):
        raise ValueError(f"store_fields times must lie in [0, T]=[0, {t[-1]:g}]")
    return np.unique(np.clip(np.searchsorted(t, ts - 0.5 * (t[1] - t[0])), 0, n - 1))


def field_mask(store_fields, grid) -> np.ndarray | None:
    """:func:`field_indices` on ``grid`` as a boolean mask over the samples (None: no fields)."""
    idx = field_indices(store_fields, grid.t)
    if idx is None:
        return None
    mask = np.zeros(grid.t.size, bool)
    mask[idx] = True
    return mask


def history(y_hist, default: float) -> Callable[[float], float]:
    """The history y(t), t <= 0, of the delayed output: None (the constant ``default``, the
    initial bit velocity), a real number, or a callable of t whose values are checked."""
    if y_hist is None:
        d = real_number("the initial bit velocity (y_hist's default)", default)
        return lambda s: d
    if callable(y_hist):
        return _checked("y_hist", y_hist)
    if not is_real_number(y_hist):
        raise ValueError(f"y_hist must be None, a number or a callable of t <= 0, got {y_hist!r}")
    c = real_number("y_hist", y_hist)
    return lambda s: c
