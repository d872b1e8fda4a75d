r"""Compiled O(N) passes of the banded semismooth Newton (:mod:`monotone.banded`) for a
tridiagonal H̃ = tridiag(e, d, e): each function is one pass over the arrays (numba), where the
numpy form of the same formula takes three to six passes with temporaries.  The algorithm lives
in :class:`monotone.banded.BandedInclusion`; these are its vector operations, nothing more:

* :func:`fb_point`      z = u − Γ(H̃u − b)                 (the forward step of T(u), module (R))
* :func:`fb_line`       u_t = u + t d and z at u_t           (a line-search trial point)
* :func:`residual`      R = u − p, returns Σ Γ⁻¹ R²           (‖R‖² in the metric Γ⁻¹)
* :func:`certificate`   e = Γ⁻¹R − H̃R (∇E = A R), returns (Σ (s e)²/w, max |s e|·rows)
* :func:`apply_A`       A d = Γ⁻¹d − H̃d, returns Rᵀ A d
* :func:`direction`     the Newton direction: sticking rows d_i = −R_i, the others the LDLᵀ
                        solve of ((1 − P)/(PΓ) + H̃) restricted to them (factorisation kept in
                        ``piv``/``mul`` and reused when ``refactor`` is False)

numba compiles them on first use and caches the machine code next to this file
(``cache=True``); importing this module costs the numba import (~0.3 s), so
:mod:`monotone.banded` imports it only when a tridiagonal inclusion is built.
"""
from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["fb_point", "fb_line", "residual", "certificate", "apply_A", "direction"]

_OPTS = dict(cache=True, nogil=True, boundscheck=False)
_jit = nb.njit(**_OPTS)          # helpers: compiled into the kernels that call them


def _kernel(sig):
    """A kernel compiled eagerly for C-contiguous float64 vectors (at the first import, or loaded
    from numba's cache): no compilation ever happens inside a timed step."""
    return nb.njit(sig, **_OPTS)


_v = nb.float64[::1]


@_jit
def _Hv(d, e, v, out):
    """out = H̃v (boundary rows peeled off, so that the loop has no branches)."""
    n = v.size
    if n == 1:
        out[0] = d[0] * v[0]
        return
    out[0] = d[0] * v[0] + e[0] * v[1]
    for i in range(1, n - 1):
        out[i] = e[i - 1] * v[i - 1] + d[i] * v[i] + e[i] * v[i + 1]
    out[n - 1] = e[n - 2] * v[n - 2] + d[n - 1] * v[n - 1]


@_kernel(nb.void(_v, _v, _v, _v, _v, _v))
def fb_point(d, e, u, b, gam, z):
    """z = u − Γ(H̃u − b)."""
    _Hv(d, e, u, z)
    for i in range(u.size):
        z[i] = u[i] - gam[i] * (z[i] - b[i])


@_kernel(nb.void(_v, _v, _v, _v, nb.float64, _v, _v, _v, _v))
def fb_line(d, e, u, dd, t, b, gam, ut, z):
    """u_t = u + t·dd, z = u_t − Γ(H̃u_t − b)."""
    for i in range(u.size):
        ut[i] = u[i] + t * dd[i]
    _Hv(d, e, ut, z)
    for i in range(u.size):
        z[i] = ut[i] - gam[i] * (z[i] - b[i])


@_kernel(nb.float64(_v, _v, _v, _v))
def residual(u, p, ginv, R):
    """R = u − p; returns Σ Γ⁻¹_i R_i²."""
    acc = 0.0
    for i in range(u.size):
        r = u[i] - p[i]
        R[i] = r
        acc += ginv[i] * r * r
    return acc


@_kernel(nb.types.UniTuple(nb.float64, 2)(_v, _v, _v, _v, _v, _v, _v, _v))
def certificate(d, e, R, ginv, s, winv, rows, out):
    """out = Γ⁻¹R − H̃R; returns (Σ (s out)²/w, max |s out|·rows) (rows: 1/H_jj or empty)."""
    n = R.size
    acc = 0.0
    worst = 0.0
    userows = rows.size == n
    _Hv(d, e, R, out)
    for i in range(n):
        v = ginv[i] * R[i] - out[i]
        out[i] = v
        sv = s[i] * v
        acc += sv * sv * winv[i]
        if userows:
            a = abs(sv) * rows[i]
            if a > worst:
                worst = a
    return acc, worst


