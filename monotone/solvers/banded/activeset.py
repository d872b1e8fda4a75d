r"""The active-set step of :class:`monotone.solvers.banded.BandedInclusion` (its module docstring,
"Active-set step"): for a tridiagonal H with piecewise-linear laws (tables) at every entry but at
most one *special* entry k (a law without a table, e.g. a Stribeck bit), the inclusion

    H_u u + C F(u) ∋ b_u    (law variables u = s y; H_u = S⁻¹HS⁻¹, C = diag(λ w / s), b_u = b / s)

is solved for a guessed *pattern* -- each tabled entry either pinned on a kink of its law (a stuck
node: u_j = u_kink) or on one open linear piece of it (F_j(u) = α + q u) -- by ONE twisted
Gaussian elimination towards k: the forward sweep 0..k−1 and the backward sweep n−1..k+1 leave
the scalar inclusion of entry k,

    P u_k + c_k F_k(u_k) ∋ B,   so   u_k = J_{(c_k/P) F_k}(B/P)                            (S)

(its exact scalar resolvent; for a tabled entry k the table's), then both substitutions give the
other entries.  P is the Schur complement at k of a principal submatrix of H_u + diag(c q) with
q >= 0, so P − c_kγ_k >= the Schur complement of H̃ = H_u − diag(cγ) ≻ 0 (removing variables and
adding a positive semidefinite diagonal can only raise it): (S) is uniquely solvable, and every
pivot of the sweeps is positive (principal submatrices of an SPD matrix).  No iteration on the
special entry: its nonlinearity (a Stribeck drop, a non-monotone law) is solved exactly inside the
elimination.

The pattern comes from the previous point (a time stepper's last step) and is updated by the
rule of semismooth Newton on u = J_{μF}(u + μ g), g = (b_u − H_u u)/c the implied force and
μ_j = c_j/(H_u)_jj (a primal-dual active-set step): entry j goes to the piece of J_{μ_jF_j}
that contains z_j = u_j + μ_j g_j.  A point is accepted only by its residual: with the selection
f_j ∈ F_j(u_j) nearest to g_j (the law evaluated at the u_j computed, not at the guessed piece),
the inclusion residual e = b_u − H_u u − C f is measured in every row; the caller's tolerance on it
is the proof (the error bound of :class:`BandedInclusion`, ‖s e‖_{H̃⁻¹}, applies to any point with
an exact selection).  When the pattern is right the residual is at rounding level, whatever the
guess was; when it is wrong the caller iterates or hands the point to the globally convergent
Newton method.

Laws: piecewise-linear graphs with one kink (the tables of
:func:`monotone.solvers.banded.tables.law_table` with K = 1: Coulomb with or without a viscous part,
relays, Zero), given per entry as arrays: the kink u*, the interval [f_lo, f_hi] of F(u*) and the
slopes q_l, q_r left and right of it, so F(u) = f_lo + q_l(u − u*) for u < u*, F(u*) = [f_lo, f_hi],
F(u) = f_hi + q_r(u − u*) for u > u*.  (Per-entry arrays, not the shared tables: a table read
after a store to the outputs made every entry of a pass wait, 10x slower.)  A pattern is an int64
per entry: 0 = the left piece, 1 = pinned on the kink, 2 = the right piece.  Compiled by numba
(cache), one pass per function.
"""
from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["classify", "sweep", "finish", "table_resolvent", "set_pattern"]

_OPTS = dict(cache=True, nogil=True, boundscheck=False)
_v = nb.float64[::1]
_i = nb.int64[::1]
_m = nb.float64[:, ::1]
KU, FLO, FHI, QL, QR, CI, MZ, C, WROW, WCERT = range(10)
"""The columns of the per-entry constants ``L`` (one row per entry, one memory stream for the
passes): the kink u*, f_lo, f_hi, the slopes q_l, q_r, 1/c, μ = c/H_jj, c, s/H_jj (the rows test)
and s²/D_jj (the certificate's weights; 0 where there is none)."""
_TINY = 1e-200
"""Values below this are set to 0 in the sweeps: far from a wave front the eliminated right-hand
sides and the solution decay geometrically into the subnormal range, where arithmetic is ~100x
slower (measured: 300 ns per entry and pass instead of ~5 on the benchmark string at 2e4 cells).
An absolute change of < 1e-200 in u, seen by the residual test like any other."""


@nb.njit(nb.float64(nb.float64, nb.float64, nb.float64, nb.float64, nb.float64, nb.float64, nb.float64),
         **_OPTS)
