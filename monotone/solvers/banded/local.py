"""The local passes of :class:`monotone.solvers.banded.BandedInclusion` (its module docstring, "Local passes"
and "Special entries"): the rows whose residual exceeds the tolerance in clusters, each restricted
problem on a window around its cluster (the outside held fixed) solved exactly by the chain method
of :mod:`monotone.solvers.banded.chain` -- with special entries by block Gauss-Seidel between chain segments and
their scalar resolvents -- or by the inclusion itself without windows; a pass is accepted by the
caller only as a record of ‖R‖.  Functions of the inclusion ``inc`` (its data, read only, and its
work vectors); and :func:`law_hooks`, the one place where the banded engine asks a scalar law for
anything."""
from __future__ import annotations

import numpy as np

from monotone.errors import ConvergenceError
from monotone.laws.scalar import ScalarLaw

__all__ = ["law_hooks", "group_gamma", "gamma_positive", "window_pass", "chain_special", "chain_window", "restrict", "as_slice",
           "CHAIN_STORE", "CHAIN_TUBE", "CHAIN_FIRST_STORE", "CHAIN_FIRST_MU",
           "SPECIAL_SWEEPS"]

_EPS = np.finfo(float).eps

CHAIN_STORE = 4_000_000
"""Most breakpoints the chain method of a local pass may store (two float64 arrays of this length,
64 MB): beyond it the pass is solved by the iterative method instead."""
CHAIN_TUBE = 1e5
"""The local passes first run :func:`monotone.solvers.banded.chain.chain_solve` on the tube y ± CHAIN_TUBE·r
(r the largest row residual in the window, in velocity units) within the comparison box: short maps
when the iterate is already close, and the result counts only if certified (inside the tube);
otherwise the box itself.  Measured over the 2000-step benchmark run at 1e5 cells, two steppers
stepped alternately in one process (paired CPU ratios against 1e4): 1e3 1.18, 1e5 0.90, 3e5 0.92,
1e6 0.97; the box alone (0) took 13-59 ms per dumped worst step where 1e4 took 11-30 ms."""
CHAIN_FIRST_STORE = 4
"""Most breakpoints per entry the chain method of a cold start's first pass may store (issue 25's
random two-block problem stores ~1.2 per entry; the drill benchmark string at 1e5 cells and
Δt = 1e-3 needs more than 40 from the law-free start, where one Newton iteration first is cheaper)."""
CHAIN_FIRST_MU = 1e-3
"""A cold start's first pass is the chain method only where the laws' steps μ_i = Γ_i c_i (median)
are at least this: then the laws move the law-free start by much, and Newton needs many iterations
to find their pieces (issue 25's random two-block problem: μ 0.016-0.13, 10-16 iterations; one
chain pass instead); with small μ one Newton iteration from the law-free start does (the bench's
drill-like resolvent at λ = 0.5/N: μ 2e-6, 1 iteration, 4.8 ms against 9.5 ms with the chain
first)."""
CHAIN_FIRST_KCAP = 12
"""A cold start's first pass runs the chain method on the adaptive tube
(:func:`monotone.solvers.banded.chain.chain_solve` with ``kcap``): within the comparison box, each
map keeps only this many breakpoints around the centre (0, where the comparison box is centred),
so the pass costs O(n kcap) whatever the box; its result is taken even where not certified (if it
left its tube in few entries, :data:`CHAIN_FIRST_EXITS`), and the windows of the next pass
(``window_pass(fix=True)``) correct it.  Issue 25's random two-block problem at λ = 5 and 50 keeps
34 and 130 breakpoints per map in the box (15 and 58 ms at 5e4 entries); with kcap 16 the tube
certifies in one pass (13-16 ms), with 12 about half the time, with 8 never, but then only 33-69
rows are violated, in clusters that one round of windows of ±32 corrects (8-9 ms and ~1 ms; with
4: 6 ms, 1200 rows in ~260 windows).  Measured in one process on the loaded machine, banded solves
per solve for kcap 8 / 12 / 16: λ = 2 12.2-13.5 / 10.4-10.8 / 11.2-11.4, λ = 50 12.6-12.9 /
12.8-12.9 / 14.8-14.9, weights in [0.1, 10] at λ = 0.5 10.3-11.2 / 9.2-10.2 / 9.3-9.4 (λ = 5:
11.9-12.5 / 13.1-16.4 / 14.6-18.9, within the noise)."""
CHAIN_FIRST_PASSES = 1
"""Passes on the adaptive tube (a further one centred on the previous one's result)."""
CHAIN_FIRST_EXITS = 1 / 64
"""The uncertified result of that pass is taken only where it left its tube in at most this
fraction of the entries (issue 25's random problem at λ = 5, 50: 0.1 %; a weakly dominant chain,
whose errors reach far past the windows, more): else the box as before."""
CHAIN_FIX_WINDOW = 32
"""Half-width of the windows of the passes after an adaptive first pass (``window_pass(fix=True)``)."""
CHAIN_FIX_KCAP = 16
"""Breakpoints per map of those windows' adaptive tubes (around the iterate; the box where missed)."""
SPECIAL_SWEEPS = 30
"""Most block Gauss–Seidel sweeps of a local pass with special entries (:func:`chain_special`)."""


