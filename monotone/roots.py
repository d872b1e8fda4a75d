"""The one safeguarded scalar root finder of the toolkit: the resolvent equation v + lam F(v) ∋ x.

For a maximal monotone scalar law F (or F + γI monotone and 1 − lam γ > 0) the function
g(v) = v + lam F(v) − x is strictly increasing, so its root J_lam x = (I + lam F)⁻¹ x (Minty,
Thm 2.2) is bracketed by any lo <= hi with g(lo) <= 0 <= g(hi).  Both finders below run Newton
steps on such a bracket, with one safeguard rule:

* bisect when the Newton step is not finite or leaves the bracket, and
* bisect when the last step did not at least halve the residual |g| (Newton ping-pong inside the
  bracket, e.g. across the steep core |v| < ε of a regularised Coulomb law).  The residual, not
  the bracket width, is tested: Newton converging from one side of the bracket shrinks it from
  that side only, and a bracket-width test would force a bisection every other step.

They stop when |g(v)| <= tol (a certificate: |v − v*| <= tol / inf g'), when a step is below
``xtol`` (the step criterion of the funnel error equation) or when the bracket is narrower than
``width``.  :func:`scalar_root` works on Python floats (the hot loops of the stepper, the
characteristics solver and the closed loop); :func:`bracketed_roots` on arrays (the vectorised
resolvents of :class:`~monotone.laws.SmoothLaw`, :class:`~monotone.laws.MonotoneFunction`,
:class:`~monotone.laws.FunnelBarrier`, Stribeck), iterating only on the entries not yet
converged.  Non-convergence raises :class:`~monotone.errors.ConvergenceError`.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .errors import ConvergenceError

__all__ = ["scalar_root", "bracketed_roots"]


def scalar_root(fun: Callable[[float], tuple[float, float]], lo: float, hi: float, v0: float | None = None, *,
                tol: float | Callable[[float], float], width: float, xtol: float = 0.0, maxit: int = 200,
                name: str = "root") -> tuple[float, int]:
    """Root of an increasing g on [lo, hi] (g(lo) <= 0 <= g(hi)); ``fun(v)`` returns (g(v), g'(v)).

    Newton from ``v0`` (if inside the bracket, else its midpoint), safeguarded by the module's
    rule (bisection when a step leaves the bracket or does not halve |g|).  Stops when
    |g| <= ``tol`` (a float, or a function of v), when the step is <= ``xtol``·max(1, |v|), when
    hi − lo <= ``width`` or when no float lies strictly inside the bracket (the root at float
    resolution: a relative ``tol`` and ``width`` may underflow for data near 0).  Returns (root,
    iterations)."""
    v = v0 if v0 is not None and lo < v0 < hi else 0.5 * (lo + hi)
    tol_of = tol if callable(tol) else None
    g_prev = math.inf
    for it in range(1, maxit + 1):
        g, dg = fun(v)
        if abs(g) <= (tol_of(v) if tol_of is not None else tol):
            return v, it
        if g > 0:
            hi = v
        else:
            lo = v
        vn = v - g / dg if dg != 0 else lo - 1.0
        slow = abs(g) > 0.5 * g_prev
        g_prev = abs(g)
        if slow or not lo < vn < hi:
            vn = 0.5 * (lo + hi)
        if hi - lo <= width or (xtol > 0 and abs(vn - v) <= xtol * max(1.0, abs(v))):
            return vn, it
        if not lo < 0.5 * (lo + hi) < hi:     # no float left inside: the root at float resolution
            return vn, it
        v = vn
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ConvergenceError(f"{name}: resolvent argument or bracket is not finite ([{lo}, {hi}])")
    raise ConvergenceError(f"{name}: root did not converge in {maxit} iterations (bracket [{lo:.17g}, {hi:.17g}])")


def bracketed_roots(fun: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]], lo: np.ndarray,
                    hi: np.ndarray, v0: np.ndarray, tol: np.ndarray, width: np.ndarray, *, xtol=None,
                    maxit: int = 200, name: str = "root") -> tuple[np.ndarray, int]:
    """Elementwise roots of increasing g_i on [lo_i, hi_i]; ``fun(v, idx)`` returns (g, g') at the
    entries ``idx`` (an index array into the flattened inputs) for the values v.

    The safeguard and stopping rules of :func:`scalar_root`, entry by entry (``tol``, ``width``
    and ``xtol`` broadcast to the shape of ``lo``; ``xtol`` is relative here: a step or a bracket
    below ``xtol``·|v| stops); only entries not yet converged are iterated.
    Returns (roots, iterations)."""
    lo = np.array(lo, dtype=float).ravel()
    hi = np.array(hi, dtype=float).ravel()
    n = lo.size
    tol = np.broadcast_to(np.asarray(tol, float), lo.shape).ravel()
    width = np.broadcast_to(np.asarray(width, float), lo.shape).ravel()
    xt = None if xtol is None else np.broadcast_to(np.asarray(xtol, float), lo.shape).ravel()
    v0 = np.broadcast_to(np.asarray(v0, float), lo.shape).ravel()
    v = np.where((v0 >= lo) & (v0 <= hi), v0, 0.5 * (lo + hi))
    g_prev = np.full(n, np.inf)
    active = np.arange(n)
    it = 0
    while active.size and it < maxit:
        it += 1
        V, A, B = v[active], lo[active], hi[active]
        g, dg = fun(V, active)
        if np.any(np.isnan(g)):
            raise ConvergenceError(f"{name}: function value NaN during root finding")
        done = np.abs(g) <= tol[active]
        pos = g > 0
        A = np.where(pos, A, V)
        B = np.where(pos, V, B)
        with np.errstate(divide="ignore", invalid="ignore"):
            vn = np.where(dg != 0, V - g / dg, np.nan)
        ag = np.abs(g)
        slow = ag > 0.5 * g_prev[active]
        g_prev[active] = ag
        M = 0.5 * (A + B)
        stop = (B - A <= width[active]) | ~((A < M) & (M < B))     # or no float left inside
        if xt is not None:  # relative criterion on the Newton step (kept, clipped) and the bracket
            small = np.abs(vn - V) <= xt[active] * np.abs(V)
            stop |= small | (B - A <= xt[active] * np.abs(B))
        bad = ~np.isfinite(vn) | (vn <= A) | (vn >= B) | slow
        if xt is not None:
            bad &= ~small
            vn = np.where(small, np.clip(vn, A, B), vn)
        vn = np.where(bad, 0.5 * (A + B), vn)
        lo[active], hi[active] = A, B
        v[active] = np.where(done, V, vn)
        active = active[~(done | stop)]
    if active.size:
        raise ConvergenceError(f"{name}: root did not converge in {maxit} iterations "
                               f"(bracket width {np.max(hi[active] - lo[active]):.3g})")
    return v, it
