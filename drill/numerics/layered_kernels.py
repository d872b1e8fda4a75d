"""The compiled time loop of the layered exact-transport plant (:mod:`drill.numerics.layered`): the
scheme of :class:`~drill.numerics.layered.LayeredString` for a whole run in one numba call, as
:mod:`drill.numerics.fastloop` is for the PDE plant.  The scheme lives in the module docstring of
:mod:`drill.numerics.layered`; this is its loop, nothing more:

per step k = 1..n: the shift of every invariant by one node, the cell pass (v ← (I + λF_d)⁻¹ v on the
packets P[j], M[j + 1] that crossed in cell j), the scattering at the joints, the node pass (the same
at the damped nodes, w± ← w± − d, the joint's lower node with the upper one's d), the top (the rotor's implicit Euler step with the arriving w⁺(0), or
z = w⁺(0) − u/Z_1 without it) under u = κ z + v, the bit's implicit Euler step by the law's
resolvent and the bit's half cell, and the energies (E_k, −h u z, the friction work) by plain loops (no BLAS call, so no
threads in the hot loop).  The top input v_k is a sample (open loop) or the PI family's
v_k = −κ r_k − k_i I_{k−1} with I_k = I_{k−1} + h (r_k − z_k) (:class:`drill.control.controllers.LinearLaw`).

Laws compiled here (``kind``): 0 none (the identity resolvent), 1 Coulomb + viscous
(J_λ x = (x − clip(x, −λ level, λ level))/(1 + λ viscous), the formula of
:class:`monotone.laws.Coulomb`), 2 Stribeck (sticking iff |x| <= λ μ_s, else the root of the
increasing w + λ(μ_s + (μ_k − μ_s)(1 − e^{−w/v_s}) + viscous·w) = |x| by the safeguarded Newton
rule of :func:`monotone.roots.scalar_root`: at the bit the iteration of
:meth:`drill.model.friction.Stribeck.scalar_resolver`, at the nodes warm-started from the node's last
value and stopped by a certified Newton step, :func:`_stribeck_warm`, run over a pass's entries in
branch-free vectorised sweeps with one exponential per sliding entry, bit for bit the same,
:func:`_stribeck_block`);
3 LinearDrop (:class:`drill.model.friction.LinearDrop`: sgn(x) max(0, min(r_1, r_2)) with the ramp's
r_1 = (|x| − λμ_s)/(1 − λ((μ_s − μ_k)/v_s − viscous)) and the kinetic piece's r_2 = (|x| − λμ_k)/(1 + λ
viscous), the law's branch-free closed form with the same float operations, no iteration);
parameters per node in ``q`` (columns level, viscous | μ_s, μ_k, v_s, viscous).  Any other law runs on
the plant's numpy path.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

# (J_λ x, ok) of Stribeck: the toolkit's one compiled Stribeck root
from drill.model.friction_kernels import stribeck_root as _stribeck

__all__ = ["run", "prepare", "resolvent", "NONE", "COULOMB", "STRIBECK", "LINEAR_DROP", "STATUS_OK", "STATUS_NONFINITE",
           "STATUS_NO_ROOT", "STATUS_BIT_INPUT", "STATUS_NODE_INPUT"]

NONE, COULOMB, STRIBECK, LINEAR_DROP, LINEAR_RISE = 0, 1, 2, 3, 4   # LINEAR_RISE: LinearDrop with μ_k > μ_s
STATUS_OK, STATUS_NONFINITE, STATUS_NO_ROOT, STATUS_BIT_INPUT, STATUS_NODE_INPUT = 0, 1, 2, 3, 4
_OPTS = dict(cache=True, nogil=True, boundscheck=False)




@nb.njit(inline="always", **_OPTS)
def _stribeck_warm(x, lam, mu_s, mu_k, visc, ivs, dmvs, imono, M2, wp, ep):
    """(J_λ x, ok, w, e) of Stribeck at a node: g(w) = w + λ(μ_s + (μ_k − μ_s)(1 − e^{−w/v_s}) + viscous·w) − |x|
    (increasing for λγ < 1) has its root in [0, |x|] when |x| > λμ_s.  (wp, ep) = (w, e^{−w/v_s}) of the
    node's last evaluation (returned as (w, e) for the next step; scalars, not the array, so that the
    call costs no reference counting): the first Newton step from there costs no exponential (g(w) is exact with the
    kept e), then Newton with the safeguard of monotone.roots.scalar_root (bisection when a step leaves
    the bracket or does not halve |g|), stopped when the step is certified: with g' >= m = 1 − λγ and
    |g''| <= M₂ = λ|μ_k − μ_s|/v_s², |w' − w*| <= M₂(|g|/m)²/(2g'(w)) for w' = w − g/g', accepted when
    <= 2e-16(1 + |x|).  One exponential per sliding node and step when the velocity changes little.
    The node's constants come precomputed (:func:`stribeck_constants`): ``ivs`` = 1/v_s, ``dmvs`` =
    (μ_k − μ_s)/v_s, ``imono`` = 1/m, ``M2``."""
    a = abs(x)
    if not a > lam * mu_s:
        return 0.0, a == a, wp, ep
    w = -1.0
    if wp > 0.0:
        g0 = wp + lam * (mu_s + (mu_k - mu_s) * (1.0 - ep) + visc * wp) - a
        w = wp - g0 / (1.0 + lam * (dmvs * ep + visc))
    if not 0.0 < w < a:
        w = (a - lam * mu_k) / (1.0 + lam * visc)
        if not 0.0 < w < a:
            w = 0.5 * (0.0 + a)
    return _stribeck_newton_from(x, lam, mu_s, mu_k, visc, ivs, dmvs, imono, M2, w, -1.0)


@nb.njit(inline="always", **_OPTS)
def _stribeck_newton_from(x, lam, mu_s, mu_k, visc, ivs, dmvs, imono, M2, w, e1):
    """The iteration of :func:`_stribeck_warm` from the start w in (0, |x|) (|x| > λμ_s): (J_λ x, ok, w, e),
    at most 200 safeguarded Newton steps on the bracket [0, |x|], each certified as there; ``e1`` >= 0:
    e^{−w/v_s} of the start, already known (the first step then costs no exponential), else −1."""
    a = abs(x)
    sc = 1.0 + a
    width, acc = 4e-16 * sc, 2e-16 * sc
    dm = mu_k - mu_s
    lo, hi = 0.0, a
    g_prev = math.inf
    for it in range(200):
        e = e1 if it == 0 and e1 >= 0.0 else math.exp(-w * ivs)
        g = w + lam * (mu_s + dm * (1.0 - e) + visc * w) - a
        if g == 0.0:
            return math.copysign(w, x), True, w, e
        dg = 1.0 + lam * (dmvs * e + visc)
        if g > 0:
            hi = w
        else:
            lo = w
        wn = w - g / dg
        r = g * imono
        if lo <= wn <= hi and M2 * r * r <= 2.0 * dg * acc:
            return math.copysign(wn, x), True, w, e
        slow = abs(g) > 0.5 * g_prev
        g_prev = abs(g)
        if slow or not lo < wn < hi:
            wn = 0.5 * (lo + hi)
        if hi - lo <= width:
            return math.copysign(wn, x), True, w, e
        w = wn
    return math.copysign(w, x), False, w, 0.0


def stribeck_constants(q: np.ndarray, lam: np.ndarray) -> None:
    """Columns 4..7 of the Stribeck rows of the node table ``q`` (columns μ_s, μ_k, v_s, viscous):
    1/v_s, (μ_k − μ_s)/v_s, 1/(1 − λγ) with γ = max(0, (μ_s − μ_k)/v_s − viscous), and
    M₂ = λ|μ_k − μ_s|/v_s² (the bounds of :func:`_stribeck_warm`), in place."""
    mu_s, mu_k, vs, visc = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    dm = mu_k - mu_s
    q[:, 4] = 1.0 / vs
    q[:, 5] = dm / vs
    q[:, 6] = 1.0 / (1.0 - lam * np.maximum(0.0, -dm / vs - visc))
    q[:, 7] = lam * np.abs(dm) / (vs * vs)


def linear_drop_constants(q: np.ndarray, lam: np.ndarray) -> None:
    """Columns 4..7 of the LinearDrop rows of the node table ``q`` (columns μ_s, μ_k, v_s, viscous): λμ_s,
    λμ_k and the reciprocals of the ramp's and the kinetic piece's denominators 1 − λ((μ_s − μ_k)/v_s −
    viscous) and 1 + λ viscous, in place, by the expressions of
    :meth:`drill.model.friction.LinearDrop.pieces_at` (so the node step is the law's, bit for bit)."""
    mu_s, mu_k, vs, visc = q[:, 0].copy(), q[:, 1].copy(), q[:, 2].copy(), q[:, 3].copy()
    q[:, 4] = lam * mu_s
    q[:, 5] = lam * mu_k
    q[:, 6] = 1.0 / (1.0 - lam * ((mu_s - mu_k) / vs - visc))
    q[:, 7] = 1.0 / (1.0 + lam * visc)


@nb.njit(inline="always", **_OPTS)
def _linear_drop(x, convex, ts, tk, ir, ik):
    """J_λ x of LinearDrop from the constants of :func:`linear_drop_constants`: sgn(x) max(0, min(r_1, r_2))
    (``convex``: μ_k <= μ_s; else the max), r_1 = (|x| − λμ_s)/ramp denominator, r_2 = (|x| − λμ_k)/kinetic
    denominator (the law's branch-free closed form)."""
    a = abs(x)
    r1 = (a - ts) * ir
    r2 = (a - tk) * ik
    w = min(r1, r2) if convex else max(r1, r2)
    return math.copysign(max(w, 0.0), x)


@nb.njit(cache=True, nogil=True, boundscheck=False, fastmath={"reassoc", "nsz", "contract"})
def _energy(M, P, wM, wP):
    """Σ wM M² + wP P² (reassociated: several accumulators, the sum differs by rounding only)."""
    en = 0.0
    for i in range(M.size):
        en += wM[i] * (M[i] * M[i]) + wP[i] * (P[i] * P[i])
    return en


@nb.njit(**_OPTS)
def resolvent(kind, q, x, lam):
    """(J_λ x, ok) of the law ``kind`` with the parameters ``q`` (module docstring)."""
    if kind == COULOMB:
        t = lam * q[0]
        p = x - min(max(x, -t), t)
        if q[1] != 0.0:
            p = p / (1.0 + lam * q[1])
        return p, True
    if kind == STRIBECK:
        return _stribeck(x, lam, q[0], q[1], q[2], q[3])
    if kind == LINEAR_DROP:
        y = _linear_drop(x, q[1] <= q[0], lam * q[0], lam * q[1], 1.0 / (1.0 - lam * ((q[0] - q[1]) / q[2] - q[3])),
                         1.0 / (1.0 + lam * q[3]))
        return y, x == x
    return x, True


def pass_runs(ip: np.ndarray, kind: np.ndarray) -> np.ndarray:
    """The runs of a pass's table (entries sorted by kind, then packet index): rows (m0, m1, j0, kind) of
    entries m0..m1 − 1 of one kind at the consecutive packet indices j0, j0 + 1, ... (so the compiled pass
    reads P, M and the parameters at unit stride: loops the compiler vectorises)."""
    rows = []
    for m in range(ip.size):
        if rows and rows[-1][3] == kind[m] and ip[m] == rows[-1][2] + (m - rows[-1][0]):
            rows[-1][1] = m + 1
        else:
            rows.append([m, m + 1, int(ip[m]), int(kind[m])])
    return np.array(rows, np.int64).reshape(-1, 4)


@nb.njit(**_OPTS)
def _pass(P, M, runs, mo, qT, lam, warm, dbuf):
    """One friction pass: at entry m the packets P[j], M[j + mo] (v = their mean; j from the runs of
    :func:`pass_runs`) take the node step v ← (I + λ_m F_m)⁻¹ v and both lose d = v − v_new (kept in
    dbuf[m]): Coulomb (qT = level, viscous), Stribeck (warm-started Newton, :func:`_stribeck_warm`),
    LinearDrop (min of the pieces' roots; LINEAR_RISE the max; the constants of :func:`linear_drop_constants`).
    ``qT`` holds the parameters column-major (qT[c, m]); each run works on unit-stride views (the closed
    forms vectorise).  Returns STATUS_OK, STATUS_NO_ROOT (a Stribeck root not found) or STATUS_NODE_INPUT
    (its argument not finite)."""
    for r in range(runs.shape[0]):
        m0, m1, j0, kd = runs[r, 0], runs[r, 1], runs[r, 2], runs[r, 3]
        n = m1 - m0
        p, mm, db = P[j0:j0 + n], M[j0 + mo:j0 + mo + n], dbuf[m0:m1]
        if kd == LINEAR_DROP or kd == LINEAR_RISE:
            ts, tk, ir, ik = qT[4, m0:m1], qT[5, m0:m1], qT[6, m0:m1], qT[7, m0:m1]
            if kd == LINEAR_DROP:
                for t in range(n):
                    v = (p[t] + mm[t]) * 0.5
                    a = abs(v)
                    w = min((a - ts[t]) * ir[t], (a - tk[t]) * ik[t])
                    d = v - math.copysign(max(w, 0.0), v)
                    db[t] = d
                    p[t] -= d
                    mm[t] -= d
            else:
                for t in range(n):
                    v = (p[t] + mm[t]) * 0.5
                    a = abs(v)
                    w = max((a - ts[t]) * ir[t], (a - tk[t]) * ik[t])
                    d = v - math.copysign(max(w, 0.0), v)
                    db[t] = d
                    p[t] -= d
                    mm[t] -= d
        elif kd == COULOMB:
            lv, vi, lm = qT[0, m0:m1], qT[1, m0:m1], lam[m0:m1]
            for t in range(n):
                v = (p[t] + mm[t]) * 0.5
                tt = lm[t] * lv[t]
                d = v - (v - min(max(v, -tt), tt)) / (1.0 + lm[t] * vi[t])
                db[t] = d
                p[t] -= d
                mm[t] -= d
        else:
            st = _stribeck_block(p, mm, db, qT, lam, warm, m0, n)
            if st != STATUS_OK:
                return st
    return STATUS_OK


#: the Stribeck sweeps: numpy's error model (IEEE division, no zero test) so that the loops vectorise; every
#: divisor there is >= 1 − λγ > 0 (:func:`drill.numerics.layered.check_node_steps`)
_VEC = dict(cache=True, nogil=True, boundscheck=False, error_model="numpy")


@nb.njit(**_VEC)
def _stribeck_start(p, mm, mu_s, mu_k, visc, dmvs, lm, wp, ep, X, W, K):
    """Sweep (1) of :func:`_stribeck_block` over the entries t: X = v = (p + mm)/2; the stuck test
    |v| <= λμ_s (K = −1); else the warm start w₀ = w_p − g(w_p)/g'(w_p) of :func:`_stribeck_warm` (its
    float operations), a candidate (K = 1, W = w₀) when w_p > 0 and 0 < w₀ < |v|, else K = 0 (W = 0).
    Branch-free (selects).  Returns True when some v is NaN."""
    bad = False
    for t in range(X.size):
        v = (p[t] + mm[t]) * 0.5
        a = abs(v)
        bad |= a != a
        ms, l, w0, e0, vi = mu_s[t], lm[t], wp[t], ep[t], visc[t]
        g0 = w0 + l * (ms + (mu_k[t] - ms) * (1.0 - e0) + vi * w0) - a
        w = w0 - g0 / (1.0 + l * (dmvs[t] * e0 + vi))
        w = w if w0 > 0.0 else -1.0
        slide = a > l * ms
        cand = slide & (0.0 < w) & (w < a)
        X[t] = v
        W[t] = w if cand else 0.0
        K[t] = 1.0 if cand else (0.0 if slide else -1.0)
    return bad


@nb.njit(**_VEC)
def _stribeck_exp(W, ivs, E):
    """Sweep (2) of :func:`_stribeck_block`: E = e^{−W/v_s} (independent calls, no branch between them)."""
    for t in range(W.size):
        E[t] = math.exp(-W[t] * ivs[t])


@nb.njit(**_VEC)
def _stribeck_newton(p, mm, db, mu_s, mu_k, visc, dmvs, imono, M2, lm, wp, ep, X, W, E, K):
    """Sweep (3) of :func:`_stribeck_block`: at the stuck entries d = v; at the candidates g(w₀), g'(w₀) and
    the Newton step w₀ − g/g', accepted exactly where :func:`_stribeck_warm` accepts it at its first
    iteration (g = 0; or the step inside the bracket [0, w₀] (g > 0) / [w₀, |v|] and certified,
    M₂(g/m)² <= 2 g' 2e-16(1 + |v|)), then d = v − sgn(v) w and the node's (w₀, e) kept; the others
    (K = 0, or a candidate not accepted) get K = 2 and d = 0.  p, mm ← p, mm − d.  Branch-free.
    Returns the number of entries with K = 2."""
    nslow = 0
    for t in range(X.size):
        w, e, v, k = W[t], E[t], X[t], K[t]
        a = abs(v)
        ms, l, vi = mu_s[t], lm[t], visc[t]
        g = w + l * (ms + (mu_k[t] - ms) * (1.0 - e) + vi * w) - a
        dg = 1.0 + l * (dmvs[t] * e + vi)
        wn = w - g / dg
        r = g * imono[t]
        acc = 2e-16 * (1.0 + a)
        inside = (0.0 <= wn) & (wn <= w) if g > 0 else (w <= wn) & (wn <= a)
        ok = (k > 0.0) & ((g == 0.0) | (inside & (M2[t] * r * r <= 2.0 * dg * acc)))
        vn = math.copysign(w if g == 0.0 else wn, v)
        d = v if k < 0.0 else (v - vn if ok else 0.0)
        db[t] = d
        p[t] -= d
        mm[t] -= d
        wp[t] = w if ok else wp[t]
        ep[t] = e if ok else ep[t]
        slow = (k >= 0.0) & (not ok)
        K[t] = 2.0 if slow else k
        nslow += slow
    return nslow


@nb.njit(**_OPTS)
def _stribeck_block(p, mm, db, qT, lam, warm, m0, n):
    """The Stribeck entries m = m0..m0 + n − 1 of a pass (packets p[t], mm[t], t = m − m0):
    :func:`_stribeck_warm` at every entry, bit for bit (the same float operations in the same order), in
    sweeps over the entries that keep the common case free of branches, vectorised, and let the
    exponentials of independent entries overlap: (1) :func:`_stribeck_start` (the stuck test |v| <= λμ_s,
    closed form, no Newton; the warm start from the node's last (w, e), no exponential), (2)
    :func:`_stribeck_exp` (one exponential per sliding entry), (3) :func:`_stribeck_newton` (the first
    Newton step, certified), (4) the entries left (a start outside the bracket, a step not certified, an
    input not finite: rare) by :func:`_stribeck_warm` itself from the same state.  ``warm`` (6, entries of
    the pass): rows 0, 1 the nodes' last (w, e), rows 2..5 the sweeps' scratch.  Returns STATUS_OK, STATUS_NO_ROOT or
    STATUS_NODE_INPUT as :func:`_pass`."""
    m1 = m0 + n
    X, W, E, K = warm[2, :n], warm[3, :n], warm[4, :n], warm[5, :n]
    mu_s, mu_k, visc, ivs, dmvs, imono, M2 = (qT[0, m0:m1], qT[1, m0:m1], qT[3, m0:m1], qT[4, m0:m1], qT[5, m0:m1],
                                              qT[6, m0:m1], qT[7, m0:m1])
    lm, wp, ep = lam[m0:m1], warm[0, m0:m1], warm[1, m0:m1]
    if _stribeck_start(p, mm, mu_s, mu_k, visc, dmvs, lm, wp, ep, X, W, K):
        return STATUS_NODE_INPUT
    _stribeck_exp(W, ivs, E)
    if _stribeck_newton(p, mm, db, mu_s, mu_k, visc, dmvs, imono, M2, lm, wp, ep, X, W, E, K) == 0:
        return STATUS_OK
    for t in range(n):                      # (4)
        if K[t] == 2.0:
            m = m0 + t
            v = X[t]
            if W[t] > 0.0:                  # a candidate whose first step was not accepted: go on from w₀, e
                vn, ok, wp[t], ep[t] = _stribeck_newton_from(v, lam[m], qT[0, m], qT[1, m], qT[3, m], qT[4, m],
                                                             qT[5, m], qT[6, m], qT[7, m], W[t], E[t])
            else:
                vn, ok, wp[t], ep[t] = _stribeck_warm(v, lam[m], qT[0, m], qT[1, m], qT[3, m], qT[4, m], qT[5, m],
                                                      qT[6, m], qT[7, m], wp[t], ep[t])
            if not ok:
                return STATUS_NO_ROOT if v - v == 0.0 else STATUS_NODE_INPUT
            d = v - vn
            db[t] = d
            p[t] -= d
            mm[t] -= d
    return STATUS_OK


@nb.njit(**_OPTS)
def _pass_work(P, M, runs, mo, wd, dbuf):
    """The friction work Σ wd d v_new of the pass just taken (v_new the mean of its packets now)."""
    work = 0.0
    for r in range(runs.shape[0]):
        m0, m1, off = runs[r, 0], runs[r, 1], runs[r, 2] - runs[r, 0]
        for m in range(m0, m1):
            j = m + off
            work += wd[m] * (dbuf[m] * ((P[j] + M[j + mo]) * 0.5))
    return work


@nb.njit(**_OPTS)
def prepare(P, M, je, js, jr, jtu, jtd, runs, qT, lam, wd, warm, tw_m, tw_s, dbuf, cruns, cqT, clam, cwd, cwarm, cbuf,
            with_work):
    """The first half of a step of the layered scheme, before the top and the bit, in place on P = w⁺, M = w⁻
    (:meth:`drill.numerics.layered.LayeredString._prepare` and :func:`run`): the transport (w⁺ one node up,
    w⁻ one node down), the cell pass (:func:`_pass` on the packets P[j], M[j + 1] that crossed in a cell:
    tables c*), the scattering at the joints (upper nodes ``je``, lower ``js``; r, t⁺, t⁻ = ``jr``, ``jtu``,
    ``jtd``), the node pass (on P[j], M[j]; the joints' lower nodes ``tw_s`` take the correction of their
    damped upper node, table index ``tw_m``).  Returns (status, friction work of the two passes (0 unless
    ``with_work``)); on a failed pass (status != STATUS_OK) the state is partly updated."""
    K = P.size
    for i in range(K - 1):
        P[i] = P[i + 1]
    for i in range(K - 1, 0, -1):
        M[i] = M[i - 1]
    st = _pass(P, M, cruns, 1, cqT, clam, cwarm, cbuf)
    if st != STATUS_OK:
        return st, 0.0
    work = _pass_work(P, M, cruns, 1, cwd, cbuf) if with_work else 0.0
    for m in range(je.size):
        e, s = je[m], js[m]
        a, b = M[e], P[s]
        P[e] = jr[m] * a + jtu[m] * b
        M[s] = jtd[m] * a - jr[m] * b
    st = _pass(P, M, runs, 0, qT, lam, warm, dbuf)
    if st != STATUS_OK:
        return st, 0.0
    if with_work:
        work += _pass_work(P, M, runs, 0, wd, dbuf)
    for i in range(tw_m.size):
        d = dbuf[tw_m[i]]
        P[tw_s[i]] -= d
        M[tw_s[i]] -= d
    return STATUS_OK, work


@nb.njit(**_OPTS)
def run(k0, n, h, P, M, je, js, jr, jtu, jtd, runs, qT, lam, wd, warm, tw_m, tw_s, dbuf,
        cruns, cqT, clam, cwd, cwarm, cbuf, wM, wP, bkind, bq, ckind, cqb, lam_bc, J, aB, Gam, Jt, Ztop,
        kap, mode, vin, rr, ki, with_energy, state, Y, Z, U, ST, SU, DI, E, I, V):
    """Steps k = k0 + 1..k0 + n of the layered scheme (module docstring) in place on the invariants P = w⁺,
    M = w⁻; ``state`` = [y, z] at entry and exit.  The node pass (:func:`_pass`) on P[j], M[j] (tables runs,
    qT, lam, wd, warm; ``tw_m``, ``tw_s``: the joints' damped upper nodes (table index) and the lower node
    that takes the same correction, via ``dbuf``), the cell pass on the packets P[j], M[j + 1] that crossed
    in a cell (its tables c*); the friction work (:func:`_pass_work`) only ``with_energy`` (DI is then the
    bit's work alone); the bit law (``bkind``, ``bq``) and the bit's half
    cell (``ckind``, ``cqb``, λ = ``lam_bc``).  mode 0: v_k = vin[k]; mode 1: the PI family (κ = ``kap``, k_i = ``ki``, target rr,
    writing E = r − z, I and V).  Writes Y, Z, U (y, z, the applied traction), SU (−h u z), DI (friction
    work) and, with ``with_energy``, ST (E_k) at index k.  Returns (status, k): STATUS_OK and k0 + n, or the
    failing step (STATUS_NONFINITE: a non-finite energy, work, velocity or torque; STATUS_NO_ROOT: a
    Stribeck resolvent that did not converge; STATUS_BIT_INPUT / STATUS_NODE_INPUT: the argument of the
    bit's / a node's resolvent is not finite); the arrays are indexed by the sample k."""
    K = P.size
    y, z = state[0], state[1]
    Jh = J / h
    Jt_h = Jt / h
    ab = Jh + aB
    lam_b = 1.0 / ab
    for k in range(k0 + 1, k0 + n + 1):
        # transport, the cell pass, the scattering at the joints, the node pass
        st, work_fd = prepare(P, M, je, js, jr, jtu, jtd, runs, qT, lam, wd, warm, tw_m, tw_s, dbuf, cruns, cqT,
                              clam, cwd, cwarm, cbuf, with_energy)
        if st != STATUS_OK:
            state[0], state[1] = y, z
            return st, k
        # the top input and the top (u = κ z + v)
        w = P[0]
        if mode == 1:
            vk = -kap * rr[k] - ki * I[k - 1]
            V[k] = vk
        else:
            vk = vin[k]
        if Jt != 0.0:
            den = Jt_h + Ztop + kap
            zk = (Jt_h * z + Ztop * w) / den + (-1.0 / den) * vk
            uk = kap * zk + vk
            M[0] = 2.0 * zk - P[0]
        else:
            den = 1.0 + kap / Ztop
            zk = w / den + (-1.0 / (Ztop * den)) * vk
            uk = kap * zk + vk
            M[0] = zk - uk / Ztop
        z = zk
        # the bit: implicit Euler by the law's resolvent, then the bit's half cell
        w_in = M[K - 1]
        x = (Jh * y + aB * w_in) / ab
        if not (x - x == 0.0):               # a NaN or inf reaching the bit: named as such, not as a root
            state[0], state[1] = y, z
            return STATUS_BIT_INPUT, k
        y1, ok = resolvent(bkind, bq, x, lam_b)
        if not ok:
            state[0], state[1] = y, z
            return STATUS_NO_ROOT, k
        yn = y1
        if ckind != NONE:
            yn, ok = resolvent(ckind, cqb, y1, lam_bc)
            if not ok:
                state[0], state[1] = y, z
                return STATUS_NO_ROOT, k
        y = yn
        P[K - 1] = 2.0 * y - w_in
        work = h * (y1 * (x - y1) + y * (y1 - y)) * ab / Gam + work_fd
        Y[k], Z[k], U[k], SU[k], DI[k] = y, z, uk, -h * uk * z, work
        en = 0.0
        if with_energy:
            en = _energy(M, P, wM, wP) + J * y * y / (2.0 * Gam) + 0.5 * Jt * z * z
            ST[k] = en
        if mode == 1:
            E[k] = rr[k] - z
            I[k] = I[k - 1] + h * E[k]
        if not (math.isfinite(en) and math.isfinite(uk) and math.isfinite(work) and math.isfinite(y)
                and math.isfinite(z)):
            state[0], state[1] = y, z
            return STATUS_NONFINITE, k
    state[0], state[1] = y, z
    return STATUS_OK, k0 + n