# ------------------------------------------------------------------------------------------------
# the one place where the banded engine touches the interface of a scalar law
# ------------------------------------------------------------------------------------------------
def law_hooks(law: ScalarLaw):
    """(resolvent, slope, gamma, exact) of a scalar law, as used by :class:`BandedInclusion`.

    ``resolvent(z, mu)`` = (I + mu F)⁻¹ z elementwise for a scalar mu > 0 (the law's public
    ``resolvent_batch``); ``slope(z, mu, p)`` = an element of d/dz (I + mu F)⁻¹ z in [0, 1] at z
    (p the resolvent value): the law's ``resolvent_slope`` hook where its class defines one
    (Coulomb, Zero, the smooth laws, Stribeck: 0 on the sticking set), else a forward difference of the
    resolvent (exact to rounding on the pieces of a piecewise-linear law), >= 0 (> 1 possible for a
    non-monotone law: the γ-shifted slope J'/(1 + μγ) is in [0, 1]);
    ``gamma`` = the monotonicity defect (F + γI monotone; 0 for monotone laws): a number, or for a
    law with array parameters whose entries' defects differ (:meth:`ScalarLaw.defects`) an array
    of them (the γ-shift is then entrywise);
    ``exact`` = the resolvent is a closed form.
    The only place where this module asks a law for anything (the laws' public interface)."""
    gamma = group_gamma(law.defects() if not law.monotone else 0.0)

    def resolvent(z, mu):
        return law.resolvent_batch(z, mu)

    if type(law).resolvent_slope is not ScalarLaw.resolvent_slope:   # the law's own slope hook
        def slope(z, mu, p):                  # > 1 for a non-monotone law: clipped after the γ-shift
            return np.maximum(np.asarray(law.resolvent_slope(z, mu), dtype=float), 0.0)
    else:
        def slope(z, mu, p):                  # one-sided difference, flat on vertical pieces of the graph
            lo, hi = law.bounds(p)
            dz = 1e-6 * np.abs(z) + 1e-300
            zz = z + dz
            dz = zz - z                       # the representable increment
            P = np.clip((resolvent(zz, mu) - p) / dz, 0.0, 1.0)
            P[hi > lo] = 0.0                  # p on a vertical piece of the graph: J is flat there
            return P
    return resolvent, slope, gamma, bool(getattr(law, "exact_resolvent", False))


def group_gamma(g):
    """A group's γ (:func:`law_hooks`): a number where its entries share it, else the array of them."""
    if np.ndim(g) == 0:
        return float(g)
    g = np.asarray(g, dtype=float)
    if g.size == 0:
        return 0.0
    return float(g.flat[0]) if np.all(g == g.flat[0]) else g


def gamma_positive(g) -> bool:
    """Whether a group's γ (a number or an array) is > 0 anywhere (its entries need the γ-shift)."""
    return bool(g > 0) if not isinstance(g, np.ndarray) else bool(np.any(g > 0))


