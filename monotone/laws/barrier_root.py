"""The compiled iteration of :func:`monotone.laws.smooth.barrier_equation` (the funnel controller's update
ψ e + μ e/(1−e²) = R, paper §4, once per closed-loop step): the safeguarded Newton rule of
:func:`monotone.roots.scalar_root` on the cubic g(e) = (1−e)(1+e)(ψe − R) + μe with the stopping rules of
``barrier_equation``, the same float operations in the same order (so the same iterates and root, bit
for bit), without the Python calls per iteration.  Imported on the first call of ``barrier_equation``
(numba is loaded only then)."""
from __future__ import annotations

import math

import numba as nb

__all__ = ["barrier_root", "STATUS_OK", "STATUS_MAXITER"]

STATUS_OK, STATUS_MAXITER = 0, 1


@nb.njit(cache=True, nogil=True)
def barrier_root(psi: float, mu: float, R: float, v0: float, lo: float, hi: float, sgn: float, width: float,
                 xtol: float, maxit: int) -> tuple[float, int, int]:
    """(e, iterations, status) of the root of sgn·g on the bracket [lo, hi] (sgn·g increasing there):
    Newton from ``v0`` (if inside the bracket, else its midpoint), bisection when a step leaves the bracket or
    does not halve |g|; stops when |g| <= 2e-16((1 − e²)(|ψe| + |R|) + |μe|) (g at the rounding level of its
    terms), when the step is <= ``xtol``·max(1, |e|) or when hi − lo <= ``width``.  status STATUS_MAXITER:
    not converged in ``maxit`` iterations (the caller raises)."""
    v = v0 if lo < v0 < hi else 0.5 * (lo + hi)
    g_prev = math.inf
    for it in range(1, maxit + 1):
        a = (1.0 - v) * (1.0 + v)
        r = psi * v - R
        g = sgn * (a * r + mu * v)
        dg = sgn * (-2.0 * v * r + a * psi + mu)
        if abs(g) <= 2e-16 * ((1.0 - v * v) * (abs(psi * v) + abs(R)) + abs(mu * v)):
            return v, it, STATUS_OK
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
            return vn, it, STATUS_OK
        v = vn
    return v, maxit, STATUS_MAXITER
