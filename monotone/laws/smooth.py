"""Scalar laws whose resolvent is a root: MonotoneFunction (any continuous nondecreasing f) and
FunnelBarrier (the barrier of the funnel controller, paper §4).  Both find the root of
v + lam F(v) = x by the one safeguarded Newton method of :mod:`monotone.roots`.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from monotone.errors import ConvergenceError
from monotone.numbers import real_array, real_number
from monotone.roots import bracketed_roots, scalar_root
from .scalar import ScalarLaw, law_parameter

__all__ = ["MonotoneFunction", "FunnelBarrier", "barrier", "barrier_derivative", "barrier_equation"]

_EPS = np.finfo(float).eps
_TINY = np.finfo(float).tiny


def barrier(e, k: float = 1.0):
    """The barrier k e/(1−e²) of (FC) (paper §4; maximal monotone on (−1, 1)), on floats without
    arrays (the controller's hot loop) or elementwise: the one home of the formula
    (:class:`FunnelBarrier`, the funnel controller, the polish's barrier piece)."""
    if isinstance(e, float) and isinstance(k, float):
        return k * e / ((1.0 - e) * (1.0 + e))
    e = np.asarray(e, float)
    out = k * e / ((1.0 - e) * (1.0 + e))
    return float(out) if out.ndim == 0 else out


def barrier_derivative(e, k: float = 1.0):
    """d/de k e/(1−e²) = k (1 + e²)/(1−e²)²."""
    d = (1.0 - e) * (1.0 + e)
    return k * (1.0 + e * e) / (d * d)


def barrier_equation(psi: float, mu: float, R: float, e_guess: float = 0.0,
                         tol: float = 1e-15, maxiter: int = 200) -> tuple[float, int]:
    """Solve ψ e + μ e/(1−e²) = R for e ∈ (−1, 1) by a safeguarded Newton method: for μ > 0 the
    resolvent e = J_{(μ/ψ)B}(R/ψ) of the barrier B(e) = e/(1−e²) (:meth:`FunnelBarrier.scalar_resolver`
    is this with ψ = 1, μ = λk), and the update of the funnel controller (FC) (paper §4).

    Multiplying by 1 − e² gives the cubic g(e) = (1−e)(1+e)(ψe − R) + μe (evaluated in this
    factored form) with g(−1) = −μ and g(1) = μ.  For μ > 0 (the implicit oracle update: e = J_{(μ/ψ)B}(R/ψ), B(e) = e/(1−e²))
    the root in (−1, 1) is unique.  For μ < 0 (the measured-mode form F_t(e) = ψe − |μ|e/(1−e²)
    of §4) it is unique when |μ| > ψ (the threshold k > 2‖ψ‖∞/q); otherwise the root nearest
    to ``e_guess`` reached by the bracketed Newton iteration is returned.  μ = 0: e = R/ψ
    (may lie outside (−1, 1); the caller checks).  Returns (e, iterations).  A root not found in
    ``maxiter`` iterations (not expected: the bisection safeguard halves the bracket) raises
    :class:`monotone.errors.ConvergenceError` naming the data.
    """
    if not (psi > 0 and math.isfinite(psi)):
        raise ValueError(f"psi must be positive and finite, got {psi}")
    if not (math.isfinite(mu) and math.isfinite(R)):
        raise ValueError(f"barrier_equation: non-finite data mu={mu}, R={R}")
    if mu == 0.0:
        return R / psi, 0

    lo, hi, sgn = -1.0, 1.0, 1.0           # μ > 0: g(−1) = −μ < 0 < μ = g(1), g increases across its root
    e = min(max(float(e_guess), -1.0 + 1e-3), 1.0 - 1e-3) if abs(e_guess) < 1 else 0.0
    if mu < 0:
        def g(e):  # factored form: (1 − e) is exact near e = 1 (Sterbenz), so roots near ±1 are accurate
            return (1.0 - e) * (1.0 + e) * (psi * e - R) + mu * e

        # several roots are possible: bracket the sign change nearest to the guess
        ge = g(e)
        if ge == 0.0:
            return e, 0
        found = False
        d = 1e-6
        while d < 2.0:
            a, b = max(-1.0, e - d), min(1.0, e + d)
            ga, gb = g(a), g(b)
            if (ga > 0) != (ge > 0) or ga == 0.0:
                lo, hi, found = a, e, True
                break
            if (gb > 0) != (ge > 0) or gb == 0.0:
                lo, hi, found = e, b, True
                break
            d *= 2.0
        if not found:  # pragma: no cover - g(-1) = -mu > 0 > mu = g(1) always brackets
            lo, hi = -1.0, 1.0
        e = 0.5 * (lo + hi)
        # orient g to increase on the bracket (g(lo) < 0)
        sgn = 1.0 if (g(lo) if lo > -1.0 else -mu) < 0 else -1.0
    # the safeguarded Newton rule of monotone.roots, compiled (monotone.laws.barrier_root: the same float
    # operations, one call instead of Python calls per iteration: the funnel controller solves this once per
    # closed-loop step)
    root = _barrier_root or _load_barrier_root()
    v, it, status = root(float(psi), float(mu), float(R), float(e), float(lo), float(hi), sgn, 4e-16, float(tol),
                         int(maxiter))
    if status:
        raise ConvergenceError(f"barrier_equation: the root of ψe + μe/(1−e²) = R in (−1, 1) did not converge in "
                               f"{maxiter} iterations (psi={psi}, mu={mu}, R={R}, bracket=[{lo}, {hi}])")
    return v, it


_barrier_root = None


def _load_barrier_root():
    """The compiled root of :mod:`monotone.laws.barrier_root` (numba is imported on the first solve only)."""
    global _barrier_root
    from monotone.laws.barrier_root import barrier_root

    _barrier_root = barrier_root
    return barrier_root


class MonotoneFunction(ScalarLaw):
    """The maximal monotone graph of a continuous nondecreasing function f : R -> R.

    Monotonicity is verified on a sample grid at construction (``sample``, default: 4001 points
    in [-10, 10] plus ±10^-8 ... ±10^8); a decrease raises ``ValueError`` naming the two sample
    points.  Continuity cannot be verified on a sample and is the caller's promise.  If
    ``lipschitz`` is given, the Lipschitz bound is verified on the sample too.

    Resolvent: the unique root of y + lam f(y) = x, bracketed by [x - lam f(x), x] (or the
    reverse) and located by Newton steps (forward-difference slope) safeguarded by the bracket and
    bisection, to |y - y*| <= tol·s -- certified by |y + lam f(y) - x| <= tol·s, since the slope of
    y + lam f(y) is >= 1 (``exact=False``, ``tol`` reported) -- where s = |x| + lam |f(0)| bounds
    |y| (J(lam f(0)) = 0 and J is nonexpansive) and |lam f(y)| = |x - y| <= 2 s, so the tolerance
    is relative and units-free: the resolvent of v -> c f(v/c) at c x is c times that of f at x to
    the same relative accuracy for any unit c (s = 0 means x = 0 = lam f(0), the root 0 at once).
    """

    exact_resolvent = False

    def __init__(self, f: Callable, sample: Sequence[float] | None = None, lipschitz: float | None = None,
                 tol: float = 1e-13, name: str | None = None):
        if not callable(f):
            raise ValueError("MonotoneFunction: f must be callable")
        if name is not None and not isinstance(name, str):
            raise ValueError(f"MonotoneFunction: name must be a string or None, got {type(name).__name__}")
        tol = real_number("MonotoneFunction: tol", tol, kind="a number in (0, 1)")
        if not (0 < tol < 1):
            raise ValueError(f"MonotoneFunction: tol must be in (0, 1), got {tol}")
        self.f = f
        self.resolvent_tol = tol
        with np.errstate(all="ignore"):
            self._f0 = float(self._eval(np.zeros(1))[0])    # f(0): the data's offset in the tolerance
        self.name = name or getattr(f, "__name__", "f")
        if sample is None:
            s = np.logspace(-8, 8, 161)
            grid = np.unique(np.concatenate([np.linspace(-10, 10, 4001), s, -s, [0.0]]))
        else:
            grid = np.unique(real_array("MonotoneFunction: sample", sample).ravel())
            if grid.size < 2 or not np.all(np.isfinite(grid)):
                raise ValueError("MonotoneFunction: sample must contain at least two finite points")
        with np.errstate(over="ignore", invalid="ignore"):
            vals = self._eval(grid)
        if sample is None:  # drop default sample points where f overflows far out (e.g. exp)
            keep = np.isfinite(vals) | (np.abs(grid) <= 10) | np.isnan(vals)
            grid, vals = grid[keep], vals[keep]
        if not np.all(np.isfinite(vals)):
            i = int(np.argmax(~np.isfinite(vals)))
            raise ValueError(f"MonotoneFunction: f must be finite on R, but f({grid[i]}) = {vals[i]}")
        d = np.diff(vals)
        slack = 16 * _EPS * (np.abs(vals[:-1]) + np.abs(vals[1:]))
        bad = d < -slack
        if np.any(bad):
            cand = np.flatnonzero(bad)
            i = int(cand[np.argmin(np.abs(grid[cand]) + np.abs(grid[cand + 1]))])  # the one nearest 0
            raise ValueError(f"MonotoneFunction: f is not nondecreasing: f decreases between v={grid[i]:.6g} "
                             f"and v={grid[i + 1]:.6g} (f = {vals[i]:.6g} > {vals[i + 1]:.6g})")
        if lipschitz is not None:
            L = real_number("MonotoneFunction: lipschitz", lipschitz, kind="a number > 0")
            if not np.isfinite(L) or L <= 0:
                raise ValueError(f"MonotoneFunction: lipschitz must be finite and > 0, got {lipschitz}")
            ratio = d / np.diff(grid)
            badL = ratio > L * (1 + 1e-9) + slack / np.diff(grid)
            if np.any(badL):
                i = int(np.argmax(badL))
                raise ValueError(f"MonotoneFunction: lipschitz={L} violated between v={grid[i]:.6g} and "
                                 f"v={grid[i + 1]:.6g} (slope {ratio[i]:.6g})")
            self.lipschitz = L
        else:
            self.lipschitz = None

    def _eval(self, v) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        try:
            out = np.asarray(self.f(v), dtype=float)
            if out.shape != v.shape:
                raise ValueError
        except Exception:
            out = np.vectorize(lambda t: float(self.f(float(t))), otypes=[float])(v)
        return out

    def _bounds(self, v):
        fv = self._eval(v)
        if not np.all(np.isfinite(fv)):
            raise ValueError(f"MonotoneFunction {self.name}: f is not finite at some argument")
        return fv, fv

    def _resolvent(self, x, lam):
        x = np.asarray(x, dtype=float)
        xb, lb = np.broadcast_arrays(x, np.asarray(lam, dtype=float))
        shape = xb.shape
        xf, lf = xb.ravel().copy(), lb.ravel().copy()
        fx = self._eval(xf)
        if not np.all(np.isfinite(fx)):
            raise ValueError(f"MonotoneFunction {self.name}: f(x) not finite")
        other = xf - lf * fx
        a = np.minimum(xf, other)
        b = np.maximum(xf, other)

        what = f"MonotoneFunction({self.name}).resolvent"
        xtol = self.resolvent_tol * (np.abs(xf) + np.abs(lf * self._f0))   # relative: units-free
        ga, gb = a + lf * self._eval(a) - xf, b + lf * self._eval(b) - xf
        # a bracket end off by rounding (|g| <= xtol: already a root to tolerance, e.g. f(0) = 1e-17
        # for tiny x) is accepted; it is the better end and is done at once
        if np.any(ga > xtol) or np.any(gb < -xtol) or np.any(np.isnan(ga)) or np.any(np.isnan(gb)):
            raise ConvergenceError(f"{what}: root not bracketed (function not monotone or not finite)")
        v0 = np.where(np.abs(ga) <= np.abs(gb), a, b)

        def fun(y, idx):
            # slope by a forward difference, clamped to >= 1 (the slope of y + lam f(y)); the step
            # relative to the data's size s (units-free, > 0 wherever an entry is still iterated)
            gy = y + lf[idx] * self._eval(y) - xf[idx]
            h = 1e-7 * np.maximum(np.abs(y), xtol[idx] / self.resolvent_tol)
            h = np.where(h > 0, h, 1.0)      # s = 0: x = 0 = lam f(0), the root 0 is met at once
            gh = y + h + lf[idx] * self._eval(y + h) - xf[idx]
            return gy, np.maximum((gh - gy) / h, 1.0)

        y, _ = bracketed_roots(fun, a, b, v0, xtol, xtol, maxit=400, name=what)
        return y.reshape(shape)

    def inverse(self) -> ScalarLaw:
        """f^{-1} as a maximal monotone graph (image by bisection, resolvent by Moreau)."""
        return _InverseFunction(self)

    def _range(self):
        lo = float(self._eval(np.array([-1e300]))[0])
        hi = float(self._eval(np.array([1e300]))[0])
        return lo, hi

    def __repr__(self) -> str:
        return f"MonotoneFunction({self.name})"


class _InverseFunction(ScalarLaw):
    """The inverse graph of a MonotoneFunction: F^{-1}(y) = {v : f(v) = y} (an interval, empty if
    y is outside the range).  Image end points by bisection (to ``tol``); resolvent by Moreau.
    Floating-point caveat: an end of the range that f only approaches asymptotically but reaches
    in floating point (e.g. 2y/(k + hypot(k, 2y)) = 1.0 for y > 1e16) is reported as attained."""

    exact_resolvent = False

    def __init__(self, F: MonotoneFunction):
        self.F = F
        self.resolvent_tol = F.resolvent_tol
        self.name = f"{F.name}^-1"

    def _resolvent(self, x, lam):
        # Moreau: J_{lam F^-1}(x) = x - lam J_{F/lam}(x/lam)
        return x - lam * self.F._resolvent(x / lam, 1.0 / np.asarray(lam, dtype=float))

    def _edge(self, y, lower: bool):
        """lower: inf{v : f(v) >= y}; upper: sup{v : f(v) <= y}; NaN if y is outside the range.
        Vectorised bracket expansion (doubling) and bisection to ``tol``."""
        f = self.F._eval
        y = np.asarray(y, dtype=float)
        shape = y.shape
        y = y.ravel()
        a, b = -np.ones_like(y), np.ones_like(y)
        for _ in range(1100):  # 2^1024 overflows: the loop ends by then
            ma = (f(a) >= y) & (a > -1e300)
            mb = (f(b) <= y) & (b < 1e300)
            if not (ma.any() or mb.any()):
                break
            a = np.where(ma, 2 * a, a)
            b = np.where(mb, 2 * b, b)
        fa, fb = f(a), f(b)
        out = np.full(y.shape, np.nan)
        inside = (fa <= y) & (fb >= y)
        if lower:
            unb = inside & (fa >= y)  # f >= y as far as floats reach: the preimage is unbounded below
        else:
            unb = inside & (fb <= y)
        out[unb] = -np.inf if lower else np.inf
        idx = np.flatnonzero(inside & ~unb)
        A, B, Y = a[idx], b[idx], y[idx]
        for _ in range(2200):
            m = 0.5 * (A + B)
            act = (B - A > self.resolvent_tol * (1 + np.abs(m))) & (m != A) & (m != B)
            if not act.any():
                break
            fm = f(m[act])
            go_left = (fm >= Y[act]) if lower else (fm > Y[act])
            A[act] = np.where(go_left, A[act], m[act])
            B[act] = np.where(go_left, m[act], B[act])
        out[idx] = B if lower else A
        return out.reshape(shape)

    def _bounds(self, y):
        y = np.asarray(y, dtype=float)
        lo, hi = self._edge(y, True), self._edge(y, False)
        # y in the range iff some v has f(v) = y (continuity): check the located edge
        fv = self.F._eval(np.where(np.isnan(lo), 0.0, lo))
        miss = np.isnan(lo) | np.isnan(hi) | (np.abs(fv - y) > 1e-8 * (1 + np.abs(y)))
        lo2 = np.where(miss, np.nan, np.minimum(lo, hi))
        hi2 = np.where(miss, np.nan, np.maximum(lo, hi))
        return lo2, hi2

    def domain_interval(self):
        return self.F._range()

    def inverse(self) -> ScalarLaw:
        return self.F

    def __repr__(self) -> str:
        return f"MonotoneFunction({self.F.name}).inverse()"


class FunnelBarrier(ScalarLaw):
    """The funnel barrier F(e) = k e / (1 - e²) on (-1, 1), k > 0 (paper §4, the gain of (FC)).

    F is the derivative of the convex barrier φ(e) = -(k/2) log(1 - e²), hence maximal monotone
    with the open domain (-1, 1); F(e) is empty for |e| >= 1.  Resolvent: the unique root in
    (-1, 1) of y(1 - y²) + lam k y = x(1 - y²), found by Newton's method safeguarded by the
    bracket 0 <= |y| <= min(|x|, 1); the result always satisfies |y| < 1 (for huge |x| it is the
    largest float below 1 in magnitude).
    """

    _params = ("k",)  # scalar parameters: Nemytskii batches laws of this class

    exact_resolvent = False
    resolvent_tol = 8 * _EPS

    def __init__(self, k=1.0):
        self.k = law_parameter("FunnelBarrier", "k", k, "> 0")

    def _resolvent(self, x, lam):
        x = np.asarray(x, dtype=float)
        xb, lb = np.broadcast_arrays(x, np.asarray(lam, dtype=float))
        s = np.sign(xb)
        X = np.abs(xb).astype(float).ravel()
        c = (lb * self.k).astype(float).ravel()
        hi = np.minimum(X, 1.0)
        # start from the linearisation at 0, y (1 + c) = X, inside the bracket
        y0 = np.minimum(X / (1.0 + c), 0.5 * (1.0 + hi) * hi)

        def fun(yy, idx):
            # p(y) = (1 - y²)(y - X) + c y: increasing on [0, min(X, 1)], p(0) = -X <= 0 < p(min(X, 1))
            XX, cc = X[idx], c[idx]
            return ((1 - yy) * (1 + yy) * (yy - XX) + cc * yy,
                    -2 * yy * (yy - XX) + (1 - yy) * (1 + yy) + cc)

        y, _ = bracketed_roots(fun, np.zeros_like(X), hi, np.where(X > 0, y0, 0.0), 0.0, _TINY,
                               xtol=2 * _EPS, name="FunnelBarrier.resolvent")
        y = np.minimum(y.reshape(xb.shape), np.nextafter(1.0, 0.0))
        return (s * y).reshape(xb.shape)

    def conic_potential(self, B, cols, s, c):
        """phi(e) = -(k/2) [log(1 - e) + log(1 + e)]: two exponential cones (r, 1, 1 -+ e)."""
        m = cols.size
        kk = np.broadcast_to(np.asarray(self.k, float), cols.shape)
        r1 = B.new_vars(m)
        r2 = B.new_vars(m)
        B.lin(r1, -0.5 * c * kk)
        B.lin(r2, -0.5 * c * kk)
        rows, cols_, vals = [], [], []
        for j, (rr, sign) in enumerate(((r1, 1.0), (r2, -1.0))):
            base = 3 * np.arange(m) + 3 * m * j
            # cone vector (x, y, z) = b - A z:  x = r, y = 1, z = 1 - sign * s * e
            rows += [base, base + 2]
            cols_ += [rr, cols]
            vals += [-np.ones(m), sign * s]
        b = np.tile([0.0, 1.0, 1.0], 2 * m)
        B.rows_("exp", 6 * m, np.concatenate(rows), np.concatenate(cols_), np.concatenate(vals), b)

    def pieces(self):
        """One smooth piece f = k u / (1 - u²) on (-1, 1) (the Newton polish)."""
        return [(2, float(self.k), 0.0, -1.0, 1.0)]

    def _bounds(self, v):
        inside = np.abs(v) < 1
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(inside, barrier(v, self.k), np.nan)
        return f, f

    def scalar_resolver(self):
        """J_λ x on floats: the root of e + λk e/(1−e²) = x in (−1, 1) by :func:`barrier_equation`
        (ψ = 1, μ = λk), warm-started at ``v0``; the hook the funnel controller calls."""
        if self.size is not None:
            raise ValueError(f"FunnelBarrier has array parameters ({self.size} entries): its float resolver is per "
                             "entry, use law.entry(i).scalar_resolver()")
        k = self.k

        def funnel_barrier(x: float, lam: float, v0: float | None = None) -> float:
            return barrier_equation(1.0, lam * k, float(x), 0.0 if v0 is None else float(v0))[0]
        return funnel_barrier

    def domain_interval(self):
        return -1.0, 1.0

    def potential(self, v):
        """φ(e) = -(k/2) log(1 - e²), +inf for |e| >= 1."""
        v = np.asarray(v, dtype=float)
        inside = np.abs(v) < 1
        with np.errstate(divide="ignore", invalid="ignore"):
            p = np.where(inside, -0.5 * self.k * np.log1p(-np.where(inside, v * v, 0.0)), np.inf)
        return self._out(p, v)

    def inverse(self) -> ScalarLaw:
        """F^{-1}(y) = 2y / (k + sqrt(k² + 4y²)) (the root of y e² + k e - y = 0 in (-1, 1))."""
        k = self.k
        return MonotoneFunction(lambda y: 2 * y / (k + np.hypot(k, 2 * y)), lipschitz=1.0 / k,
                                name=f"FunnelBarrier({k})^-1")

    def __repr__(self) -> str:
        return f"FunnelBarrier(k={self.k})"