def window_pass(inc, u, b, e, thr_rows: float, cap: int, wide: bool = False, first: bool = False,
                fix: bool = False):
    """One round of local passes: the entries whose row residual |(s e)_j|/H_jj exceeds
    ``thr_rows``, grouped in clusters (gaps > 2·window), each solved on the window of its
    cluster ± ``window`` entries with the outside held fixed (the restricted problem is again
    of the form (R), strongly convex: a principal block of H̃; solved by this class without
    windows).  Returns (u with the windows replaced, iterations, windows) or None when the
    residual is not local (the windows cover more than a quarter of the entries; with ``wide``
    and the exact chain method any part) or a window solve fails.  ``first``: a cold start's pass
    before any Newton iteration -- the chain method only, with at most :data:`CHAIN_FIRST_STORE`
    breakpoints per entry (where the chain's maps grow longer, e.g. a weakly dominant H, Newton
    first is cheaper), else None; on a chain without special entries that pass is the adaptive
    tube (:data:`CHAIN_FIRST_KCAP`), its result returned even where not certified (the caller's
    record test and certificate judge it).  ``fix``: a pass after such a first pass -- windows of
    :data:`CHAIN_FIX_WINDOW` entries either side of the clusters, all solved in one compiled call
    (:func:`monotone.solvers.banded.chain.chain_windows`, adaptive tubes around the iterate): the
    first pass leaves the inclusion violated only in the rows where its result left the tube, and
    the error it leaves is local (issue 25's random problem at λ = 5 and 50: 33-69 such rows, all
    corrected by one round of windows of ±32)."""
    n = inc.n
    if e is None:                         # (a cold start's first pass: the whole chain, no tube)
        return _whole_chain_first(inc, u, b)
    fix = fix and inc._chain is not None and inc._spec_idx.size == 0 and len(inc._bands_y) == 2
    w = inc.window if inc.window is not None else n     # (no local passes: the cold start's pass covers all)
    if fix:
        w = CHAIN_FIX_WINDOW
    limit = n if (wide and inc._chain is not None) else n // 4
    if inc._k is not None:
        if inc._idx is None:
            inc._idx = np.empty(n, np.int64)
        idx = inc._idx
        cnt = inc._k.rows_above(inc.s, e, inc._hdinv, thr_rows, limit, idx)
        if cnt < 0:
            return None                   # the windows would cover more than the limit
        bad = idx[:cnt]
    else:
        bad = np.flatnonzero(np.abs(inc.s * e) * inc._hdinv > thr_rows)
    if bad.size == 0:
        return None
    cuts = np.flatnonzero(np.diff(bad) > 2 * w) + 1
    wins = [(max(0, int(c[0]) - w), min(n, int(c[-1]) + w + 1)) for c in np.split(bad, cuts)]
    if sum(hi - lo for lo, hi in wins) > limit:
        return None
    u2 = inc._new()
    u2[:] = u
    s, bands = inc.s, inc._bands_y
    if fix:
        node, off, tu, tlo, thi, tq, f0 = inc._chain
        y = np.divide(u, s)
        starts = np.array([lo for lo, _ in wins], dtype=np.int64)
        stops = np.array([hi for _, hi in wins], dtype=np.int64)
        inc._chain_mod.chain_windows(bands[0], bands[1], np.ascontiguousarray(b, dtype=float), inc._chain_c, s, f0,
                                     node, off, tu, tlo, thi, tq, y, starts, stops, CHAIN_FIX_KCAP)
        np.multiply(s, y, out=u2)
        return u2, len(wins), len(wins)
    iters = 0
    for lo, hi in wins:
        bw = b[lo:hi].copy()
        for k in range(1, len(bands)):                # the coupling to the entries held fixed
            ek = bands[k]
            for j in range(lo, min(lo + k, hi)):      # rows coupled to entries left of the window
                if j - k >= 0:
                    bw[j - lo] -= ek[j - k] * (u2[j - k] / s[j - k])
            for j in range(max(hi - k, lo), hi):      # ... and right of it
                if j + k < n:
                    bw[j - lo] -= ek[j] * (u2[j + k] / s[j + k])
        yw = u2[lo:hi] / s[lo:hi]
        if inc._chain is not None:
            rmax = float(np.max(np.abs(s[lo:hi] * e[lo:hi]) * inc._hdinv[lo:hi]))
            yc = chain_special(inc, lo, hi, bw, yw, CHAIN_TUBE * rmax,
                               CHAIN_FIRST_STORE * (hi - lo) + 64 if first else CHAIN_STORE, first=first,
                               accept=first)
            if yc is not None:
                u2[lo:hi] = s[lo:hi] * yc
                iters += 1
                continue
        if first:
            return None
        sub = restrict(inc, lo, hi, 4 * cap)
        try:
            r = sub.solve(bw, y0=yw)
        except ConvergenceError:
            return None
        u2[lo:hi] = s[lo:hi] * r.value
        iters += r.iterations
    return u2, iters, len(wins)


def _whole_chain_first(inc, u, b):
    """:func:`window_pass` with ``first`` over the whole chain, the start ``u`` not looked at
    (no residual: the adaptive tube about 0, else the box within :data:`CHAIN_FIRST_STORE`)."""
    if inc._chain is None:
        return None
    n = inc.n
    yc = chain_special(inc, 0, n, np.array(b, dtype=float), u / inc.s, 0.0, CHAIN_FIRST_STORE * n + 64, first=True,
                       accept=True)
    if yc is None:
        return None
    u2 = inc._new()
    np.multiply(inc.s, yc, out=u2)
    return u2, 1, 1


