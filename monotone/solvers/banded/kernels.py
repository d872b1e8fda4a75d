r"""Compiled O(N) passes of the banded semismooth Newton (:mod:`monotone.solvers.banded`) for a
tridiagonal H̃ = tridiag(e, d, e): each function is one pass over the arrays (numba), where the
numpy form of the same formula takes three to six passes with temporaries.  The algorithm lives
in :class:`monotone.solvers.banded.BandedInclusion`; these are its vector operations, nothing more:

* :func:`fb_point`      z = u − Γ(H̃u − b)                 (the forward step of T(u), module (R))
* :func:`fb_line`       u_t = u + t d and z at u_t           (a line-search trial point)
* :func:`residual`      R = u − p, returns Σ Γ⁻¹ R²           (‖R‖² in the metric Γ⁻¹)
* :func:`certificate`   e = A R = Γ⁻¹R − H̃R (= ∇E), returns (Σ (s e)²/w, max |s e|/H_jj)
* :func:`apply_A`       A d, returns Rᵀ A d
* :func:`direction`     the Newton direction: sticking rows d_i = −R_i, the others the LDLᵀ
                        solve of ((1 − P)/(PΓ) + H̃) restricted to them (factorisation kept in
                        ``piv``/``mul`` and reused when ``refactor`` is False)
* :func:`pwl_eval`      z, p = T(u) and R in one call for piecewise-linear laws given as tables
                        (their ``pieces()``), :func:`pwl_line` the same at u + t d, and
                        :func:`pwl_slopes` the slopes dT/dz
* :func:`ldl_factor`, :func:`ldl_solve`  the twisted LDLᵀ of H̃ (the law-free start, the
                        comparison box of :mod:`monotone.solvers.banded.chain`)
* :func:`bound_pass`    the certificate's residual bound Σ rr²/D for laws given as tables
                        (:mod:`monotone.solvers.banded.certificate`)
* :func:`rhs_stats`     b/s and the scales of the stopping tests; :func:`rows_above` the rows a
                        local pass has to cover; :func:`equal` whether the slopes changed

numba compiles them on first use and caches the machine code next to this file
(``cache=True``); importing this module costs the numba import (~0.3 s), so
:mod:`monotone.solvers.banded` imports it only when a tridiagonal inclusion is built.
"""
from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["fb_point", "fb_line", "residual", "certificate", "apply_A", "direction", "ldl_factor", "ldl_solve",
           "pwl_eval", "pwl_laws", "pwl_line", "pwl_slopes", "rhs_stats", "rows_above", "equal", "bound_pass"]

_OPTS = dict(cache=True, nogil=True, boundscheck=False)
_FAST = dict(_OPTS, fastmath={"reassoc", "nsz", "contract"})
"""For the passes with a sum: reassociation lets the sum use several accumulators (SIMD) instead
of one chain of dependent additions, which made a pass over 1e5 entries latency-bound (~0.1 ms);
the result differs from the sequential sum by rounding only.  No flag that assumes finite values:
the passes must see a NaN."""


def _kernel(sig, fast: bool = False):
    """A kernel compiled eagerly for C-contiguous float64 vectors (at the first import, or loaded
    from numba's cache): no compilation ever happens inside a timed step."""
    return nb.njit(sig, **(_FAST if fast else _OPTS))


_v = nb.float64[::1]


@_kernel(nb.void(_v, _v, _v, _v, _v, _v))
def fb_point(d, e, u, b, gam, z):
    """z = u − Γ(H̃u − b)."""
    n = u.size
    if n == 1:
        z[0] = u[0] - gam[0] * (d[0] * u[0] - b[0])
        return
    z[0] = u[0] - gam[0] * (d[0] * u[0] + e[0] * u[1] - b[0])
    for i in range(1, n - 1):
        z[i] = u[i] - gam[i] * (e[i - 1] * u[i - 1] + d[i] * u[i] + e[i] * u[i + 1] - b[i])
    z[n - 1] = u[n - 1] - gam[n - 1] * (e[n - 2] * u[n - 2] + d[n - 1] * u[n - 1] - b[n - 1])