def table_resolvent(x, mu, ku, flo, fhi, ql, qr):
    """J_{μF}(x) of a one-kink law (flat = u* on [u* + μ f_lo, u* + μ f_hi], affine beside)."""
    if x < ku + mu * flo:
        return ku + (x - ku - mu * flo) / (1.0 + mu * ql)
    if x <= ku + mu * fhi:
        return ku
    return ku + (x - ku - mu * fhi) / (1.0 + mu * qr)


@nb.njit(inline="always", **_OPTS)
def _rows(j, st, d, L, dp, bp):
    """The row of entry j for pattern st: pinned, bp_j = u*_j; on a piece, the diagonal
    dp_j = d_j + c_j q and the shift bp_j = c_j α of the right-hand side (F = α + q u there)."""
    kj = L[j, KU]
    if st == 0:
        dp[j] = d[j] + L[j, C] * L[j, QL]
        bp[j] = L[j, C] * (L[j, FLO] - L[j, QL] * kj)
    elif st == 1:
        dp[j] = 0.0
        bp[j] = kj
    else:
        dp[j] = d[j] + L[j, C] * L[j, QR]
        bp[j] = L[j, C] * (L[j, FHI] - L[j, QR] * kj)


@nb.njit(nb.int64(_v, _v, _v, _v, _m, nb.int64, _i, _i, _v, _v), **_OPTS)
def classify(d, e, b, u, L, k, state, nchg, dp, bp):
    """The pattern at the point u by the z-rule (module docstring: the piece of J_{μF} containing
    z = u + μ g/c, g = b − H u, μ = c/H_jj) and its rows (:func:`_rows`), the entry k skipped;
    ``nchg`` reset to 0.  Returns the entries whose pattern changed, or −1 if u is not finite."""
    n = u.size
    changed = 0
    bad = False
    for j in range(n):
        uj = u[j]
        if not (uj - uj == 0.0):
            bad = True
        if j == k:
            continue
        g = b[j] - d[j] * uj
        if j > 0:
            g -= e[j - 1] * u[j - 1]
        if j < n - 1:
            g -= e[j] * u[j + 1]
        kj = L[j, KU]
        m = L[j, MZ]
        z = uj + g * m * L[j, CI]
        st = 0 if z < kj + m * L[j, FLO] else (1 if z <= kj + m * L[j, FHI] else 2)
        nchg[j] = 0
        _rows(j, st, d, L, dp, bp)
        if st != state[j]:
            changed += 1
            state[j] = st
    return -1 if bad else changed


@nb.njit(nb.types.UniTuple(nb.float64, 2)(_v, _v, _v, _i, nb.int64, _v, _v, _v, _v, _v), **_OPTS)
def sweep(d, e, b, state, k, dp, bp, ipiv, rho, u):
    """The twisted elimination towards entry k for the pattern ``state`` (its rows ``dp``, ``bp``:
    :func:`classify`): returns (P, B) of (S).  ``ipiv``/``rho``: the reciprocal pivots and
    transformed right-hand sides (ipiv = 0: pinned, its value set in ``u``).  The chains are
    carried in registers (one division per entry)."""
    n = d.size
    free = False
    ip = 0.0
    r = 0.0
    up = 0.0
    for j in range(k):                      # forward 0..k−1
        if state[j] == 1:
            ipiv[j] = 0.0
            up = bp[j]
            u[j] = up
            free = False
            continue
        p = dp[j]
        rj = b[j] - bp[j]
        if j > 0:
            ej = e[j - 1]
            if free:
                m = ej * ip
                p -= m * ej
                rj -= m * r
            else:
                rj -= ej * up
        ip = 1.0 / p
        r = 0.0 if abs(rj) < _TINY else rj
        ipiv[j] = ip
        rho[j] = r
        free = True
    P = d[k]
    B = b[k]
    if k > 0:
        if free:
            m = e[k - 1] * ip
            P -= m * e[k - 1]
            B -= m * r
        else:
            B -= e[k - 1] * up
    free = False
    for j in range(n - 1, k, -1):           # backward n−1..k+1
        if state[j] == 1:
            ipiv[j] = 0.0
            up = bp[j]
            u[j] = up
            free = False
            continue
        p = dp[j]
        rj = b[j] - bp[j]
        if j < n - 1:
            ej = e[j]
            if free:
                m = ej * ip
                p -= m * ej
                rj -= m * r
            else:
                rj -= ej * up
        ip = 1.0 / p
        r = 0.0 if abs(rj) < _TINY else rj
        ipiv[j] = ip
        rho[j] = r
        free = True
    if k < n - 1:
        if free:
            m = e[k] * ip
            P -= m * e[k]
            B -= m * r
        else:
            B -= e[k] * up
    return P, B


@nb.njit(nb.types.Tuple((nb.int64, nb.float64, nb.float64))(
    _v, _v, _v, _m, _i, _i, nb.int64, nb.float64, nb.float64, _v, _v, _v, _v, _v, _v, _v, _i), **_OPTS)
def finish(d, e, b, L, state, nchg, k, uk, fk, ipiv, rho, u, f, res, dp, bp, chg):
    """The substitutions from u_k (outwards), the selection f (f_k = ``fk`` given; NaN: entry k is
    tabled and selected from its law), the residual res = b − H u − C f (law rows), and the next
    pattern into ``state`` with its rows into ``dp``, ``bp`` (module docstring: an entry's first
    change by the z-rule, later ones through the kink; ``nchg`` counts them; the first ``chg.size``
    entries that changed are written to ``chg``).  The selection is F at the computed u_j itself
    (the point of F_j(u*) nearest to the implied force g_j/c_j where u_j = u*), not at the guessed
    piece.  Returns (entries whose pattern changed, max_j |s_j res_j|/H_jj, Σ_j (s_j res_j)²/D_jj)."""
    n = d.size
    u[k] = uk
    x = uk
    for j in range(k - 1, -1, -1):
        ip = ipiv[j]
        if ip > 0.0:
            x = (rho[j] - e[j] * x) * ip
            if abs(x) < _TINY:
                x = 0.0
            u[j] = x
        else:
            x = u[j]
    x = uk
    for j in range(k + 1, n):
        ip = ipiv[j]
        if ip > 0.0:
            x = (rho[j] - e[j - 1] * x) * ip
            if abs(x) < _TINY:
                x = 0.0
            u[j] = x
        else:
            x = u[j]
    changed = 0
    crit = 0.0
    c2 = 0.0
    for j in range(n):
        uj = u[j]
        g = b[j] - d[j] * uj
        if j > 0:
            g -= e[j - 1] * u[j - 1]
        if j < n - 1:
            g -= e[j] * u[j + 1]
        cj = L[j, C]
        if j == k and fk == fk:
            fj = fk                  # the special entry's selection, given
        else:
            kj = L[j, KU]
            if uj < kj:
                fj = L[j, FLO] + L[j, QL] * (uj - kj)
            elif uj == kj:
                fj = min(max(g * L[j, CI], L[j, FLO]), L[j, FHI])
            else:
                fj = L[j, FHI] + L[j, QR] * (uj - kj)
            if j != k:
                sp = state[j]
                if nchg[j] == 0:             # the z-rule (μ = c/H_jj) for an entry's first change
                    m = L[j, MZ]
                    z = uj + g * m * L[j, CI]
                    st = 0 if z < kj + m * L[j, FLO] else (1 if z <= kj + m * L[j, FHI] else 2)
                elif sp == 1:                # later ones via the kink (μ = ∞): no 2-cycles across it
                    fi = g * L[j, CI]
                    st = 0 if fi < L[j, FLO] else (2 if fi > L[j, FHI] else 1)
                elif sp == 0:
                    st = 0 if uj < kj else 1
                else:
                    st = 2 if uj > kj else 1
                if st != sp:
                    if changed < chg.size:
                        chg[changed] = j
                    changed += 1
                    state[j] = st
                    nchg[j] += 1
                    _rows(j, st, d, L, dp, bp)
        f[j] = fj
        r = g - cj * fj
        res[j] = r
        a = abs(r) * L[j, WROW]
        if a > crit or a != a:       # (a NaN is kept: it fails every test of the caller)
            crit = a
        c2 += r * r * L[j, WCERT]
    return changed, crit, c2


@nb.njit(nb.void(_v, _v, _m, nb.int64, nb.int64, _i, _v, _v), **_OPTS)
def set_pattern(d, u, L, lo, hi, state, dp, bp):
    """The pattern of the point u on lo..hi−1 (an exact local solve): pinned where u_j is the kink,
    else the piece of its side; with its rows (:func:`_rows`)."""
    for j in range(lo, hi):
        kj = L[j, KU]
        st = 1 if u[j] == kj else (0 if u[j] < kj else 2)
        state[j] = st
        _rows(j, st, d, L, dp, bp)