def chain_special(inc, lo: int, hi: int, bw: np.ndarray, yw: np.ndarray, delta: float, store: int = CHAIN_STORE,
                  first: bool = False, accept: bool = False):
    """The restricted problem on lo..hi−1 by the chain method (:meth:`_chain_window`); with
    special entries in the window (module docstring, "Special entries") by block Gauss–Seidel:
    the tabled segments between them by the chain method with the special entries held fixed,
    then each special entry by its exact scalar resolvent with its neighbours held fixed,
    repeated until the special entries change by less than rounding (at most
    :data:`SPECIAL_SWEEPS` sweeps).  None if a chain solve is not certified."""
    sp = inc._spec_idx
    a, b = np.searchsorted(sp, lo), np.searchsorted(sp, hi)
    if a == b:
        return chain_window(inc, lo, hi, bw, yw, delta, store, first, accept)
    loc = sp[a:b] - lo                                  # the special entries of the window
    m = hi - lo
    cuts = np.concatenate([[-1], loc, [m]])
    segs = [(int(cuts[i]) + 1, int(cuts[i + 1])) for i in range(cuts.size - 1) if cuts[i + 1] > cuts[i] + 1]
    d, e = inc._bands_y[0][lo:hi], inc._bands_y[1][lo:hi - 1]
    s = inc.s[lo:hi]
    c = inc.lam * inc.w[lo:hi]
    y = yw.copy()
    for _ in range(SPECIAL_SWEEPS):
        for sa, sb in segs:
            rhs = bw[sa:sb].copy()
            if sa > 0:
                rhs[0] -= e[sa - 1] * y[sa - 1]
            if sb < m:
                rhs[-1] -= e[sb - 1] * y[sb]
            ys = chain_window(inc, lo + sa, lo + sb, rhs, y[sa:sb], delta, store, first)
            if ys is None:
                return None
            y[sa:sb] = ys
        change, size = 0.0, 0.0
        for j in loc:
            t = bw[j]
            if j > 0:
                t -= e[j - 1] * y[j - 1]
            if j < m - 1:
                t -= e[j] * y[j + 1]
            # d_j y + c_j F(s_j y) ∋ t  ⇔  u = s_j y = J_{μF}(s_j t/d_j), μ = c_j s_j/d_j (μγ < 1: H̃_jj > 0)
            mu = c[j] * s[j] / d[j]
            yj = inc._scalar_res(lo + j)(s[j] * t / d[j], mu) / s[j]
            change, size = max(change, abs(yj - y[j])), max(size, abs(yj))
            y[j] = yj
        if change <= 4 * _EPS * size:                  # relative to the entries' size: units-free
            break
    return y

def chain_window(inc, lo: int, hi: int, bw: np.ndarray, yw: np.ndarray, delta: float, store: int = CHAIN_STORE,
                 first: bool = False, accept: bool = False):
    """The restricted problem on lo..hi−1 (right-hand side bw) solved exactly by
    :func:`monotone.solvers.banded.chain.chain_solve`: first on the tube yw ± delta within the comparison box
    (short maps), then, if that result is not certified, on the box itself (always certified
    up to rounding); None if neither is."""
    cm = inc._chain_mod
    node, off, tu, tlo, thi, tq, f0 = inc._chain
    full = lo == 0 and hi == inc.n                 # the whole chain: its kept factorisation and weights
    d, e = inc._bands_y[0][lo:hi], inc._bands_y[1][lo:hi - 1]
    c = inc._chain_c if full else inc._chain_c[lo:hi]
    bw = np.ascontiguousarray(bw)
    Y = cm.chain_box(d, e, bw, c, f0[lo:hi], inc._chain_factor() if full else None)
    y = np.empty(hi - lo)
    args = (d, e, bw, c, inc.s[lo:hi], node[lo:hi], off, tu, tlo, thi, tq)
    if first:
        cen = np.zeros(hi - lo)
        stats: dict = {}
        for k in range(CHAIN_FIRST_PASSES):
            status, _ = cm.chain_solve(*args, -Y, Y, y, (CHAIN_FIRST_KCAP + 2) * (hi - lo) + 64, center=cen,
                                       kcap=CHAIN_FIRST_KCAP, stats=stats,
                                       work=inc.__dict__.setdefault("_chain_work", {}) if full else None)
            if status == 0 or (status == 1 and accept and k + 1 == CHAIN_FIRST_PASSES
                               and stats["exits"] <= CHAIN_FIRST_EXITS * (hi - lo)):
                return y          # (accept: uncertified, a candidate for the caller's record test)
            if status != 1:
                break
            cen = y.copy()
    if delta > 0:
        tlo_, thi_ = np.empty(hi - lo), np.empty(hi - lo)
        cm.chain_tube(np.ascontiguousarray(yw), delta, Y, tlo_, thi_)
        status, _ = cm.chain_solve(*args, tlo_, thi_, y, store)
        if status == 0:
            return y
        if status == 3:
            return None      # (the box holds the tube: its exact maps have at least as many kinks)
    status, _ = cm.chain_solve(*args, -Y, Y, y, store)
    return y if status == 0 else None

