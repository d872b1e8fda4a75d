r"""The a-posteriori error bound of a computed solution of the banded inclusion (issue 28).

For (R) of :mod:`monotone.solvers.banded.inclusion`, H y + λ W B(y) ∋ b with B(y)_i = F_i(s_i y_i),
H̃ = H − λ W diag(γ s) ≻ 0 and B̃ = B + γ s I monotone, let y be any vector and f̂ any element of
B(y).  Its residual r = b − H y − λ W f̂ makes y the exact solution of (R) with right-hand side
b − r, so for the exact solution y* and δ = y − y*

    H̃ δ + λ W (B̃(y) − B̃(y*)) ∋ −r   ⟹   ‖δ‖²_{H̃} ≤ −rᵀδ ≤ ‖r‖_{H̃⁻¹} ‖δ‖_{H̃},

i.e. ‖y − y*‖_{H̃} ≤ ‖r‖_{H̃⁻¹} ≤ ‖r‖_{D⁻¹}, with D the Gershgorin margins of H̃
(H̃ − D diagonally dominant with a nonnegative diagonal, so H̃ ⪰ D ≻ 0 when every margin is > 0).
This is what monotonicity gives; the iteration's own certificate (the residual e of the
forward-backward point) is the same bound in exact arithmetic, but computed in floating point
it can fall below the rounding error of the returned vector (measured: 13 of 20 random Coulomb
problems, the true error up to 2.3x the reported bound, one bound 0 with the error 7e-17).

So the bound here is evaluated so that rounding cannot make it too small:

* f̂ is the selection of the solve clipped to the law's own interval [inf F_i, sup F_i] at s_i y_i
  (``ScalarLaw.bounds``): an element of B(y), whatever rounding did to the selection;
* r is computed in floating point, and each |r_i| is enlarged by the standard bound on the error
  of that evaluation, γ_k (|b_i| + Σ_j |H_ij||y_j| + λ w_i |f̂_i|), γ_k = k u/(1 − k u), u the unit
  roundoff, k = 2m + 8 for half-bandwidth m (the 2m + 1 products of the row of H, the product
  λ w_i f̂_i, the sums, and a few ulps for the law's own evaluation of its interval ends);
* the norm ‖·‖_{D⁻¹} is enlarged by its own relative rounding (n + 4) u.

For a tridiagonal H whose laws all have piecewise-linear tables (the chain method's), the residual
is one compiled pass (:func:`monotone.solvers.banded.kernels.bound_pass`, imported on first use:
0.8 ms less of issue 25's random two-block solve at 5e4 entries than the numpy passes), the intervals read from the tables, each entry enlarged as well by
the rounding of the table's piece evaluation, g λ w_i (|f_k| + |q| (|v_i| + |u_k|)).

Where some margin is not positive, the norm is ‖·‖_{H̃⁻¹} by one solve with the factorised H̃
(as the iteration's certificate; that solve's rounding is not bounded).  Where y lies outside the
domain of a law (an interval end of a normal cone rounded outward), no element of B(y) exists and
the bound is +inf: then :func:`error_bound` reports so.
"""
from __future__ import annotations

import math

import numpy as np

from .local import as_slice
from .matrices import matvec
from monotone.operators.spaces import dot

__all__ = ["error_bound"]

_U = np.finfo(float).eps / 2.0          # unit roundoff


