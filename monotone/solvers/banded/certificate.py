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
is one compiled pass (:func:`_bound_pass`: 0.8 ms less of issue 25's random two-block solve at 5e4
entries than the numpy passes), the intervals read from the tables, each entry enlarged as well by
the rounding of the table's piece evaluation, g λ w_i (|f_k| + |q| (|v_i| + |u_k|)).

Where some margin is not positive, the norm is ‖·‖_{H̃⁻¹} by one solve with the factorised H̃
(as the iteration's certificate; that solve's rounding is not bounded).  Where y lies outside the
domain of a law (an interval end of a normal cone rounded outward), no element of B(y) exists and
the bound is +inf: then :func:`error_bound` reports so.
"""
from __future__ import annotations

import math

import numba as nb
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
    """:func:`error_bound` in one compiled pass (:func:`_bound_pass`) for a tridiagonal H whose laws
    all have piecewise-linear tables (the chain method's, ``inc._chain``, without special entries:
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
    total = _bound_pass(inc._bands_y[0], inc._bands_y[1], np.ascontiguousarray(y, dtype=float), v,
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


_vv = nb.float64[::1]


@nb.njit(nb.float64(_vv, _vv, _vv, _vv, _vv, _vv, _vv, nb.int64[::1], nb.int64[::1], _vv, _vv, _vv, _vv, _vv,
                    nb.float64, _vv), cache=True, nogil=True, boundscheck=False)
def _bound_pass(d, e, y, v, b, f, lamw, node, off, tu, tlo, thi, tq, dinv, g, rr_out):
    """Σ_j rr_j² / D_j of :func:`error_bound` (module docstring) for tridiagonal H = (d, e): the
    selection f_j clipped into the interval F_j(v_j) of entry j's table (kinks u_k, values
    [f_lo,k, f_hi,k] on them, slopes q between: F = f_hi,k + q (v − u_k) right of kink k, f_lo,0 +
    q_0 (v − u_0) left of the first), the residual r = b − H y − λ w f̂ and each |r_j| enlarged
    by g (|b_j| + (|H||y|)_j + λ w_j (|f̂_j| + |f_k| + |q| (|v_j| + |u_k|))) -- the last term the
    rounding of the piece's evaluation, beside the law's own that g's k covers; +inf for a NaN.
    The enlarged |r_j| go to ``rr_out``; the sum is over them where ``dinv`` (1/D_j) is given
    (length n), else 0 (the caller takes the H̃⁻¹-norm)."""
    n = d.size
    total = 0.0
    use_d = dinv.size == n
    for j in range(n):
        vj = v[j]
        if vj != vj:
            return np.inf
        t = node[j]
        a0 = off[t]
        nk = off[t + 1] - a0
        q0 = a0 + t
        if nk == 1:                                # one kink (Coulomb, relays): selects, no branch
            u0 = tu[a0]
            fl = tlo[a0]
            fr = thi[a0]
            ql = tq[q0]
            qr = tq[q0 + 1]
            dv = vj - u0
            left = fl + ql * dv
            right = fr + qr * dv
            lo = left if dv < 0.0 else (right if dv > 0.0 else fl)
            hi = left if dv < 0.0 else (right if dv > 0.0 else fr)
            extra = max(abs(fl), abs(fr)) + max(abs(ql), abs(qr)) * (abs(vj) + abs(u0))
        else:
            k = 0
            while k < nk and tu[a0 + k] < vj:
                k += 1
            if k < nk and tu[a0 + k] == vj:            # on a kink: its interval
                lo = tlo[a0 + k]
                hi = thi[a0 + k]
                extra = max(abs(lo), abs(hi))
            elif k == 0:                               # left of the first kink
                base = tlo[a0]
                q = tq[q0]
                lo = base + q * (vj - tu[a0])
                hi = lo
                extra = abs(base) + abs(q) * (abs(vj) + abs(tu[a0]))
            else:                                      # right of kink k − 1
                base = thi[a0 + k - 1]
                q = tq[q0 + k]
                lo = base + q * (vj - tu[a0 + k - 1])
                hi = lo
                extra = abs(base) + abs(q) * (abs(vj) + abs(tu[a0 + k - 1]))
        fh = min(max(f[j], lo), hi)
        lf = lamw[j] * fh
        hy = d[j] * y[j]
        a = abs(d[j]) * abs(y[j])
        if j > 0:
            hy += e[j - 1] * y[j - 1]
            a += abs(e[j - 1]) * abs(y[j - 1])
        if j < n - 1:
            hy += e[j] * y[j + 1]
            a += abs(e[j]) * abs(y[j + 1])
        r = b[j] - lf - hy
        a += abs(b[j]) + abs(lf) + abs(lamw[j]) * extra
        rr = abs(r) + g * a
        rr_out[j] = rr
        if use_d:
            total += rr * rr * dinv[j]
        elif rr != rr or rr == np.inf:
            return np.inf
    return total
