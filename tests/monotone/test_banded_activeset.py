"""The active-set step of the banded inclusion (monotone.solvers.banded.activeset, issue 25 item 3):
one twisted elimination towards the special entry (a Stribeck or LinearDrop bit, solved by its
scalar resolvent), the stick/slip pattern guessed from the start point and accepted only by the
inclusion residual with an exact selection.

Checked against an independent solve (every stick/slip pattern enumerated on small problems, the
special entry by the law's vectorised resolvent, numpy linear algebra), against the semismooth
Newton method of the same class, on problems with λγ >= 1 that the constructor accepts (the
issue's ZeroDivisionError reproducer among them), with scales (other units), laws varying along
the entries (array parameters), and: the selection is in F(y), the residual is what is reported."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from drill.model.friction import Coulomb, LinearDrop, Stribeck
from monotone.solvers.banded import BandedInclusion


def enumerate_solve(diag, off, laws, w, lam, b, k):
    """y with H y + λ W F(y) ∋ b by enumeration: every pattern (left / stuck / right) of the Coulomb
    entries j != k, the others' linear system with y_k as parameter (numpy), then the scalar
    inclusion of entry k by its law's vectorised resolvent; the consistent patterns' solutions."""
    n = diag.size
    H = np.diag(diag) + np.diag(off, 1) + np.diag(off, -1)
    oth = [j for j in range(n) if j != k]
    sols = []
    for pat in itertools.product((-1, 0, 1), repeat=len(oth)):
        A = H.copy()
        rhs = b.astype(float).copy()
        for j, p in zip(oth, pat):
            lv, vi = laws[j].level, laws[j].viscous
            if p == 0:
                A[j, :] = 0.0
                A[j, j] = 1.0
                rhs[j] = 0.0
            else:
                A[j, j] += lam * w[j] * vi
                rhs[j] -= lam * w[j] * p * lv
        idx = np.array(oth, int)
        if idx.size:
            M = A[np.ix_(idx, idx)]
            a = np.linalg.solve(M, rhs[idx])
            q = np.linalg.solve(M, -A[idx, k])
        else:
            a = q = np.zeros(0)
        P = H[k, k] + H[k, idx] @ q
        B = b[k] - H[k, idx] @ a
        yk = float(laws[k].resolvent(np.array([B / P]), lam * w[k] / P)[0])
        y = np.empty(n)
        y[idx] = a + yk * q
        y[k] = yk
        g = (b - H @ y) / (lam * w)
        ok = True
        for j, p in zip(oth, pat):
            lv, vi = laws[j].level, laws[j].viscous
            tol = 1e-9 * (1 + abs(g[j]))
            if p == 0:
                ok &= abs(g[j]) <= lv + tol
            else:
                ok &= p * y[j] >= -1e-12 and abs(g[j] - (p * lv + vi * y[j])) <= tol
        if ok:
            sols.append(y)
    return sols


def random_problem(rng, n, special):
    off = -rng.uniform(0.1, 2.0, n - 1)
    diag = rng.uniform(0.05, 1.0, n)
    diag[:-1] -= off
    diag[1:] -= off
    w = rng.uniform(0.5, 2.0, n)
    lam = float(rng.uniform(0.2, 3.0))
    laws = [Coulomb(float(rng.uniform(0.0, 1.0)), float(rng.uniform(0.0, 0.2))) for _ in range(n)]
    k = int(rng.integers(n))
    laws[k] = special
    diag[k] += lam * w[k] * float(getattr(special, "gamma", 0.0)) * float(rng.uniform(0.0, 1.2))
    b = rng.normal(0.0, 3.0, n)
    return diag, off, laws, w, lam, b, k


SPECIALS = {"Stribeck": Stribeck(0.6, 0.35, 0.3, 0.02), "LinearDrop": LinearDrop(0.6, 0.35, 0.3, 0.02),
            "steep Stribeck": Stribeck(1.0, 0.5, 0.25), "Coulomb": Coulomb(0.4, 0.1)}


@pytest.mark.parametrize("name", list(SPECIALS))
def test_active_set_step_equals_the_enumerated_solution(name):
    rng = np.random.default_rng(7)
    done = 0
    for trial in range(60):
        n = int(rng.integers(1, 7))
        diag, off, laws, w, lam, b, k = random_problem(rng, n, SPECIALS[name])
        try:
            inc = BandedInclusion([diag, off], laws, w, lam, rows=True, active_set=True)
        except ValueError:                    # H − λWγ not positive definite: refused, as documented
            continue
        y0 = rng.normal(0.0, 1.0, n) * (rng.random(n) < 0.5)
        res = inc.solve(b, y0=y0 if trial % 2 else None)
        sols = enumerate_solve(diag, off, laws, w, lam, b, k)
        assert sols, "the enumeration found no consistent pattern"
        for y in sols:                        # one solution (ties give the same point)
            np.testing.assert_allclose(res.value, y, rtol=0, atol=1e-10 * (1 + np.max(np.abs(y))))
        done += 1
    assert done >= 20


def test_lambda_gamma_at_least_one_is_solved_without_division():
    """Issue 25's reproducer (λγ = 2 with H̃ = 10 − 2 > 0) and random problems with max λγ >= 1 that
    the constructor accepts: solved, to the inclusion residual 1e-10, against the enumeration."""
    law = Stribeck(1, .5, .25)
    r = BandedInclusion([[10.]], [law], [1.], 1., active_set=True).solve([5.])
    y = float(r.value[0])
    assert y > 0 and abs(10 * y + float(law.bounds(np.array([y]))[0][0]) - 5.0) <= 1e-12
    rng = np.random.default_rng(3)
    seen = 0
    for _ in range(200):
        n = int(rng.integers(1, 6))
        diag, off, laws, w, lam, b, k = random_problem(rng, n, law)
        diag = diag * 3.0
        if lam * w[k] * law.gamma < 1.0:
            continue
        try:
            inc = BandedInclusion([diag, off], laws, w, lam, active_set=True)
        except ValueError:
            continue
        res = inc.solve(b)
        (y,) = {tuple(np.round(s, 9)) for s in enumerate_solve(diag, off, laws, w, lam, b, k)}
        np.testing.assert_allclose(res.value, y, rtol=0, atol=1e-9)
        H = np.diag(diag) + np.diag(off, 1) + np.diag(off, -1)
        e = b - H @ res.value - lam * w * res.info["selection"]
        assert np.max(np.abs(e)) <= 1e-10 * (1 + np.max(np.abs(b)))
        seen += 1
    assert seen >= 10


@pytest.mark.parametrize("name", ["Stribeck", "LinearDrop", "Coulomb"])
def test_active_set_step_equals_semismooth_newton_and_its_selection_is_exact(name):
    """Larger problems (n up to 400, scales s != 1: other units; Coulomb levels varying along the
    entries as one law with array parameters): the same point as the semismooth Newton method at a
    tight tolerance; f ∈ F(s y) entrywise and b − H y − λ W f is the residual it reports."""
    rng = np.random.default_rng(11)
    for trial in range(12):
        n = int(rng.integers(20, 400))
        diag, off, laws, w, lam, b, k = random_problem(rng, n, SPECIALS[name])
        if trial % 2:                         # one Coulomb law with array parameters beside the special one
            lv = rng.uniform(0.0, 1.0, n - 1)
            vi = rng.uniform(0.0, 0.2, n - 1)
            arr = Coulomb(lv, vi)
            laws = [arr.entry(i) for i in range(n - 1)]
            laws.insert(k, SPECIALS[name])
        scale = rng.uniform(0.1, 10.0, n) if trial % 3 == 0 else None
        try:
            a = BandedInclusion([diag, off], laws, w, lam, scale, rows=True, active_set=True)
        except ValueError:
            continue
        ref = BandedInclusion([diag, off], laws, w, lam, scale, rows=True, tol=1e-15)
        y0 = rng.normal(0.0, 1.0, n) * (rng.random(n) < 0.5)
        ra, rb = a.solve(b, y0=y0), ref.solve(b, y0=y0)
        sc = 1 + np.max(np.abs(rb.value))
        np.testing.assert_allclose(ra.value, rb.value, rtol=0, atol=1e-10 * sc)
        s = np.ones(n) if scale is None else scale
        f = ra.info["selection"]
        for j in range(n):
            lo, hi = laws[j].bounds(np.array([s[j] * ra.value[j]]))
            assert lo[0] - 1e-12 * (1 + abs(f[j])) <= f[j] <= hi[0] + 1e-12 * (1 + abs(f[j]))
        H = np.diag(diag) + np.diag(off, 1) + np.diag(off, -1)
        e = b - H @ ra.value - lam * w * f
        assert np.max(np.abs(e) / diag) <= 1e-12 * (1 + np.max(np.abs(b) / diag)) * 4
        assert ra.tol <= 1e-9 * (1 + np.linalg.norm(b))


# -- the compiled passes against plain references (the fused passes of issue 25's 1e5-cell figure) --
def _pattern_problem(rng, n):
    """Random one-kink law constants L, an SPD tridiagonal (d, e), b, a point u, a pattern."""
    from monotone.solvers.banded import activeset as AS

    e = -rng.uniform(0.1, 2.0, n - 1)
    d = rng.uniform(0.05, 1.0, n)
    d[:-1] -= e
    d[1:] -= e
    L = np.zeros((n, 10))
    L[:, AS.KU] = 0.0
    lvl = rng.uniform(0.0, 1.0, n)
    L[:, AS.FLO], L[:, AS.FHI] = -lvl, lvl
    L[:, AS.QL] = L[:, AS.QR] = rng.uniform(0.0, 0.2, n)
    c = rng.uniform(0.2, 3.0, n)
    L[:, AS.CI], L[:, AS.MZ], L[:, AS.C] = 1.0 / c, c / d, c
    L[:, AS.WROW], L[:, AS.WCERT] = 1.0 / d, rng.uniform(0.1, 1.0, n)
    b = rng.normal(0.0, 3.0, n)
    u = rng.normal(0.0, 1.0, n) * (rng.random(n) < 0.6)
    return d, e, L, b, u


def _finish_reference(d, e, b, L, state, nchg, k, uk, fk, ipiv, rho, u, f, res, dp, bp, chg, gk):
    """The substitutions, then the residual rows in order (plain Python, the rules of finish)."""
    from monotone.solvers.banded import activeset as AS

    KU, FLO, FHI, QL, QR, CI, MZ, C, WROW, WCERT = range(10)
    n = d.size
    u[k] = uk
    x = uk
    for j in range(k - 1, -1, -1):
        if ipiv[j] > 0:
            x = (rho[j] - e[j] * x) * ipiv[j]
            x = 0.0 if abs(x) < AS._TINY else x
            u[j] = x
        else:
            x = u[j]
    x = uk
    for j in range(k + 1, n):
        if ipiv[j] > 0:
            x = (rho[j] - e[j - 1] * x) * ipiv[j]
            x = 0.0 if abs(x) < AS._TINY else x
            u[j] = x
        else:
            x = u[j]
    changed, crit, c2, seen = 0, 0.0, 0.0, []
    for j in range(n):
        uj = u[j]
        g = b[j] - d[j] * uj
        ab = abs(b[j]) + abs(d[j] * uj)
        for i, ei in ((j - 1, e[j - 1] if j > 0 else 0.0), (j + 1, e[j] if j < n - 1 else 0.0)):
            if 0 <= i < n:
                g -= ei * u[i]
                ab += abs(ei * u[i])
        kj = L[j, KU]
        if j == k and fk == fk:
            fj = fk
        else:
            fj = (L[j, FLO] + L[j, QL] * (uj - kj) if uj < kj else
                  min(max(g * L[j, CI], L[j, FLO]), L[j, FHI]) if uj == kj else L[j, FHI] + L[j, QR] * (uj - kj))
            if j != k:
                sp = state[j]
                if nchg[j] == 0:
                    z = uj + g * L[j, MZ] * L[j, CI]
                    st = 0 if z < kj + L[j, MZ] * L[j, FLO] else (1 if z <= kj + L[j, MZ] * L[j, FHI] else 2)
                elif sp == 1:
                    fi = g * L[j, CI]
                    st = 0 if fi < L[j, FLO] else (2 if fi > L[j, FHI] else 1)
                else:
                    st = (0 if uj < kj else 1) if sp == 0 else (2 if uj > kj else 1)
                if st != sp:
                    seen.append(j)
                    changed += 1
                    state[j] = st
                    nchg[j] += 1
        f[j] = fj
        res[j] = g - L[j, C] * fj
        crit = max(crit, abs(res[j]) * L[j, WROW])
        rr = abs(res[j]) + gk * (ab + abs(L[j, C] * fj))
        c2 += rr * rr * L[j, WCERT]
    return changed, crit, c2, seen


def test_fused_passes_equal_the_passes_they_replace():
    """classify_sweep = classify, then sweep (bit for bit: u, pattern, pivots, P, B; the entries
    recorded are those whose pattern changed to a piece); finish (its
    substitutions and residual rows in one pass each way) = the substitutions, then the rows in
    order: u, f, the residual and the next pattern bit for bit, the certificate's sum to rounding
    (another order), the changed entries as a set; for k at either end and inside."""
    from monotone.solvers.banded import activeset as AS

    rng = np.random.default_rng(25)
    for trial in range(40):
        n = int(rng.integers(1, 60))
        d, e, L, b, u = _pattern_problem(rng, n)
        k = [0, n - 1, int(rng.integers(n))][trial % 3]
        st0 = rng.integers(0, 3, n).astype(np.int64)
        s1, nchg1 = st0.copy(), np.ones(n, np.int64)
        dp1, bp1, piv1, rho1, un1 = (np.zeros(n) for _ in range(5))
        ch1 = AS.classify(d, e, b, u, L, k, s1, nchg1, dp1, bp1)
        P1, B1 = AS.sweep(d, e, b, s1, k, dp1, bp1, piv1, rho1, un1)
        s2, nchg2 = st0.copy(), np.ones(n, np.int64)
        dp2, bp2, piv2, rho2, un2 = (np.zeros(n) for _ in range(5))
        rel = np.full(n, -1, np.int64)
        ch2, nrel, P2, B2 = AS.classify_sweep(d, e, b, u, L, k, s2, nchg2, dp2, bp2, piv2, rho2, un2, rel)
        assert ch1 == ch2 and (P1, B1) == (P2, B2)
        released = np.flatnonzero((st0 != s1) & (s1 != 1) & (np.arange(n) != k))
        assert nrel == released.size and sorted(rel[:nrel].tolist()) == released.tolist()
        oth = np.arange(n) != k
        for a1, a2 in ((s1, s2), (nchg1, nchg2), (piv1, piv2)):
            np.testing.assert_array_equal(a1[oth], a2[oth])
        free = oth & (s1 != 1)
        np.testing.assert_array_equal(rho1[free], rho2[free])
        np.testing.assert_array_equal(un1[oth & (s1 == 1)], un2[oth & (s1 == 1)])
        if not P1 > 0:
            continue
        uk, fk = float(rng.normal()), [np.nan, float(rng.normal())][trial % 2]
        outs = []
        later = rng.random(n) < 0.3                          # entries past their first change
        for fn in (AS.finish, _finish_reference):
            st, nc = s1.copy(), nchg1.copy()
            nc[later] = 1
            uu, f, res, dp, bp = un1.copy(), np.empty(n), np.empty(n), dp1.copy(), bp1.copy()
            chg = np.full(n, -1, np.int64)
            r = fn(d, e, b, L, st, nc, k, uk, fk, piv1, rho1, uu, f, res, dp, bp, chg, AS._GK)
            outs.append((r, uu, f, res, st, chg))
        (r1, u1, f1, e1, st1, chg1), (r2, u2, f2, e2, st2, _) = outs
        assert r1[0] == r2[0] and r1[1] == r2[1]
        assert r1[2] == pytest.approx(r2[2], rel=1e-13, abs=0.0)
        for a1, a2 in ((u1, u2), (f1, f2), (e1, e2), (st1, st2)):
            np.testing.assert_array_equal(a1, a2)
        assert sorted(chg1[:r1[0]].tolist()) == sorted(r2[3])


def _window_reference(js, state, w, k, release_only):
    """The windows of activeset.windows as it was written in numpy (before window_list)."""
    n = state.size
    js = np.sort(js)
    if release_only:
        left = np.zeros(js.size, bool)
        right = np.zeros(js.size, bool)
        left[js > 0] = state[js[js > 0] - 1] == 1
        right[js < n - 1] = state[js[js < n - 1] + 1] == 1
        js = js[(state[js] != 1) & (left | right)]
        if js.size == 0:
            return []
    wins = []
    for grp in np.split(js, np.flatnonzero(np.diff(js) > 2 * w) + 1):
        lo, hi = max(0, int(grp[0]) - w), min(n, int(grp[-1]) + w + 1)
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
        if wins and lo <= wins[-1][1]:
            wins[-1][1] = max(wins[-1][1], hi)
        else:
            wins.append([lo, hi])
    parts = []
    for lo, hi in wins:
        parts += [p for p in ((lo, k), (k + 1, hi)) if p[1] - p[0] >= 1] if lo <= k < hi else [(lo, hi)]
    return [] if sum(hi - lo for lo, hi in parts) > n // 4 else parts


def test_window_list_equals_the_numpy_windows():
    """The compiled windows of the local passes (pinned runs widened over, merged, split at k,
    refused above a quarter of the entries) = the numpy construction they replace, on random
    patterns with pinned runs of every length."""
    from monotone.solvers.banded.activeset import window_list

    rng = np.random.default_rng(5)
    for _ in range(1500):
        n, w = int(rng.integers(10, 3000)), int(rng.integers(1, 20))
        state = np.zeros(n, np.int64)
        pos = 0
        while pos < n:
            run = int(rng.geometric(rng.choice([0.5, 0.05, 0.005])))
            state[pos:pos + run] = rng.choice([0, 1, 2], p=[0.3, 0.5, 0.2])
            pos += run
        js = np.unique(rng.integers(0, n, int(rng.integers(1, max(2, n // 16))))).astype(np.int64)
        k, ro = int(rng.choice([n - 1, int(rng.integers(0, n))])), bool(rng.integers(0, 2))
        out = np.empty(2 * js.size + 4, np.int64)
        m = window_list(js, state, w, k, ro, out)
        assert [(int(out[2 * q]), int(out[2 * q + 1])) for q in range(m)] == _window_reference(js, state, w, k, ro)


def test_local_solve_is_the_exact_solution_of_the_window_problem():
    """The local passes' active-set solve (activeset.local_solve) of a window with the outside held
    fixed: where it reports success, the window's values solve the restricted inclusion (an
    independent solve: the semismooth Newton method of a BandedInclusion built on the window alone,
    the outside's coupling moved to its right-hand side) and the window's pattern is that of the
    point; where it does not, nothing was changed."""
    from monotone.solvers.banded import activeset as AS

    rng = np.random.default_rng(17)
    ok = 0
    for trial in range(30):
        n = int(rng.integers(30, 200))
        diag, off, laws, w, lam, b, k = random_problem(rng, n, SPECIALS["Stribeck"])
        try:
            inc = BandedInclusion([diag, off], laws, w, lam, rows=True, active_set=True)
        except ValueError:
            continue
        A = inc._as
        lo = int(rng.integers(0, n - 10))
        hi = int(rng.integers(lo + 2, min(n, lo + 60) + 1))
        if lo <= k < hi:
            continue
        u = rng.normal(0.0, 1.0, n) * (rng.random(n) < 0.5)
        A["state"][:] = rng.integers(0, 3, n)
        A["nchg"][:] = rng.integers(0, 2, n)
        before = (u.copy(), A["state"].copy(), A["nchg"].copy(), A["dp"].copy(), A["bp"].copy())
        bu = b.copy()                          # unit scale: law variables = y
        if not AS.local_solve(A, bu, u, lo, hi):
            for x, y in zip((u, A["state"], A["nchg"], A["dp"], A["bp"]), before):
                np.testing.assert_array_equal(x, y)
            continue
        outside = np.ones(n, bool)
        outside[lo:hi] = False
        np.testing.assert_array_equal(u[outside], before[0][outside])
        np.testing.assert_array_equal(A["nchg"], before[2])
        bw = b[lo:hi].copy()
        if lo > 0:
            bw[0] -= off[lo - 1] * u[lo - 1]
        if hi < n:
            bw[-1] -= off[hi - 1] * u[hi]
        ref = BandedInclusion([diag[lo:hi], off[lo:hi - 1]], laws[lo:hi], w[lo:hi], lam, rows=True,
                              tol=1e-15).solve(bw)
        np.testing.assert_allclose(u[lo:hi], ref.value, rtol=0, atol=1e-10 * (1 + np.max(np.abs(ref.value))))
        st = A["state"][lo:hi]
        np.testing.assert_array_equal(st, np.where(u[lo:hi] == 0.0, 1, np.where(u[lo:hi] < 0, 0, 2)))
        ok += 1
    assert ok >= 8