def error_bound(inc, b: np.ndarray, y: np.ndarray, f: np.ndarray, u: np.ndarray | None = None) -> float:
    """A bound on ‖y − y*‖_{H̃} for the vector ``y`` (the variables of (R)) with the selection ``f``
    of B(y) (``λ W f ≈ b − H y``), for the :class:`~monotone.solvers.banded.BandedInclusion` ``inc``
    (module docstring: the residual of an exact element of B(y), its rounding error bounded).
    ``u``: the law variables the solve worked in (y = u/s rounded): the selection is that of the
    point u/s, whose kinks (a normal cone's ends) u holds exactly where s y may round off them; the
    rounding of y = u/s (one ulp, ‖y − u/s‖_{H̃} <= u_r √(max row sum of |H̃|) ‖y‖) is added.
    +inf when the point is outside the domain of B."""
    bands = inc._bands_y
    chain = getattr(inc, "_chain", None)
    if chain is not None and len(bands) == 2 and getattr(inc, "_spec_idx", np.zeros(1)).size == 0:
        return _tridiagonal_bound(inc, chain, b, y, f, u)
    cache = getattr(inc, "_certificate_cache", None)
    if cache is None:                                  # per inclusion: |H|'s bands, λW, the batches as slices
        abs_bands = [np.abs(e) for e in bands]
        cache = inc._certificate_cache = (abs_bands, inc.lam * inc.w, [(law, as_slice(idx)) for law, idx in inc._batches],
                                          math.sqrt(float(np.max(matvec(abs_bands, np.ones(inc.n))))))
    abs_bands, lamw, batches, sqrt_rows = cache
    ulp = 0.0
    if u is not None and not inc._unit_scale:
        v = u
        # (dᵀH̃d <= dᵀHd <= max row sum of |H| · ‖d‖²: H̃ = H − λW diag(γ s), γ >= 0)
        ulp = _U * sqrt_rows * math.sqrt(dot(y, y))
    else:
        v = y if inc._unit_scale else inc.s * y
    fh = np.array(f, dtype=float, copy=True)
    for law, idx in batches:
        lo, hi = law._bounds(v[idx])                  # (ScalarLaw.bounds without its wrappers)
        if np.isnan(np.sum(lo)) or np.isnan(np.sum(hi)):   # (±inf ends are fine; NaN: y outside the domain)
            return math.inf
        fh[idx] = np.minimum(np.maximum(fh[idx], lo), hi)
    # (b is finite with ‖b‖² finite, checked by the solve; y and f̂ come from it)
    lf = lamw * fh
    r = b - lf
    r -= matvec(bands, y)
    a = matvec(abs_bands, np.abs(y))
    a += np.abs(b)
    a += np.abs(lf)
    k = 2 * (len(bands) - 1) + 9                       # (+1: y in place of u/s in H y)
    rr = np.abs(r, out=r)
    rr += (k * _U / (1.0 - k * _U)) * a
    n = y.size
    if inc._cert_dinv is not None:
        total = dot(rr * rr, inc._cert_dinv)
        return math.sqrt(total) * (1.0 + (n + 4) * _U) + ulp if math.isfinite(total) else math.inf
    if not np.all(np.isfinite(rr)):
        return math.inf
    ru = rr / inc.s                                   # in the law variables u = s y: H̃_u = S⁻¹H̃S⁻¹
    x = inc._free_solve(ru)
    return math.sqrt(max(dot(ru, x), 0.0)) * (1.0 + (n + 4) * _U) + ulp


def _tridiagonal_bound(inc, chain, b, y, f, u) -> float:
    """:func:`error_bound` in one compiled pass (:func:`~monotone.solvers.banded.kernels.bound_pass`)
    for a tridiagonal H whose laws all have piecewise-linear tables (the chain method's, ``inc._chain``, without special entries:
    the intervals F_j(v) read from them)."""
    node, off, tu, tlo, thi, tq, _ = chain
    ulp = 0.0
    if u is not None and not inc._unit_scale:
        v = np.ascontiguousarray(u, dtype=float)
        rows = getattr(inc, "_cert_sqrt_rows", None)
        if rows is None:                          # √(max row sum of |H|), as error_bound's
            rows = inc._cert_sqrt_rows = math.sqrt(float(np.max(np.abs(inc._bands_y[0])
                                                                + _pad(np.abs(inc._bands_y[1])))))
        ulp = _U * rows * math.sqrt(dot(y, y))
    else:
        v = np.ascontiguousarray(y if inc._unit_scale else inc.s * y, dtype=float)
    lamw = getattr(inc, "_lamw", None)
    if lamw is None:
        lamw = inc._lamw = inc.lam * inc.w
    dinv = inc._cert_dinv
    rr = np.empty(y.size)
    from .kernels import bound_pass                  # numba: imported when first needed, not by import monotone
    total = bound_pass(inc._bands_y[0], inc._bands_y[1], np.ascontiguousarray(y, dtype=float), v,
                        np.ascontiguousarray(b, dtype=float), np.ascontiguousarray(f, dtype=float), lamw,
                        node, off, tu, tlo, thi, tq, dinv if dinv is not None else np.empty(0),
                       11 * _U / (1.0 - 11 * _U), rr)
    if not math.isfinite(total):
        return math.inf
    n = y.size
    if dinv is not None:
        return math.sqrt(total) * (1.0 + (n + 4) * _U) + ulp
    ru = rr / inc.s                                   # as error_bound: one solve with the factorised H̃
    x = inc._free_solve(ru)
    return math.sqrt(max(dot(ru, x), 0.0)) * (1.0 + (n + 4) * _U) + ulp


def _pad(e: np.ndarray) -> np.ndarray:
    """The row sums of |off-diagonal| of a tridiagonal matrix from its off-diagonal e."""
    out = np.zeros(e.size + 1)
    out[:-1] += e
    out[1:] += e
    return out