@_kernel(nb.void(_v, _v, _v, _v, nb.float64, _v, _v, _v, _v))
def fb_line(d, e, u, dd, t, b, gam, ut, z):
    """u_t = u + t·dd, z = u_t − Γ(H̃u_t − b)."""
    for i in range(u.size):
        ut[i] = u[i] + t * dd[i]
    fb_point(d, e, ut, b, gam, z)


@_kernel(nb.float64(_v, _v, _v, _v), fast=True)
def residual(u, p, ginv, R):
    """R = u − p; returns Σ Γ⁻¹_i R_i²."""
    acc = 0.0
    for i in range(u.size):
        r = u[i] - p[i]
        R[i] = r
        acc += ginv[i] * r * r
    return acc


@_kernel(nb.types.UniTuple(nb.float64, 2)(_v, _v, _v, _v, _v, _v), fast=True)
def certificate(a0, e, R, cw, sr, out):
    """out = A R = (Γ⁻¹ − H̃)R (a0 = Γ⁻¹ − diag H̃, the diagonal of A); returns (Σ cw (A R)²,
    max |A R|·sr) (cw = s²/w, sr = s/H_jj; sr empty: 0)."""
    n = R.size
    if n == 1:
        v = a0[0] * R[0]
        out[0] = v
        return cw[0] * v * v, (abs(v) * sr[0] if sr.size == n else 0.0)
    v = a0[0] * R[0] - e[0] * R[1]
    out[0] = v
    acc = cw[0] * v * v
    for i in range(1, n - 1):
        v = a0[i] * R[i] - (e[i - 1] * R[i - 1] + e[i] * R[i + 1])
        out[i] = v
        acc += cw[i] * v * v
    v = a0[n - 1] * R[n - 1] - e[n - 2] * R[n - 2]
    out[n - 1] = v
    acc += cw[n - 1] * v * v
    worst = 0.0
    if sr.size == n:                  # a separate pass: the sum does not depend on ``sr``
        for i in range(n):
            worst = max(worst, abs(out[i]) * sr[i])
    return acc, worst


@_kernel(nb.float64(_v, _v, _v, _v, _v), fast=True)
def apply_A(a0, e, dd, R, out):
    """out = A dd = (Γ⁻¹ − H̃)dd (a0 its diagonal); returns Rᵀ out."""
    n = dd.size
    if n == 1:
        out[0] = a0[0] * dd[0]
        return R[0] * out[0]
    out[0] = a0[0] * dd[0] - e[0] * dd[1]
    acc = R[0] * out[0]
    for i in range(1, n - 1):
        v = a0[i] * dd[i] - (e[i - 1] * dd[i - 1] + e[i] * dd[i + 1])
        out[i] = v
        acc += R[i] * v
    out[n - 1] = a0[n - 1] * dd[n - 1] - e[n - 2] * dd[n - 2]
    return acc + R[n - 1] * out[n - 1]