def restrict(inc, lo: int, hi: int, max_iter: int) -> "monotone.solvers.banded.BandedInclusion":
    """The inclusion on the entries lo..hi−1 with the others held fixed (their coupling moves to
    the right-hand side, done by the caller), without local passes and with the stopping test in
    rows: a principal block of H̃, so positive definite with no check, and this inclusion's
    metric Γ is valid for it (Gershgorin row sums of a principal block are smaller); built by
    slicing, O(hi − lo)."""
    sub = object.__new__(type(inc))
    sl = slice(lo, hi)
    sub.n, sub.lam, sub.w, sub.s = hi - lo, inc.lam, inc.w[sl], inc.s[sl]
    sub.tol, sub.max_iter, sub.window, sub._kw = inc.tol, int(max_iter), None, inc._kw
    sub._bands_y = [bk[lo:hi - k] for k, bk in enumerate(inc._bands_y)]
    sub._rows = sub._hdinv = inc._hdinv[sl]
    sub._A0, sub._cw = inc._A0[sl], inc._cw[sl]
    sub._sr = np.ascontiguousarray(sub.s * sub._rows)
    sub._laws = inc._laws[sl]
    sub.Hu = [hk[lo:hi - k] for k, hk in enumerate(inc.Hu)]
    sub._Ht = [hk[lo:hi - k] for k, hk in enumerate(inc._Ht)]
    sub.Ht0, sub.c, sub.Gam, sub.Ginv, sub._winv = sub._Ht[0], inc.c[sl], inc.Gam[sl], inc.Ginv[sl], inc._winv[sl]
    sub._cert_dinv, sub.exact, sub._k = (None if inc._cert_dinv is None else inc._cert_dinv[sl]), inc.exact, inc._k
    sub._chain = sub._pwl = None
    sub._free = sub._fact = None
    sub._pool, sub._taken, sub._ginv_c, sub._unit_scale = [], [], inc._ginv_c[sl], inc._unit_scale
    sub._idx = None
    sub._sinv = inc._sinv[sl]
    sub._far = 0.0                                # (no skipping in the restricted problems)
    sub._as = None                                # (no active-set start in the restricted problems)
    sub._units_free = inc._units_free
    sub._hw_max = float(np.max(sub._bands_y[0] / np.sqrt(sub.w)))

    sub.groups, sub._group_laws = [], []
    for (sel, res, slope, mu, g), law in zip(inc.groups, inc._group_laws):
        if isinstance(sel, slice):
            a, b = max(sel.start, lo), min(sel.stop, hi)
            if a < b:
                if law.size is not None and (a, b) != (sel.start, sel.stop):   # a law with array parameters:
                    law = law.take(slice(a - sel.start, b - sel.start))       # those of the entries kept
                    res, slope = law_hooks(law)[:2]
                gs = g if not isinstance(g, np.ndarray) else group_gamma(g[a - sel.start:b - sel.start])
                sub.groups.append((slice(a - lo, b - lo), res, slope, mu, gs))
                sub._group_laws.append(law)
        else:
            keep = (sel >= lo) & (sel < hi)
            idx = sel[keep] - lo
            if idx.size:
                if law.size is not None and not keep.all():
                    law = law.take(keep)
                    res, slope = law_hooks(law)[:2]
                gs = g if not isinstance(g, np.ndarray) else group_gamma(g[keep])
                sub.groups.append((as_slice(idx), res, slope, mu, gs))
                sub._group_laws.append(law)
    return sub


def as_slice(idx: np.ndarray):
    """A contiguous index array as a slice (views instead of gathers)."""
    if idx.size and idx[-1] - idx[0] + 1 == idx.size:
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx
