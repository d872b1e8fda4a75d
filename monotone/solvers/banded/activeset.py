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

import math

import numba as nb
import numpy as np

from .local import CHAIN_TUBE, chain_window
from .tables import node_tables

__all__ = ["setup", "solve", "windows", "WINDOW", "classify", "sweep", "finish", "table_resolvent", "set_pattern", "window_list", "local_solve"]

WINDOW = (4.0, 16, 512)
"""Half-width of the local passes of the active-set step around the entries whose pattern changed:
4 coupling lengths of H (ℓ = the median of sqrt(|H_j,j+1| / margin_j) in entries, margin_j = H_jj −
Σ|H_jk|: the decay length of its Green's function, ~ the cells a wave crosses in one step), within
[16, 512].  Measured on the Stribeck bench case: a fixed 64 took up to 5 rounds at 1e5 cells
(ℓ ≈ 100), 1-2 at 2e4 (ℓ ≈ 20)."""

_OPTS = dict(cache=True, nogil=True, boundscheck=False)
_v = nb.float64[::1]
_i = nb.int64[::1]
_m = nb.float64[:, ::1]
KU, FLO, FHI, QL, QR, CI, MZ, C, WROW, WCERT = range(10)
"""The columns of the per-entry constants ``L`` (one row per entry, one memory stream for the
passes): the kink u*, f_lo, f_hi, the slopes q_l, q_r, 1/c, μ = c/H_jj, c, s/H_jj (the rows test)
and s²/D_jj (the certificate's weights; 0 where there is none)."""
_U = float(np.finfo(float).eps) / 2
_GK = 11 * _U / (1.0 - 11 * _U)
"""γ_k of :mod:`monotone.solvers.banded.certificate` for a tridiagonal H (k = 2·1 + 9)."""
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
    carried in registers (one division per entry).  (NaN, NaN) if a pivot is not positive."""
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
        if not p > 0.0:                     # (not for an SPD H: rounding only) the caller's Newton method
            return np.nan, np.nan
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
        if not p > 0.0:                     # (not for an SPD H: rounding only) the caller's Newton method
            return np.nan, np.nan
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


@nb.njit(nb.types.Tuple((nb.int64, nb.int64, nb.float64, nb.float64))(
    _v, _v, _v, _v, _m, nb.int64, _i, _i, _v, _v, _v, _v, _v, _i), **_OPTS)
def classify_sweep(d, e, b, u, L, k, state, nchg, dp, bp, ipiv, rho, un, rel):
    """:func:`classify` at u and :func:`sweep` for the pattern found in one pass (each row
    classified just before it is eliminated; forward 0..k−1, then backward n−1..k+1): (entries
    whose pattern changed, P, B) of (S); changed = −1 if u is not finite, (P, B) = (NaN, NaN) if a
    pivot is not positive.  Equal to the two in turn with half the memory traffic (the first
    elimination of every step).  Also returns, second, the entries whose pattern changed to a piece
    (released, or across the kink), the first ``rel.size`` of them written to ``rel``."""
    n = d.size
    uk = u[k]
    bad = not (uk - uk == 0.0)
    fail = False
    changed = 0
    released = 0
    free = False
    ip = 0.0
    r = 0.0
    up = 0.0
    P = d[k]
    B = b[k]
    for t in range(n):
        if t == k:                          # the turn: close the forward chain at k, start the backward one
            if k > 0:
                if free:
                    m = e[k - 1] * ip
                    P -= m * e[k - 1]
                    B -= m * r
                else:
                    B -= e[k - 1] * up
            free = False
            continue
        fwd = t < k
        j = t if fwd else n - 1 - (t - k - 1)
        # classify row j at u (the z-rule)
        uj = u[j]
        if not (uj - uj == 0.0):
            bad = True
        g = b[j] - d[j] * uj
        if j > 0:
            g -= e[j - 1] * u[j - 1]
        if j < n - 1:
            g -= e[j] * u[j + 1]
        kj = L[j, KU]
        mz = L[j, MZ]
        z = uj + g * mz * L[j, CI]
        st = 0 if z < kj + mz * L[j, FLO] else (1 if z <= kj + mz * L[j, FHI] else 2)
        nchg[j] = 0
        if st != state[j]:
            changed += 1
            if st != 1:
                if released < rel.size:
                    rel[released] = j
                released += 1
            state[j] = st
        # its row and its elimination
        if st == 1:
            ipiv[j] = 0.0
            up = kj
            bp[j] = kj
            dp[j] = 0.0
            un[j] = up
            free = False
            continue
        if st == 0:
            pj = d[j] + L[j, C] * L[j, QL]
            bj = L[j, C] * (L[j, FLO] - L[j, QL] * kj)
        else:
            pj = d[j] + L[j, C] * L[j, QR]
            bj = L[j, C] * (L[j, FHI] - L[j, QR] * kj)
        dp[j] = pj
        bp[j] = bj
        rj = b[j] - bj
        if (j > 0) if fwd else (j < n - 1):
            ej = e[j - 1] if fwd else e[j]
            if free:
                m = ej * ip
                pj -= m * ej
                rj -= m * r
            else:
                rj -= ej * up
        if not pj > 0.0:
            fail = True
        ip = 1.0 / pj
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
    if bad:
        return -1, released, np.nan, np.nan
    if fail:
        return changed, released, np.nan, np.nan
    return changed, released, P, B


@nb.njit(nb.types.Tuple((nb.int64, nb.float64, nb.float64))(
    _v, _v, _v, _m, _i, _i, nb.int64, nb.float64, nb.float64, _v, _v, _v, _v, _v, _v, _v, _i, nb.float64), **_OPTS)
def finish(d, e, b, L, state, nchg, k, uk, fk, ipiv, rho, u, f, res, dp, bp, chg, gk):
    """The substitutions from u_k (outwards), the selection f (f_k = ``fk`` given; NaN: entry k is
    tabled and selected from its law), the residual res = b − H u − C f (law rows), and the next
    pattern into ``state`` with its rows into ``dp``, ``bp`` (module docstring: an entry's first
    change by the z-rule, later ones through the kink; ``nchg`` counts them; the first ``chg.size``
    entries that changed are written to ``chg``).  The selection is F at the computed u_j itself
    (the point of F_j(u*) nearest to the implied force g_j/c_j where u_j = u*), not at the guessed
    piece.  Returns (entries whose pattern changed, max_j |s_j res_j|/H_jj, Σ_j (s_j ρ_j)²/D_jj) with
    ρ_j = |res_j| + ``gk``·(|b_j| + Σ_i |H_ji u_i| + c_j|f_j|): the residual enlarged by the bound on
    its rounding (:mod:`monotone.solvers.banded.certificate`, γ_k = ``gk``; 0: the plain residual).
    The substitutions run outwards from k and each row is evaluated as soon as its neighbours are
    known: one pass each way, not a substitution pass and a residual pass (at 1e5 entries the
    step is bound by memory traffic: the per-entry constants alone are 80 bytes)."""
    n = d.size
    u[k] = uk
    changed = 0
    crit = 0.0
    c2 = 0.0
    x = uk
    nf = n - 1 - k                          # substitutions outwards k+1..n−1, then k−1..0
    for t in range(n + 1):
        row = -1
        if t < nf:                          # u_j, j = k+1+t; then row j−1 (its neighbours known)
            j = k + 1 + t
            ip = ipiv[j]
            if ip > 0.0:
                x = (rho[j] - e[j - 1] * x) * ip
                if abs(x) < _TINY:
                    x = 0.0
                u[j] = x
            else:
                x = u[j]
            if j - 1 > k:
                row = j - 1
        elif t == nf:                       # the last row of that side; the turn
            if n - 1 > k:
                row = n - 1
            x = uk
        elif t < n:                         # u_j, j = k−1..0; then row j+1 (<= k)
            j = k - 1 - (t - nf - 1)
            ip = ipiv[j]
            if ip > 0.0:
                x = (rho[j] - e[j] * x) * ip
                if abs(x) < _TINY:
                    x = 0.0
                u[j] = x
            else:
                x = u[j]
            row = j + 1
        else:
            row = 0
        if row < 0:
            continue
        j = row
        uj = u[j]
        hu = d[j] * uj
        g = b[j] - hu
        ab = abs(b[j]) + abs(hu)
        if j > 0:
            h1 = e[j - 1] * u[j - 1]
            g -= h1
            ab += abs(h1)
        if j < n - 1:
            h1 = e[j] * u[j + 1]
            g -= h1
            ab += abs(h1)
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
        rr = abs(r) + gk * (ab + abs(cj * fj))
        c2 += rr * rr * L[j, WCERT]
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


@nb.njit(nb.int64(_i, _i, nb.int64, nb.int64, nb.boolean, _i), **_OPTS)
def window_list(js, state, w, k, release_only, out):
    """The windows of :func:`windows` for the sorted changed entries ``js`` (its docstring: ± w
    entries around each group of changes closer than 2w, widened over the pinned runs they touch
    up to 16 w, merged where they overlap, split around the special entry k) as (lo, hi) pairs
    into ``out``; returns their number, 0 if none or if they cover more than a quarter of the
    entries.  (Compiled: the pinned runs walked entry by entry cost ~2 ms per call in Python on a
    string with long stuck stretches.)"""
    n = state.size
    m = 0
    cover = 0
    glo = -1
    ghi = -1
    for q in range(js.size + 1):
        if q < js.size:
            j = js[q]
            if release_only:
                if state[j] == 1:
                    continue
                if not ((j > 0 and state[j - 1] == 1) or (j < n - 1 and state[j + 1] == 1)):
                    continue
            if glo >= 0 and j - ghi <= 2 * w:
                ghi = j
                continue
        if glo >= 0:                         # close the group glo..ghi
            lo = max(0, glo - w)
            hi = min(n, ghi + w + 1)
            a = lo
            while a > 0 and state[a - 1] == 1 and lo - a < 16 * w:
                a -= 1
            if not (a > 0 and state[a - 1] == 1):
                lo = a
            z = hi
            while z < n and state[z] == 1 and z - hi < 16 * w:
                z += 1
            if not (z < n and state[z] == 1):
                hi = z
            if m > 0 and lo <= out[2 * m - 1]:
                out[2 * m - 1] = max(out[2 * m - 1], hi)
            else:
                out[2 * m] = lo
                out[2 * m + 1] = hi
                m += 1
        if q < js.size:
            glo = js[q]
            ghi = glo
    p = 0                                    # split around k (in place: at most one window holds it)
    res = np.empty(2 * m + 2, np.int64)
    for q in range(m):
        lo, hi = out[2 * q], out[2 * q + 1]
        if lo <= k < hi:
            if k - lo >= 1:
                res[2 * p], res[2 * p + 1] = lo, k
                p += 1
            if hi - k - 1 >= 1:
                res[2 * p], res[2 * p + 1] = k + 1, hi
                p += 1
        else:
            res[2 * p], res[2 * p + 1] = lo, hi
            p += 1
    for q in range(p):
        out[2 * q], out[2 * q + 1] = res[2 * q], res[2 * q + 1]
        cover += res[2 * q + 1] - res[2 * q]
    if cover > n // 4:
        return 0
    return p


# ------------------------------------------------------------------------------------------------
# the driver: functions of the inclusion ``inc`` (monotone.solvers.banded.BandedInclusion)
# ------------------------------------------------------------------------------------------------
def setup(inc, batches, tables):
    """The data of the active-set step (:mod:`monotone.solvers.banded.activeset`): the laws as
    per-entry one-kink arrays (kink, [f_lo, f_hi], slopes left and right), the special entry k (or
    the last entry when every law has a table) with its float resolvent and law; None where the
    step does not apply (not tridiagonal, more than one entry without a table, or a table with
    more than one kink: dead zones, saturations)."""
    if inc._k is None or tables is None or inc._spec_idx.size > 1:
        return None
    node, off, tu, tlo, thi, tq, _ = node_tables(batches, [tables[k] for k in range(len(batches))], inc.n)
    if inc._spec_idx.size == 1:
        k = int(inc._spec_idx[0])
        law = inc._laws[k]
        if law.size is not None:
            law = law.entry(int(np.searchsorted(next(idx for l, idx in batches if k in idx), k)))
        sres = inc._scalar_res(k)
    else:
        k, law, sres = inc.n - 1, None, None
    used = np.unique(np.delete(node, k) if sres is not None else node)
    if np.any(off[used + 1] - off[used] != 1):
        return None
    o = off[node]
    n = inc.n
    L = np.zeros((n, 10))
    L[:, KU], L[:, FLO], L[:, FHI] = tu[o], tlo[o], thi[o]
    L[:, QL], L[:, QR] = tq[o + node], tq[o + node + 1]
    L[:, CI], L[:, MZ], L[:, C] = 1.0 / inc.c, inc.c / inc.Hu[0], inc.c
    L[:, WROW] = inc.s * inc._hdinv
    if inc._cert_dinv is not None:
        L[:, WCERT] = inc.s * inc.s * inc._cert_dinv
    c = lambda a: np.ascontiguousarray(a, dtype=float)
    rest = None
    if law is not None:
        lo0, hi0 = law.bounds(np.zeros(1))
        rest = (float(lo0[0]), float(hi0[0]))
    return {"L": L, "k": k, "law": law, "sres": sres, "rest": rest,
            "state": np.zeros(n, np.int64), "nchg": np.zeros(n, np.int64), "chg": np.zeros(max(1, n // 16), np.int64),
            "piv": np.empty(n), "rho": np.empty(n), "dp": np.empty(n), "bp": np.empty(n),
            "d": c(inc.Hu[0]), "e": c(inc.Hu[1]), "w": _halfwidth(inc._bands_y)}


def _halfwidth(bands) -> int:
    """The half-width of the local passes (:data:`WINDOW`)."""
    d, e = np.abs(bands[0]), np.abs(bands[1])
    margin = d.copy()
    margin[:-1] -= e
    margin[1:] -= e
    ratio = np.concatenate([e, [0.0]]) / np.maximum(margin, 1e-300)
    ell = math.sqrt(float(np.median(ratio))) if np.all(margin > 0) else WINDOW[2]
    return int(min(WINDOW[2], max(WINDOW[1], WINDOW[0] * ell)))

def solve(inc, b, bu, y0, thr: float, cap: int):
    """The active-set step from the pattern at y0 (at 0 without y0), at most ``cap`` eliminations:
    (u, f, residual rows, iterations, accepted).  Accepted when the inclusion residual with the
    exact selection f ∈ F(u) passes the stopping test (rows: max_j |s_j e_j|/H_jj <= thr, else
    the error bound ‖s e‖ <= thr); else the point of the smallest residual seen (for the Newton
    method)."""
    A = inc._as
    L, d, e, k = A["L"], A["d"], A["e"], A["k"]
    state, nchg, chg, piv, rho, dp, bp = A["state"], A["nchg"], A["chg"], A["piv"], A["rho"], A["dp"], A["bp"]
    if y0 is None:
        u = inc._new()
        u[:] = 0.0
    elif inc._unit_scale and y0.flags.c_contiguous:
        u = y0
    else:
        u = np.multiply(inc.s, y0, out=inc._new())
    un = inc._new()
    inc._as_local = [0, 0]                     # (rounds, windows) of the local passes
    # the pattern at u (classify) and the first elimination (sweep) in one pass each way
    ch0, rel, P, B = classify_sweep(d, e, bu, u, L, k, state, nchg, dp, bp, piv, rho, un, chg)
    if ch0 < 0:
        raise ValueError(f"y0 must be a finite vector of length {inc.n}")
    if rel and PRE_WINDOWS and y0 is not None and inc._chain is not None and rel <= chg.size:
        # entries released at the start beside pinned ones (a stuck stretch breaking loose, a slip
        # front entering one): their windows solved at the start point before the first elimination,
        # which the eliminations would release by one entry per side each (:data:`PRE_WINDOWS`)
        uu = u.copy()
        m = windows(inc, b, uu, np.zeros(inc.n), chg[:rel].copy(), k, release_only=True, bu=bu)
        if m:
            u = uu
            inc._as_local[0] += 1
            inc._as_local[1] += m
            P, B = sweep(d, e, bu, state, k, dp, bp, piv, rho, un)
    sres, law = A["sres"], A["law"]
    ck = float(inc.c[k])
    certified = inc._cert_dinv is not None and inc._unit_scale
    best = None
    it = 0
    for it in range(1, cap + 1):
        if it > 1:
            un = inc._new()
            P, B = sweep(d, e, bu, state, k, dp, bp, piv, rho, un)
        f, res = inc._new(), inc._new()
        if not P > 0.0:
            break                                   # a pivot not positive (rounding): the Newton method
        if sres is not None:
            # (S): P u_k + c_k F_k(u_k) ∋ B by the law's own scalar resolvent; P − c_kγ_k > 0
            # (module docstring of activeset), so the resolvent's step condition holds
            try:
                uk = float(sres(B / P, ck / P))
            except ValueError:                      # P <= c_kγ_k by rounding: the Newton method decides
                break
            fk = (B - P * uk) / ck
            if uk == 0.0:                                # the selection: the point of F_k(u_k) nearest
                lo, hi = A["rest"]                           # (F_k(0), kept: a stuck bit every step)
            else:
                lo, hi = law.bounds(np.array([uk]))
                lo, hi = float(lo[0]), float(hi[0])
            fk = min(max(fk, lo), hi)
        else:
            Lk = L[k]
            uk = table_resolvent(B / P, ck / P, Lk[0], Lk[1], Lk[2], Lk[3], Lk[4])
            fk = math.nan
        changed, crit, c2 = finish(d, e, bu, L, state, nchg, k, uk, fk, piv, rho, un, f, res, dp, bp, chg, _GK)
        # with unit scales the rounding-proof bound of monotone.solvers.banded.certificate (u = y): ‖ρ‖_{D⁻¹}
        # enlarged by its own rounding; else the caller evaluates that module's bound
        bound = math.sqrt(c2) * (1.0 + (inc.n + 4) * _U) if certified else None
        if inc._rows is None:
            crit = bound if certified else inc._error_bound(res)
        if best is None or not crit >= best[0]:
            best = (crit, un, f, res, bound)
        if crit <= thr:
            return un, f, res, it, True, bound
        if changed == 0:
            break                               # the pattern is consistent: only rounding is left
        if inc._chain is not None and changed <= chg.size and it < cap:
            m = windows(inc, b, un, res, chg[:changed], k, release_only=it == 1, bu=bu)
            if m:
                inc._as_local[0] += 1
                inc._as_local[1] += m
    if best is None:                                # no elimination completed: the start itself
        return (u.copy() if u is y0 else u), None, None, it, False, None
    return best[1], best[2], best[3], it, False, best[4]

def windows(inc, b, u, res, changed, k: int, release_only: bool = False, bu=None) -> int:
    """The local passes of the active-set step: windows of ± w entries (:data:`WINDOW`)
    around the entries whose pattern just changed, each widened over the pinned runs it touches
    (a stuck cluster that breaks loose is then released in one pass, not one entry per side and
    elimination), the special entry k left out; each solved exactly by the chain method with the
    outside held fixed (:func:`monotone.solvers.banded.local.chain_window`), its pattern set from
    the result -- first by the active-set step on the window itself (:func:`local_solve`, O(window)
    per elimination), where that does not settle by the chain method.  A pinned run longer than 16 windows is not covered (a front entering a stuck
    string: the base window holds it).  ``release_only`` (after the first elimination): only
    around entries just released beside a pinned one (a cluster breaking loose, which the
    eliminations release by one entry per side each); other changes are left to the next
    elimination.  Skipped when the windows would cover more than a quarter of the entries.
    Returns the windows solved."""
    A = inc._as
    n, w, state = inc.n, A["w"], A["state"]
    js = np.sort(changed)
    parts = A.setdefault("parts", np.empty(2 * (n // 4 + 4), np.int64))
    if parts.size < 2 * js.size + 4:
        parts = A["parts"] = np.empty(2 * js.size + 4, np.int64)
    m = window_list(js, state, w, k, release_only, parts)
    if m <= 0:
        return 0
    s, e = inc.s, inc._bands_y[1]
    solved = 0
    for q in range(m):
        lo, hi = int(parts[2 * q]), int(parts[2 * q + 1])
        bw = b[lo:hi].copy()
        if lo > 0:
            bw[0] -= e[lo - 1] * (u[lo - 1] / s[lo - 1])
        if hi < n:
            bw[-1] -= e[hi - 1] * (u[hi] / s[hi])
        if bu is not None and local_solve(A, bu, u, lo, hi):
            solved += 1
            continue
        yw = u[lo:hi] / s[lo:hi]
        rmax = float(np.max(np.abs(s[lo:hi] * res[lo:hi]) * inc._hdinv[lo:hi]))
        yc = chain_window(inc, lo, hi, bw, yw, CHAIN_TUBE * rmax)
        if yc is None:
            continue
        u[lo:hi] = s[lo:hi] * yc
        set_pattern(A["d"], u, A["L"], lo, hi, state, A["dp"], A["bp"])
        solved += 1
    return solved



PRE_WINDOWS = True
"""Whether the step solves the windows around the entries its start pattern releases beside pinned
ones before its first elimination (else after it, from the first elimination's point).  Measured
on a Well-B string in SI units at 2e4 cells over 2000 steps (a slip front entering a stuck stretch
at most steps): iterations per step median 3 -> 2, 5.5x -> 4.6-5.2x the friction-free step (two
runs, load 8-10); the bench's Stribeck string: the same counts at 2e4 cells; the same SI string at
2e3 cells: the same CPU (4.69x, 4.71x), median 1 -> 2 counted iterations (a window that the first
elimination's guess would not have needed counts as one)."""

LOCAL_ELIMINATIONS = 64
"""Most eliminations of :func:`local_solve` on one window before the chain method takes it.  Measured
on a Well-B string in SI units at 2e4 cells (windows of ~180 entries, a slip front entering a stuck
stretch every step): the chain method took ~1 ms per window, more than a whole elimination of the
string (0.3 ms); the local eliminations settle in 2-3."""


@nb.njit(nb.boolean(_v, _v, _v, _m, _i, _i, _v, _v, _v, _v, _v, _v, nb.int64), **_OPTS)
def local_iterate(d, e, b, L, state, nchg, dp, bp, ipiv, rho, u, un, cap):
    """The eliminations of :func:`local_solve` on a window (its arrays; u the start, overwritten):
    True with the solution in ``un`` once the pattern is consistent, False after ``cap``."""
    m = d.size
    kk = m - 1
    f, res = np.empty(m), np.empty(m)
    chg = np.empty(1, np.int64)
    for t in range(cap):
        if t == 0:
            ch, _, P, B = classify_sweep(d, e, b, u, L, kk, state, nchg, dp, bp, ipiv, rho, un, chg)
            if ch < 0:
                return False
        else:
            P, B = sweep(d, e, b, state, kk, dp, bp, ipiv, rho, un)
        if not P > 0.0:
            return False
        uk = table_resolvent(B / P, L[kk, C] / P, L[kk, KU], L[kk, FLO], L[kk, FHI], L[kk, QL], L[kk, QR])
        changed, _, _ = finish(d, e, b, L, state, nchg, kk, uk, np.nan, ipiv, rho, un, f, res, dp, bp, chg, 0.0)
        if changed == 0:
            return True
        for j in range(m):
            u[j] = un[j]
    return False


def local_solve(A, bu, u, lo: int, hi: int) -> bool:
    """The restricted problem of a window lo..hi−1 (the outside held fixed at u; no special entry in
    it) by the active-set step itself: the pattern at u by the z-rule, eliminations towards the
    window's last entry (tabled: its table's resolvent) until the pattern is consistent -- then the
    point is the window problem's exact solution (every row's residual at rounding with an exact
    selection, and that problem is strongly convex), written into u[lo:hi] with its pattern.  At
    most :data:`LOCAL_ELIMINATIONS`; False (u and the pattern untouched) if it did not settle."""
    L, d, e = A["L"], A["d"], A["e"]
    state, nchg, dp, bp = A["state"], A["nchg"], A["dp"], A["bp"]
    n, m = d.size, hi - lo
    if m < 2:
        return False
    sl = slice(lo, hi)
    saved = (state[sl].copy(), nchg[sl].copy(), dp[sl].copy(), bp[sl].copy())
    bw = bu[sl].copy()
    if lo > 0:
        bw[0] -= e[lo - 1] * u[lo - 1]
    if hi < n:
        bw[-1] -= e[hi - 1] * u[hi]
    dw, ew, Lw, sw, nw, dpw, bpw = d[sl], e[lo:hi - 1], L[sl], state[sl], nchg[sl], dp[sl], bp[sl]
    un = np.empty(m)
    if local_iterate(dw, ew, bw, Lw, sw, nw, dpw, bpw, A["piv"][sl], A["rho"][sl], u[sl].copy(), un,
                     LOCAL_ELIMINATIONS):
        u[sl] = un
        nchg[sl] = saved[1]
        set_pattern(d, u, L, lo, hi, state, dp, bp)
        return True
    state[sl], nchg[sl], dp[sl], bp[sl] = saved
    return False
