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