# Tridiagonal solves: twisted LDLᵀ.  Rows 0..k−1 are eliminated from the top and rows n−1..k+1
# from the bottom (k = n//2), the middle row k last.  The two eliminations are independent, so one
# loop carries two chains of dependent operations, which halves the latency that bounds a
# sequential tridiagonal solve.  Storage: piv = 1/pivots; mul_i = e_i·piv_i (the coupling to row
# i+1) for i < k, mul_i = e_{i−1}·piv_i (the coupling to row i−1) for i > k; mul_k = 0.
@_kernel(nb.boolean(_v, _v, _v, _v, _v, _v, _v, _v, nb.boolean))
def direction(P, R, gam, d, e, x, piv, mul, refactor):
    """The Newton direction x of (I − P(I − ΓH̃)) x = −R (P in [0, 1]; P <= 1e-14: a sticking
    row, x_i = −R_i, decoupled).  The other rows: ((1 − P)/(PΓ) + H̃) x = −R/(PΓ) minus the
    coupling to the sticking rows, by the twisted LDLᵀ above (``piv`` = 1/pivots, 0 on the sticking
    rows, ``mul`` = multipliers, 0 towards a sticking row; computed when ``refactor``, else
    reused: the caller guarantees P is unchanged).  Returns False if a pivot is not positive (the
    Newton matrix is not positive definite).  (Written out without helper functions: a helper
    called in these loops made them ten times slower.)"""
    n = R.size
    k = n // 2
    nb_ = n - 1 - k
    if refactor:
        mt = 0.0                  # the multiplier carried from the row above (top) / below (bottom)
        mb = 0.0
        for j in range(k):
            i = j
            if P[i] <= 1e-14:
                piv[i] = 0.0
                mt = 0.0
            else:
                dg = (1.0 - P[i]) / (P[i] * gam[i]) + d[i]
                if i > 0:
                    dg -= mt * e[i - 1]
                if not dg > 0.0:
                    return False
                pv = 1.0 / dg
                piv[i] = pv
                mt = e[i] * pv if P[i + 1] > 1e-14 else 0.0
            mul[i] = mt
            if j < nb_:
                i = n - 1 - j
                if P[i] <= 1e-14:
                    piv[i] = 0.0
                    mb = 0.0
                else:
                    dg = (1.0 - P[i]) / (P[i] * gam[i]) + d[i]
                    if i < n - 1:
                        dg -= mb * e[i]
                    if not dg > 0.0:
                        return False
                    pv = 1.0 / dg
                    piv[i] = pv
                    mb = e[i - 1] * pv if P[i - 1] > 1e-14 else 0.0
                mul[i] = mb
        mul[k] = 0.0
        if P[k] <= 1e-14:
            piv[k] = 0.0
        else:
            dg = (1.0 - P[k]) / (P[k] * gam[k]) + d[k]
            if k > 0:
                dg -= mul[k - 1] * e[k - 1]
            if k < n - 1:
                dg -= mul[k + 1] * e[k]
            if not dg > 0.0:
                return False
            piv[k] = 1.0 / dg
    # forward: the right-hand side −R_i/(P_iΓ_i) (−R_i on a sticking row), the coupling to sticking
    # neighbours (x_j = −R_j there) moved over, eliminated; the chains carried in registers
    yt = 0.0
    yb = 0.0
    for j in range(k):
        i = j
        if piv[i] == 0.0:
            yt = -R[i]
        else:
            r = -R[i] / (P[i] * gam[i])
            if i > 0:
                r += e[i - 1] * R[i - 1] if piv[i - 1] == 0.0 else -mul[i - 1] * yt
            if piv[i + 1] == 0.0:
                r += e[i] * R[i + 1]
            yt = r
        x[i] = yt
        if j < nb_:
            i = n - 1 - j
            if piv[i] == 0.0:
                yb = -R[i]
            else:
                r = -R[i] / (P[i] * gam[i])
                if i < n - 1:
                    r += e[i] * R[i + 1] if piv[i + 1] == 0.0 else -mul[i + 1] * yb
                if piv[i - 1] == 0.0:
                    r += e[i - 1] * R[i - 1]
                yb = r
            x[i] = yb
    if piv[k] == 0.0:
        r = -R[k]
    else:
        r = -R[k] / (P[k] * gam[k])
        if k > 0:
            r += e[k - 1] * R[k - 1] if piv[k - 1] == 0.0 else -mul[k - 1] * x[k - 1]
        if k < n - 1:
            r += e[k] * R[k + 1] if piv[k + 1] == 0.0 else -mul[k + 1] * x[k + 1]
        r *= piv[k]
    x[k] = r
    # backward, from the middle outwards (a sticking row keeps x_i = −R_i; the multiplier of its
    # neighbour towards it is 0)
    xt = r
    xb = r
    for m in range(1, max(k, nb_) + 1):
        i = k - m
        if i >= 0:
            xt = x[i] if piv[i] == 0.0 else x[i] * piv[i] - mul[i] * xt
            x[i] = xt
        i = k + m
        if i < n:
            xb = x[i] if piv[i] == 0.0 else x[i] * piv[i] - mul[i] * xb
            x[i] = xb
    return True