@_kernel(nb.float64(_v, _v, _v, _v, _v, _v))
def apply_A(d, e, dd, ginv, R, out):
    """out = Γ⁻¹dd − H̃dd; returns Rᵀ out."""
    n = dd.size
    acc = 0.0
    _Hv(d, e, dd, out)
    for i in range(n):
        v = ginv[i] * dd[i] - out[i]
        out[i] = v
        acc += R[i] * v
    return acc


@_kernel(nb.boolean(_v, _v, _v, _v, _v, _v, _v, _v, nb.boolean))
def direction(P, R, gam, d, e, x, piv, mul, refactor):
    """The Newton direction x of (I − P(I − ΓH̃)) x = −R (P in [0, 1]; P <= 1e-14: a sticking
    row, x_i = −R_i, decoupled).  The other rows: ((1 − P)/(PΓ) + H̃) x = −R/(PΓ) minus the
    coupling to the sticking rows, by LDLᵀ (``piv`` = 1/pivots, ``mul`` = multipliers, computed
    when ``refactor``, else reused: the caller guarantees P is unchanged).  Returns False if a
    pivot is not positive (the Newton matrix is not positive definite)."""
    n = R.size
    if refactor:
        for i in range(n):
            if P[i] <= 1e-14:
                piv[i] = 0.0             # marks a sticking row
                if i < n - 1:
                    mul[i] = 0.0
                continue
            dg = (1.0 - P[i]) / (P[i] * gam[i]) + d[i]
            if i > 0 and P[i - 1] > 1e-14:
                dg -= mul[i - 1] * e[i - 1]
            if not dg > 0.0:
                return False
            piv[i] = 1.0 / dg
            if i < n - 1:
                mul[i] = e[i] * piv[i] if P[i + 1] > 1e-14 else 0.0
    # forward: y = L⁻¹ rhs (rhs with the sticking neighbours' coupling moved over)
    for i in range(n):
        if piv[i] == 0.0:
            x[i] = -R[i]
            continue
        r = -R[i] / (P[i] * gam[i])
        if i > 0:
            if piv[i - 1] == 0.0:
                r += e[i - 1] * R[i - 1]
            else:
                r -= mul[i - 1] * x[i - 1]
        if i < n - 1 and piv[i + 1] == 0.0:
            r += e[i] * R[i + 1]
        x[i] = r
    # backward: x = L⁻ᵀ D⁻¹ y
    for i in range(n - 1, -1, -1):
        if piv[i] == 0.0:
            continue
        v = x[i] * piv[i]
        if i < n - 1 and piv[i + 1] != 0.0:
            v -= mul[i] * x[i + 1]
        x[i] = v
    return True


@_kernel(nb.void(_v, _v, _v, _v))
def ldl_factor(d, e, piv, mul):
    """LDLᵀ of the SPD tridiagonal (d, e): piv = 1/pivots, mul = multipliers."""
    n = d.size
    dg = d[0]
    for i in range(n):
        if i > 0:
            dg = d[i] - mul[i - 1] * e[i - 1]
        piv[i] = 1.0 / dg
        if i < n - 1:
            mul[i] = e[i] * piv[i]


@_kernel(nb.void(_v, _v, _v, _v))
def ldl_solve(piv, mul, b, x):
    """x = (LDLᵀ)⁻¹ b with the factors of :func:`ldl_factor`."""
    n = b.size
    x[0] = b[0]
    for i in range(1, n):
        x[i] = b[i] - mul[i - 1] * x[i - 1]
    x[n - 1] *= piv[n - 1]
    for i in range(n - 2, -1, -1):
        x[i] = x[i] * piv[i] - mul[i] * x[i + 1]


@_kernel(nb.types.Tuple((nb.boolean, nb.float64, nb.float64))(_v, _v, _v, _v, _v))
def rhs_stats(b, s, winv, hdinv, bu):
    """bu = b/s; returns (b finite, Σ b²/w, max |b|/H_jj): the scales of the stopping tests."""
    ok = True
    acc = 0.0
    worst = 0.0
    for i in range(b.size):
        v = b[i]
        if not np.isfinite(v):
            ok = False
        bu[i] = v / s[i]
        acc += v * v * winv[i]
        a = abs(v) * hdinv[i]
        if a > worst:
            worst = a
    return ok, acc, worst


@_kernel(nb.int64(_v, _v, _v, nb.float64))
def count_above(s, e, hdinv, thr):
    """The number of rows with |s_j e_j|/H_jj > thr (the rows a local pass would have to cover)."""
    c = 0
    for i in range(e.size):
        if abs(s[i] * e[i]) * hdinv[i] > thr:
            c += 1
    return c
