r"""An exact finite method for the tridiagonal inclusion with piecewise-linear laws: dynamic
programming along the chain (issue 13).

Problem: H y + C F(S y) ∋ b with H = tridiag(e, d, e) symmetric positive definite with e_j <= 0
(an M-matrix: every staggered grid), C = diag(c) > 0, S = diag(s) > 0 and F_j maximal monotone
piecewise-linear graphs with full domain (Coulomb with or without viscous part, relays, dead
zones, saturations: the laws whose ``pieces()`` describe them), i.e. the optimality condition of
min_y Σ_j [½ d_j y_j² − b_j y_j + (c_j/s_j) φ_j(s_j y_j)] + Σ_j e_j y_j y_{j+1}.

Method (exact to rounding, no iteration).  Eliminate the chain from the left: with
m_0(y) = ½d_0y² − b_0y + g_0(y) and m_j(y) = ½d_jy² − b_jy + g_j(y) + min_x [m_{j−1}(x) + e_{j−1}xy],
each m_j is strongly convex and its derivative graph is

    M_j(y) = d_j y − b_j + c_j F_j(s_j y) + e_{j−1} X_{j−1}(−e_{j−1} y),   X_j = M_j⁻¹

(envelope theorem: the minimising x is X_{j−1}(−e_{j−1}y)), a monotone piecewise-linear graph
whose inverse X_j is a continuous nondecreasing piecewise-linear function, stored as its
breakpoints.  Going from X_{j−1} to X_j maps every breakpoint by the same affine formula and adds
the law's kinks (a vertical piece of F_j, e.g. Coulomb's sticking, becomes a flat piece of X_j).
Backward substitution: y_{n−1} = X_{n−1}(0), y_j = X_j(−e_j y_{j+1}).  This is the Thomas algorithm
with the pivots replaced by piecewise-linear maps; for F = 0 it is the Thomas algorithm.

Keeping the maps short (exactly).  X_j is only ever evaluated at −e_j y_{j+1}, so it is needed only
for y_{j+1} in a box [lo_{j+1}, hi_{j+1}] known to contain the solution; breakpoints outside the
corresponding interval are dropped (the map is kept exact on the interval; the interval's ends
are no kinks and are not stored, the end slopes carry the map to them).  If the returned y
lies in every box, it is the solution: on its box each M_j is exact, and M_j(y_j) ∋ −e_j y_{j+1}
determines y_j uniquely (strong monotonicity).  The laws come as the tables of
:func:`monotone.solvers.banded.tables.node_tables`.  :func:`chain_box` gives a rigorous box from the
comparison principle of the M-matrix H: with f⁰_j ∈ F_j(0), |y| <= H⁻¹|b − C f⁰| componentwise
(monotone F: (f_j − f⁰_j) y_j >= 0 for f_j ∈ F_j(s_j y_j)).  The caller may pass a narrower box
(a tube around a good guess); :func:`chain_solve` then reports whether the result is certified.

Cost O(Σ_j K_j), K_j the number of breakpoints of X_j inside the box: a breakpoint enters at a
node's kink and leaves once the contraction of the chain has pushed it out of the box.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .kernels import ldl_factor, ldl_solve

__all__ = ["chain_box", "chain_solve", "chain_tube"]

_OPTS = dict(cache=True, nogil=True, boundscheck=False)
_v = nb.float64[::1]
_i = nb.int64[::1]


def chain_box(d, e, b, c, f0, factor=None) -> np.ndarray:
    """Y with |y| <= Y componentwise for the solution (module docstring; H an M-matrix), slightly
    widened against rounding; ``factor``: the LDLᵀ (pivots, multipliers) of H from
    :func:`monotone.solvers.banded.kernels.ldl_factor`, if the caller keeps it."""
    n = d.size
    Y = np.empty(n)
    if factor is None:
        piv, mul = np.empty(n), np.empty(n)
        ldl_factor(d, e, piv, mul)
    else:
        piv, mul = factor
    r = np.empty(n)
    _abs_residual(b, c, f0, r)
    ldl_solve(piv, mul, r, Y)
    _widen(Y)
    return Y


@nb.njit(nb.void(_v, _v, _v, _v), **_OPTS)
def _abs_residual(b, c, f0, out):
    for i in range(b.size):
        out[i] = abs(b[i] - c[i] * f0[i])


@nb.njit(nb.void(_v), **_OPTS)
def _widen(Y):
    for i in range(Y.size):
        Y[i] = Y[i] * (1.0 + 1e-9) + 1e-300


@nb.njit(nb.void(_v, nb.float64, _v, _v, _v), **_OPTS)
def chain_tube(y, delta, Y, lo, hi):
    """The tube y ± delta within the box [−Y, Y] into (lo, hi) (one pass)."""
    for i in range(y.size):
        lo[i] = max(y[i] - delta, -Y[i])
        hi[i] = min(y[i] + delta, Y[i])


@nb.njit(**_OPTS)
def ee_next_ok(ej):
    return ej < 0.0


@nb.njit(**_OPTS)
def _eval(W, X, k0, k1, sl, sr, w):
    """The piecewise-linear function with breakpoints (W, X)[k0:k1] and end slopes sl, sr at w."""
    if w <= W[k0]:
        return X[k0] + sl * (w - W[k0])
    if w >= W[k1 - 1]:
        return X[k1 - 1] + sr * (w - W[k1 - 1])
    lo, hi = k0, k1 - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if W[mid] <= w:
            lo = mid
        else:
            hi = mid
    dw = W[hi] - W[lo]
    if dw <= 0.0:
        return X[lo]
    return X[lo] + (X[hi] - X[lo]) * ((w - W[lo]) / dw)


def chain_solve(d, e, b, c, s, node_tab, tab_off, tab_u, tab_flo, tab_fhi, tab_q, lo, hi, y, max_store,
                center=None, kcap: int = 0, stats: dict | None = None, work: dict | None = None):
    """y solving H y + C F(S y) ∋ b (module docstring) on the boxes [lo, hi].  Node j uses the
    law table node_tab[j]: kinks tab_u[tab_off[t]:tab_off[t+1]] with values tab_flo/tab_fhi and
    slopes tab_q[tab_off[t] + t : tab_off[t+1] + t + 1].  Returns (status, largest K_j):
    status 0 = y is certified (inside every box), 1 = y left a box (not certified), 2 = bad input
    (e_j > 0 or a non-positive slope of some M_j), 3 = the stored maps would exceed ``max_store``
    breakpoints (memory bound; the caller falls back to an iterative method).

    ``center`` (a vector of y) and ``kcap`` > 0: the *adaptive tube*.  Where a map X_j has more
    than ``kcap`` breakpoints inside its interval, only the ``kcap`` nearest (by position) to the
    centre's w = −e_j center_{j+1} are kept and the interval shrinks to the dropped breakpoints next
    to them (X_j stays exact there): the box [lo, hi] becomes a tube of at most ``kcap`` kinks per
    map (the caller's lo, hi are not changed: the pass works on copies), status 0 certifies the
    result against the shrunk tube, so against the exact solution as before (module docstring).
    ``stats`` (a dict): gets ``"exits"``, the number of entries whose result lies outside their
    (shrunk) tube -- where the inclusion is violated (status 1 iff > 0).  ``work`` (a dict kept
    by the caller): the store is taken from it and left in it for the next call (a store of
    (kcap + 2) n fresh pages costs ~1 ms of page faults at 5e4 entries).

    One pass per node: the breakpoints of h (the images of X_{j−1}'s, read from the store) are
    computed as they are merged with the law's kinks, the merge stops at the first point beyond the
    box, and the kept part of X_j goes straight into the store, which the next node reads.  The
    pass (:func:`_chain_pass`) works in arrays allocated here and never reassigned inside it (numba
    then keeps them in registers: measured 1.5x faster); if one is too small it stops and is rerun
    with larger ones, up to ``max_store``."""
    n = d.size
    nk = int(np.max(np.diff(tab_off))) if tab_off.size > 1 else 0
    cap_n = 256 + 2 * nk
    cap_s = int(min(16 * n + 64, max_store))
    cen = np.zeros(1) if center is None else center
    if kcap > 0:
        cap_s = int(min((kcap + 2) * n + 64, max_store))
    lo0, hi0 = lo, hi
    while True:
        if kcap > 0:
            lo, hi = lo0.copy(), hi0.copy()
        NW, NX = np.empty(cap_n), np.empty(cap_n)
        kept = work.get("store") if work is not None else None
        if kept is not None and kept[0].size >= cap_s:
            SW, SX = kept
        else:
            SW, SX = np.empty(cap_s), np.empty(cap_s)
            if work is not None:
                work["store"] = (SW, SX)
        status, kmax = _chain_pass(d, e, b, c, s, node_tab, tab_off, tab_u, tab_flo, tab_fhi, tab_q, lo, hi, y,
                                   max_store, NW, NX, SW, SX, cen, kcap if center is not None else 0)
        if status == 4:
            cap_n *= 4
        elif status == 5:
            if cap_s >= max_store:
                return 3, kmax
            cap_s = int(min(4 * cap_s, max_store))
        else:
            if stats is not None:
                stats["exits"] = int(np.count_nonzero((y < lo) | (y > hi))) if status in (0, 1) else -1
            return int(status), int(kmax)


@nb.njit(nb.types.Tuple((nb.int64, nb.int64))(_v, _v, _v, _v, _v, _i, _i, _v, _v, _v, _v, _v, _v, _v, nb.int64,
                                              _v, _v, _v, _v, _v, nb.int64), **_OPTS)
def _chain_pass(d, e, b, c, s, node_tab, tab_off, tab_u, tab_flo, tab_fhi, tab_q, lo, hi, y, max_store, NW, NX, SW,
                SX, cen, kcap):
    """The pass of :func:`chain_solve` in the work arrays NW, NX (one node's merged graph) and SW, SX
    (the stored maps); status 4 / 5: NW / SW too small (the caller reruns), else as chain_solve."""
    n = d.size
    off = np.empty(n + 1, np.int64)                # stored maps X_j (flattened in SW, SX), offsets in off
    SL = np.empty(n)
    SR = np.empty(n)
    off[0] = 0
    rin = np.empty(max(n - 1, 0))                  # −1/e_j and 1/s_j: the divisions vectorised, out of the pass
    for j in range(n - 1):
        rin[j] = -1.0 / e[j] if e[j] != 0.0 else 0.0
    sin = np.empty(n)
    for j in range(n):
        sin[j] = 1.0 / s[j]
    Kp = 0
    pL = 0.0
    pR = 0.0
    kmax = 0
    last_y = 0.0
    for j in range(n):
        dj = d[j]
        bj = b[j]
        # h(y) = d_j y − b_j + e_{j−1} X_{j−1}(−e_{j−1} y): breakpoint k at y_k = −W_k/e_{j−1} with
        # value d_j y_k − b_j + e_{j−1} X_k (W, X: X_{j−1} in the store from op on)
        m = 0
        op = off[j - 1] if j > 0 else 0
        ee = 0.0
        rinv = 0.0
        if j == 0:
            hL = dj
            hR = dj
        else:
            ee = e[j - 1]
            if ee > 0.0:
                return 2, kmax
            if ee == 0.0:                  # decoupled: h is linear
                hL = dj
                hR = dj
            else:
                m = Kp
                rinv = rin[j - 1]
                hL = dj - ee * ee * pL
                hR = dj - ee * ee * pR
        if not (hL > 0.0 and hR > 0.0):
            return 2, kmax
        last = j == n - 1
        wlo = 0.0
        whi = 0.0
        if not last:                       # X_j is kept exact on w = −e_j y_{j+1}, y_{j+1} in the box
            ej = e[j]
            if ej > 0.0:
                return 2, kmax
            wlo = -ej * lo[j + 1]
            whi = -ej * hi[j + 1]
            if wlo > whi:
                wlo, whi = whi, wlo
        t = node_tab[j]
        a0 = tab_off[t]
        nk = tab_off[t + 1] - a0
        q0 = a0 + t
        sj = s[j]
        cj = c[j]
        if m + 2 * nk + 2 > NW.size:
            return 4, kmax
        cnt = 0
        i = 0
        q = 0
        sij = sin[j]
        yq = tab_u[a0] * sij if nk > 0 else 0.0      # the next kink in y
        # h at breakpoint i (hy, hv) and at i − 1 (py, pv), streamed from the store
        hy = SW[op] * rinv if m > 0 else 0.0
        hv = dj * hy - bj + ee * SX[op] if m > 0 else -bj
        py = hy
        pv = hv
        while i < m or q < nk:
            if q >= nk or (i < m and hy < yq):
                u = sj * hy
                if q == 0:
                    Fv = tab_flo[a0] + tab_q[q0] * (u - tab_u[a0])
                else:
                    Fv = tab_fhi[a0 + q - 1] + tab_q[q0 + q] * (u - tab_u[a0 + q - 1])
                NW[cnt] = hv + cj * Fv
                NX[cnt] = hy
                cnt += 1
                i += 1
                py = hy
                pv = hv
                if i < m:
                    hy = SW[op + i] * rinv
                    hv = dj * hy - bj + ee * SX[op + i]
            else:
                yv = yq
                if m == 0 or i == 0:       # left of h's first breakpoint (or h linear)
                    h = hv + hL * (yv - hy)
                elif i >= m:
                    h = pv + hR * (yv - py)
                else:
                    dy = hy - py
                    h = pv + (hv - pv) * ((yv - py) / dy) if dy > 0 else pv
                glo = h + cj * tab_flo[a0 + q]
                ghi = h + cj * tab_fhi[a0 + q]
                NW[cnt] = glo
                NX[cnt] = yv
                cnt += 1
                if ghi > glo:
                    NW[cnt] = ghi
                    NX[cnt] = yv
                    cnt += 1
                while i < m and hy == yv:
                    i += 1
                    py = hy
                    pv = hv
                    if i < m:
                        hy = SW[op + i] * rinv
                        hv = dj * hy - bj + ee * SX[op + i]
                q += 1
                if q < nk:
                    yq = tab_u[a0 + q] * sij
            if not last and NW[cnt - 1] > whi:
                break                      # the rest lies beyond the box
        mL = hL + cj * sj * tab_q[q0]      # the end slopes of M_j; those of X_j are 1/mL, 1/mR
        mR = hR + cj * sj * tab_q[q0 + nk]
        if last:
            last_y = _eval(NW, NX, 0, cnt, 1.0 / mL, 1.0 / mR, 0.0)
            off[n] = off[n - 1]
            break
        # keep the breakpoints strictly inside (wlo, whi) and the slopes of the pieces through the
        # box's ends (X_j is exact there; the box's ends themselves are no kinks: not stored)
        r0 = -1                            # the last point at or left of wlo
        while r0 + 1 < cnt and NW[r0 + 1] <= wlo:
            r0 += 1
        r1 = r0 + 1                        # the first point at or right of whi
        while r1 < cnt and NW[r1] < whi:
            r1 += 1
        if kcap > 0 and r1 - r0 - 1 > kcap and ee_next_ok(e[j]):
            # the adaptive tube: only the kcap points nearest to the centre's w are kept, and the
            # interval on which X_j is exact shrinks to the dropped points next to them (lo, hi
            # of entry j + 1 with it: the backward substitution certifies against the shrunk tube)
            wc = -e[j] * cen[j + 1]
            ic = r0 + 1
            while ic < r1 and NW[ic] < wc:
                ic += 1
            a = ic - kcap // 2
            if a < r0 + 1:
                a = r0 + 1
            bb = a + kcap
            if bb > r1:
                bb = r1
                a = bb - kcap
            if a - 1 > r0:
                r0 = a - 1
                wlo = NW[r0]
                lo[j + 1] = wlo * rin[j]
            if bb < r1:
                r1 = bb
                whi = NW[r1]
                hi[j + 1] = whi * rin[j]
        if r0 < 0:
            pL = 1.0 / mL
        elif r0 + 1 >= cnt:
            pL = 1.0 / mR
        else:
            dw = NW[r0 + 1] - NW[r0]
            pL = (NX[r0 + 1] - NX[r0]) / dw if dw > 0.0 else 0.0
        o = off[j]
        k = o
        if r1 > r0 + 1:                    # points inside the box
            if o + (r1 - r0 - 1) > max_store:
                return 3, kmax
            if o + (r1 - r0) + 1 > SW.size:
                return 5, kmax
            for r in range(r0 + 1, r1):
                SW[k] = NW[r]
                SX[k] = NX[r]
                k += 1
            if r1 >= cnt:
                pR = 1.0 / mR
            else:
                dw = NW[r1] - NW[r1 - 1]
                pR = (NX[r1] - NX[r1 - 1]) / dw if dw > 0.0 else 0.0
        else:                              # one affine piece over the box: one point anchors it
            if o + 1 > max_store:
                return 3, kmax
            if o + 2 > SW.size:
                return 5, kmax
            SW[k] = wlo
            SX[k] = _eval(NW, NX, 0, cnt, 1.0 / mL, 1.0 / mR, wlo)
            k += 1
            pR = pL
        Kp = k - o
        if Kp > kmax:
            kmax = Kp
        off[j + 1] = k
        SL[j] = pL
        SR[j] = pR
    # backward substitution
    y[n - 1] = last_y
    status = 0
    if not (lo[n - 1] <= last_y <= hi[n - 1]):
        status = 1
    for j in range(n - 2, -1, -1):
        w = -e[j] * y[j + 1]
        yj = _eval(SW, SX, off[j], off[j + 1], SL[j], SR[j], w)
        y[j] = yj
        if not (lo[j] <= yj <= hi[j]):
            status = 1
    return status, kmax


def chain_windows(d, e, b, c, s, f0, node_tab, tab_off, tab_u, tab_flo, tab_fhi, tab_q, y, starts, stops,
                  kcap: int) -> int:
    """Each window y[starts[k]:stops[k]] re-solved in place by the chain method with the entries
    outside it held fixed (their coupling moved to the window's right-hand side), all windows in
    one compiled call (:func:`_windows_pass`): first on the adaptive tube of ``kcap`` breakpoints
    around the window's current values within its comparison box, where that is not certified
    on the box itself (always certified up to rounding).  Returns the number of windows left
    unchanged (not certified).  The windows must not overlap and must be at least one entry
    apart (each one's fixed neighbours are entries no other window changes)."""
    starts = np.ascontiguousarray(starts, dtype=np.int64)
    stops = np.ascontiguousarray(stops, dtype=np.int64)
    if starts.size == 0:
        return 0
    mmax = int(np.max(stops - starts))
    nk = int(np.max(np.diff(tab_off))) if tab_off.size > 1 else 1
    return int(_windows_pass(d, e, b, c, s, f0, node_tab, tab_off, tab_u, tab_flo, tab_fhi, tab_q, y, starts, stops,
                             int(kcap), mmax, nk))


@nb.njit(nb.int64(_v, _v, _v, _v, _v, _v, _i, _i, _v, _v, _v, _v, _v, _i, _i, nb.int64, nb.int64, nb.int64), **_OPTS)
def _windows_pass(d, e, b, c, s, f0, node_tab, tab_off, tab_u, tab_flo, tab_fhi, tab_q, y, starts, stops, kcap,
                  mmax, nk):
    """The windows of :func:`chain_windows`; work arrays sized for the longest window: the tube's
    store (kcap + 2) per entry, the box's (all kinks of the window: nk m + 1 per entry, allocated
    on the first window that needs it)."""
    n = d.size
    bw = np.empty(mmax)
    yw = np.empty(mmax)
    cen = np.empty(mmax)
    Y = np.empty(mmax)
    lo = np.empty(mmax)
    hi = np.empty(mmax)
    piv = np.empty(mmax)
    mul = np.empty(mmax)
    r = np.empty(mmax)
    cap_n = 2 * nk * mmax + 2 * nk + 8
    NW = np.empty(cap_n)
    NX = np.empty(cap_n)
    cap_t = (kcap + 2) * mmax + 64
    SWt = np.empty(cap_t)
    SXt = np.empty(cap_t)
    cap_b = (nk * mmax + 1) * mmax + 64
    SWb = np.empty(0)
    SXb = np.empty(0)
    fails = 0
    for w in range(starts.size):
        a = starts[w]
        z = stops[w]
        m = z - a
        for i in range(m):
            bw[i] = b[a + i]
            cen[i] = y[a + i]
        if a > 0:
            bw[0] -= e[a - 1] * y[a - 1]
        if z < n:
            bw[m - 1] -= e[z - 1] * y[z]
        dd = d[a:z]
        ee = e[a:z - 1]
        ldl_factor(dd, ee, piv[:m], mul[:m])
        for i in range(m):
            r[i] = abs(bw[i] - c[a + i] * f0[a + i])
        ldl_solve(piv[:m], mul[:m], r[:m], Y[:m])
        for i in range(m):
            Y[i] = Y[i] * (1.0 + 1e-9) + 1e-300
            lo[i] = -Y[i]
            hi[i] = Y[i]
        status = 1
        if kcap > 0:
            status, _k = _chain_pass(dd, ee, bw[:m], c[a:z], s[a:z], node_tab[a:z], tab_off, tab_u, tab_flo, tab_fhi,
                                     tab_q, lo[:m], hi[:m], yw[:m], cap_t, NW, NX, SWt, SXt, cen[:m], kcap)
        if status != 0:
            if SWb.size == 0:
                SWb = np.empty(cap_b)
                SXb = np.empty(cap_b)
            for i in range(m):
                lo[i] = -Y[i]
                hi[i] = Y[i]
            status, _k = _chain_pass(dd, ee, bw[:m], c[a:z], s[a:z], node_tab[a:z], tab_off, tab_u, tab_flo, tab_fhi,
                                     tab_q, lo[:m], hi[:m], yw[:m], cap_b, NW, NX, SWb, SXb, cen[:m], 0)
        if status == 0:
            for i in range(m):
                y[a + i] = yw[i]
        else:
            fails += 1
    return fails