@_kernel(nb.void(_v, _v, _v, _v))
def ldl_factor(d, e, piv, mul):
    """The twisted LDLᵀ (above) of the SPD tridiagonal (d, e): piv = 1/pivots, mul = multipliers."""
    n = d.size
    k = n // 2
    nb_ = n - 1 - k
    mt = 0.0
    mb = 0.0
    for j in range(k):
        pt = 1.0 / (d[j] - (mt * e[j - 1] if j > 0 else 0.0))
        piv[j] = pt
        mt = e[j] * pt
        mul[j] = mt
        if j < nb_:
            i = n - 1 - j
            pb = 1.0 / (d[i] - (mb * e[i] if i < n - 1 else 0.0))
            piv[i] = pb
            mb = e[i - 1] * pb
            mul[i] = mb
    dg = d[k]
    if k > 0:
        dg -= mul[k - 1] * e[k - 1]
    if k < n - 1:
        dg -= mul[k + 1] * e[k]
    piv[k] = 1.0 / dg
    mul[k] = 0.0


@_kernel(nb.void(_v, _v, _v, _v))
def ldl_solve(piv, mul, b, x):
    """x = (LDLᵀ)⁻¹ b with the twisted factors of :func:`ldl_factor` (chains carried in registers)."""
    n = b.size
    k = n // 2
    nb_ = n - 1 - k
    yt = 0.0
    yb = 0.0
    for j in range(k):
        yt = b[j] - (mul[j - 1] * yt if j > 0 else 0.0)
        x[j] = yt
        if j < nb_:
            i = n - 1 - j
            yb = b[i] - (mul[i + 1] * yb if i < n - 1 else 0.0)
            x[i] = yb
    r = b[k]
    if k > 0:
        r -= mul[k - 1] * x[k - 1]
    if k < n - 1:
        r -= mul[k + 1] * x[k + 1]
    r *= piv[k]
    x[k] = r
    xt = r
    xb = r
    for m in range(1, max(k, nb_) + 1):
        i = k - m
        if i >= 0:
            xt = x[i] * piv[i] - mul[i] * xt
            x[i] = xt
        i = k + m
        if i < n:
            xb = x[i] * piv[i] - mul[i] * xb
            x[i] = xb


# Piecewise-linear laws as tables (:func:`monotone.solvers.banded.tables.resolvent_tables`): the resolvent J_{μF} of a monotone
# piecewise-linear graph F with kinks u_0 < ... < u_{K−1} (values [f_lo, f_hi] at the kinks) is flat,
# = u_k, on [zlo_k, zhi_k] = u_k + μ[f_lo_k, f_hi_k], and affine with slope a_k = 1/(1 + μ q_k) between
# (q_k the graph's slopes, left of u_0 ... right of u_{K−1}).  The entries come in groups (one law
# and one μ each), contiguous runs [cut_g, cut_{g+1}); group g has the kinks at tu[off_g:off_{g+1}]
# and the slopes at ta[aoff_g:aoff_{g+1}]: one table for the run (kn_g = 0), or, for a law with
# array parameters, one table of kn_g kinks per entry.  Each group is processed on
# views indexed from 0: numba then knows the indices are non-negative and vectorises (an index
# range starting at a variable made the same loop four times slower).
def _pwl_run(each: bool):
    """The pass p = J(z), R = u − p over one group, returning Σ Γ⁻¹R², compiled for one table for
    the group (``each`` False: the kinks tu[0:K], the slopes ta[0:K+1]) or one table per entry (a
    law with array parameters: entry i has the kinks tu[iK:(i+1)K] and the slopes
    ta[i(K+1):(i+1)(K+1)]).  ``each`` is a constant of the compiled code (a closure variable), so
    the shared table's offsets fold to 0 and its loads leave the loop."""

    @nb.njit(**_FAST)
    def run(z, p, R, u, ginv, K, tu, tzlo, tzhi, ta):
        acc = 0.0
        if K == 1:                    # Coulomb, relays: one kink, branch-free
            zl, zh, uk, al, ar = tzlo[0], tzhi[0], tu[0], ta[0], ta[1]
            for i in range(z.size):
                if each:
                    zl, zh, uk, al, ar = tzlo[i], tzhi[i], tu[i], ta[2 * i], ta[2 * i + 1]
                zi = z[i]
                a = zi - zl
                b = zi - zh
                pi = uk + al * (a if a < 0.0 else 0.0) + ar * (b if b > 0.0 else 0.0)
                p[i] = pi
                r = u[i] - pi
                R[i] = r
                acc += ginv[i] * r * r
            return acc
        for i in range(z.size):
            zi = z[i]
            o = i * K if each else 0
            s = i * (K + 1) if each else 0
            k = 0
            while k < K and zi > tzhi[o + k]:
                k += 1
            if k < K and zi >= tzlo[o + k]:
                pi = tu[o + k]        # on the flat part of kink k: exactly the kink
            elif k == 0:
                pi = tu[o] + (zi - tzlo[o]) * ta[s]
            else:
                pi = tu[o + k - 1] + (zi - tzhi[o + k - 1]) * ta[s + k]
            p[i] = pi
            r = u[i] - pi
            R[i] = r
            acc += ginv[i] * r * r
        return acc

    return run


_pwl_group, _pwl_entries = _pwl_run(False), _pwl_run(True)


_vi = nb.int64[::1]


@_kernel(nb.float64(_v, _v, _v, _vi, _vi, _vi, _vi, _v, _v, _v, _v, _v, _v), fast=True)
def pwl_laws(z, u, ginv, cut, off, aoff, kn, tu, tzlo, tzhi, ta, p, R):
    """p = the tabled resolvents at z, R = u − p; returns Σ Γ⁻¹R² (the law half of
    :func:`pwl_eval`; :mod:`monotone.solvers.banded.wide` adds it to its band's forward step).
    Run g: entries cut[g]..cut[g+1]−1, kinks tu[off[g]:off[g+1]], slopes ta from aoff[g]; one
    table for the run (kn[g] = 0) or one of kn[g] kinks per entry (a law with array parameters)."""
    acc = 0.0
    for g in range(cut.size - 1):
        lo, hi, a0, a1, s0, s1 = cut[g], cut[g + 1], off[g], off[g + 1], aoff[g], aoff[g + 1]
        if kn[g] == 0:
            acc += _pwl_group(z[lo:hi], p[lo:hi], R[lo:hi], u[lo:hi], ginv[lo:hi], a1 - a0, tu[a0:a1], tzlo[a0:a1],
                              tzhi[a0:a1], ta[s0:s1])
        else:
            acc += _pwl_entries(z[lo:hi], p[lo:hi], R[lo:hi], u[lo:hi], ginv[lo:hi], kn[g], tu[a0:a1], tzlo[a0:a1],
                                tzhi[a0:a1], ta[s0:s1])
    return acc


@_kernel(nb.float64(_v, _v, _v, _v, _v, _v, _vi, _vi, _vi, _vi, _v, _v, _v, _v, _v, _v, _v), fast=True)
def pwl_eval(d, e, u, b, gam, ginv, cut, off, aoff, kn, tu, tzlo, tzhi, ta, z, p, R):
    """z = u − Γ(H̃u − b), then :func:`pwl_laws`: p = T(u) = the tabled resolvents at z, R = u − p;
    returns Σ Γ⁻¹R²."""
    fb_point(d, e, u, b, gam, z)
    return pwl_laws(z, u, ginv, cut, off, aoff, kn, tu, tzlo, tzhi, ta, p, R)


@_kernel(nb.float64(_v, _v, _v, _v, nb.float64, _v, _v, _v, _vi, _vi, _vi, _vi, _v, _v, _v, _v, _v, _v, _v, _v),
         fast=True)
def pwl_line(d, e, u, dd, t, b, gam, ginv, cut, off, aoff, kn, tu, tzlo, tzhi, ta, ut, z, p, R):
    """u_t = u + t·dd, then :func:`pwl_eval` at u_t."""
    for i in range(u.size):
        ut[i] = u[i] + t * dd[i]
    return pwl_eval(d, e, ut, b, gam, ginv, cut, off, aoff, kn, tu, tzlo, tzhi, ta, z, p, R)


def _pwl_run_slopes(each: bool):
    """P = dJ/dz over one group, the tables and ``each`` as in :func:`_pwl_run` (``tP`` the slopes)."""

    @nb.njit(**_OPTS)
    def run(z, K, tzlo, tzhi, tP, P):
        if K == 1:
            zl, zh, pl, pr = tzlo[0], tzhi[0], tP[0], tP[1]
            for i in range(z.size):
                if each:
                    zl, zh, pl, pr = tzlo[i], tzhi[i], tP[2 * i], tP[2 * i + 1]
                zi = z[i]
                P[i] = pl if zi < zl else (pr if zi > zh else 0.0)
            return
        for i in range(z.size):
            zi = z[i]
            o = i * K if each else 0
            k = 0
            while k < K and zi > tzhi[o + k]:
                k += 1
            P[i] = 0.0 if (k < K and zi >= tzlo[o + k]) else tP[(i * (K + 1) if each else 0) + k]

    return run


_pwl_group_slopes, _pwl_entries_slopes = _pwl_run_slopes(False), _pwl_run_slopes(True)


@_kernel(nb.void(_v, _vi, _vi, _vi, _vi, _v, _v, _v, _v))
def pwl_slopes(z, cut, off, aoff, kn, tzlo, tzhi, tP, P):
    """P = dJ/dz at z for the tabled resolvents: 0 on a flat part (sticking), else the piece's
    slope a_k (``tP``: the slopes as the caller quantised them); runs as in :func:`pwl_eval`."""
    for g in range(cut.size - 1):
        lo, hi, a0, a1, s0, s1 = cut[g], cut[g + 1], off[g], off[g + 1], aoff[g], aoff[g + 1]
        if kn[g] == 0:
            _pwl_group_slopes(z[lo:hi], a1 - a0, tzlo[a0:a1], tzhi[a0:a1], tP[s0:s1], P[lo:hi])
        else:
            _pwl_entries_slopes(z[lo:hi], kn[g], tzlo[a0:a1], tzhi[a0:a1], tP[s0:s1], P[lo:hi])


@_kernel(nb.types.Tuple((nb.boolean, nb.float64, nb.float64))(_v, _v, _v, _v, _v), fast=True)
def rhs_stats(b, sinv, winv, hdinv, bu):
    """bu = b/s (``sinv`` = 1/s); returns (b finite, Σ b²/w, max |b|/H_jj): the scales of the
    stopping tests."""
    acc = 0.0
    worst = 0.0
    ok = True
    for i in range(b.size):
        v = b[i]
        if not np.isfinite(v):
            ok = False
        bu[i] = v * sinv[i]
        acc += v * v * winv[i]
        worst = max(worst, abs(v) * hdinv[i])
    return ok, acc, worst


@_kernel(nb.boolean(_v, _v))
def equal(a, b):
    """a == b entry by entry (a NaN equals nothing), stopping at the first difference."""
    if a.size != b.size:
        return False
    for i in range(a.size):
        if a[i] != b[i]:
            return False
    return True


@_kernel(nb.int64(_v, _v, _v, nb.float64, nb.int64, nb.int64[::1]))
def rows_above(s, e, hdinv, thr, limit, idx):
    """The rows with |s_j e_j|/H_jj > thr (the rows a local pass has to cover) into ``idx``, in
    order; returns their number, or −1 as soon as it exceeds ``limit`` (then ``idx`` is partial)."""
    c = 0
    for i in range(e.size):
        if abs(s[i] * e[i]) * hdinv[i] > thr:
            if c >= limit:
                return -1
            idx[c] = i
            c += 1
    return c




_vv = nb.float64[::1]


@nb.njit(nb.float64(_vv, _vv, _vv, _vv, _vv, _vv, _vv, nb.int64[::1], nb.int64[::1], _vv, _vv, _vv, _vv, _vv,
                    nb.float64, _vv), **_OPTS)
def bound_pass(d, e, y, v, b, f, lamw, node, off, tu, tlo, thi, tq, dinv, g, rr_out):
    """Σ_j rr_j² / D_j of :func:`monotone.solvers.banded.certificate.error_bound` (its module docstring) for tridiagonal H = (d, e): the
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
