"""The compiled vectorised resolvent of :class:`drill.model.friction.Stribeck` (its ``_resolvent``):
entry by entry the scalar rule of :func:`monotone.roots.scalar_root` with the law's tolerances,
:func:`stribeck_root` (the one compiled Stribeck root of the toolkit, also the layered plant's,
:mod:`drill.numerics.layered_kernels`), from the midpoint of the bracket [0, |x|] -- the iterates of the numpy
:func:`monotone.roots.bracketed_roots` path it replaces (same start, safeguard and stopping rules),
without its Python work per iteration.  Imported on the first Stribeck resolvent (numba is loaded
only then).  Measured (PDE plant, 1000 cells, Stribeck(0.3, 0.21, 0.5, 0.01) along the string,
the banded step): the numpy path took ~0.6 ms per call of 1000 entries, ~20 calls per step."""
from __future__ import annotations

import math

import numba as nb
import numpy as np


__all__ = ["stribeck_resolvent", "stribeck_root"]


@nb.njit(cache=True, nogil=True, boundscheck=False)
def stribeck_root(x, lam, mu_s, mu_k, vs, visc):
    """(J_λ x, ok) of Stribeck: the rule of monotone.roots.scalar_root with the law's tolerances, from
    the midpoint of [0, |x|] (the toolkit's one compiled Stribeck root: also the layered plant's,
    drill.numerics.layered_kernels); ok False for a NaN argument or no convergence in 200 steps."""
    a = abs(x)
    if not a > lam * mu_s:
        return 0.0, a == a
    sc = 1.0 + a
    tol, width = 1e-14 * sc, 4e-16 * sc
    lo, hi = 0.0, a
    w = 0.5 * (lo + hi)
    g_prev = math.inf
    for _ in range(200):
        e = math.exp(-w / vs)
        g = w + lam * (mu_s + (mu_k - mu_s) * (1.0 - e) + visc * w) - a
        if abs(g) <= tol:
            return math.copysign(w, x), True
        dg = 1.0 + lam * ((mu_k - mu_s) / vs * e + visc)
        if g > 0:
            hi = w
        else:
            lo = w
        wn = w - g / dg if dg != 0 else lo - 1.0
        slow = abs(g) > 0.5 * g_prev
        g_prev = abs(g)
        if slow or not lo < wn < hi:
            wn = 0.5 * (lo + hi)
        if hi - lo <= width:
            return math.copysign(wn, x), True
        w = wn
    return math.copysign(w, x), False


@nb.njit(cache=True, nogil=True)
def _stribeck_array(x, lam, mu_s, mu_k, vs, visc, out) -> int:
    """out_i = J_{λ_i F_i}(x_i) for the Stribeck laws with the parameters' i-th values (1-D arrays of
    the length of x, or of length 1 for a number); returns the first entry that did not converge (or
    had a NaN argument), −1 if none."""
    a, b, c, d, e = lam.size > 1, mu_s.size > 1, mu_k.size > 1, vs.size > 1, visc.size > 1
    for i in range(x.size):
        y, ok = stribeck_root(x[i], lam[i if a else 0], mu_s[i if b else 0], mu_k[i if c else 0],
                              vs[i if d else 0], visc[i if e else 0])
        out[i] = y
        if not ok:
            return i
    return -1


def stribeck_resolvent(x: np.ndarray, lam, mu_s, mu_k, v_s, viscous) -> tuple[np.ndarray, int]:
    """(J_λ x elementwise, the first failed entry or −1): ``x`` an array, ``lam`` and the parameters
    numbers or arrays of x's shape (a law with array parameters: 1-D, aligned with x)."""
    shape = x.shape
    n = x.size
    xs = np.ascontiguousarray(x, dtype=float).reshape(n)
    args = []
    for q in (lam, mu_s, mu_k, v_s, viscous):
        q = np.asarray(q, dtype=float)
        if q.size not in (1, n):
            q = np.broadcast_to(q, shape)
        args.append(np.ascontiguousarray(q).reshape(q.size))
    out = np.empty(n)
    bad = _stribeck_array(xs, *args, out)
    return out.reshape(shape), int(bad)
