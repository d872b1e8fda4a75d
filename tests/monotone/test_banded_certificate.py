"""The banded inclusion's reported ``tol`` bounds the true error (issue 28, verification gaps).

On random problems H y + λ W B(y) ∋ b (tridiagonal and pentadiagonal SPD H, Coulomb laws with a
viscous part, random weights, scales and right-hand sides over six orders of magnitude) the
solution of :class:`monotone.BandedInclusion` is compared with an independent solve: the active set
of the computed solution (stuck entries y_i = 0, sliding signs) fixed, the linear system of the
sliding entries solved by iterative refinement with residuals in extended precision (numpy
longdouble, 64-bit mantissa), and the result checked to be a solution (every stuck entry's
selection inside [−level, level], every sliding sign kept).  The error ‖y − y*‖_H must never exceed
the reported ``tol``, and ``exact=True`` must mean an error at the rounding level of b.  The
iteration's own certificate, computed in floating point, fell below the true error in 13 of 20 such
problems (up to 2.3x, once 0 against 7e-17): the reported bound is the rounding-proof one of
:mod:`monotone.solvers.banded.certificate`.
"""
from __future__ import annotations

import numpy as np
import pytest

import monotone as mt
from monotone.solvers.banded.certificate import error_bound

L = np.longdouble


def _dense(bands, n):
    H = np.zeros((n, n), L)
    for k, e in enumerate(bands):
        H[np.arange(n - k), np.arange(k, n)] = e
        H[np.arange(k, n), np.arange(n - k)] = e
    return H


def _reference(bands, level, visc, s, lam, w, b, y):
    """The exact solution with the active set of ``y``, in extended precision; None if that active
    set is not the solution's."""
    n = b.size
    H = _dense(bands, n)
    stuck = y == 0.0
    sg = np.sign(y).astype(L)
    F = np.flatnonzero(~stuck)
    A = H + np.diag(L(lam) * w.astype(L) * visc.astype(L) * s.astype(L))
    rhs = b.astype(L) - L(lam) * w.astype(L) * level.astype(L) * sg
    AF, rF = A[np.ix_(F, F)], rhs[F]
    yF = np.linalg.solve(AF.astype(float), rF.astype(float)).astype(L)
    for _ in range(4):
        yF = yF + np.linalg.solve(AF.astype(float), (rF - AF @ yF).astype(float)).astype(L)
    ys = np.zeros(n, L)
    ys[F] = yF
    f = (b.astype(L) - H @ ys) / (L(lam) * w.astype(L))          # the selection on the stuck entries
    if not (np.all(np.abs(f[stuck]) <= level[stuck] * (1 + 1e-9) + 1e-300) and np.all(np.sign(yF) == sg[F])):
        return None
    return ys, H


def _problem(rng, half_bandwidth):
    n = int(rng.integers(8, 160))
    offs = [-rng.uniform(0.05, 1.0, n - k) for k in range(1, half_bandwidth + 1)]
    rows = np.zeros(n)
    for k, o in enumerate(offs, start=1):
        rows[:-k] += np.abs(o)
        rows[k:] += np.abs(o)
    d = rows + rng.uniform(0.01, 2.0, n)
    level, visc = rng.uniform(0.0, 2.0, n), rng.uniform(0.0, 0.5, n) * (rng.random(n) < 0.5)
    s, w, lam = rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n), float(rng.uniform(0.1, 3.0))
    b = rng.normal(0.0, 3.0, n) * 10 ** rng.uniform(-2, 4)
    return [d] + offs, level, visc, s, lam, w, b


@pytest.mark.parametrize("half_bandwidth", [1, 2])
def test_the_reported_tol_bounds_the_true_error(half_bandwidth):
    rng = np.random.default_rng(28 + half_bandwidth)
    exact = 0
    for _ in range(40):
        bands, level, visc, s, lam, w, b = _problem(rng, half_bandwidth)
        laws = [mt.Coulomb(level=float(a), viscous=float(v)) for a, v in zip(level, visc)]
        inc = mt.BandedInclusion(bands, laws, w, lam, scale=s)
        res = inc.solve(b)
        ref = _reference(bands, level, visc, s, lam, w, b, res.value)
        assert ref is not None, "the computed active set is not the solution's"
        ys, H = ref
        delta = res.value.astype(L) - ys
        err = float(np.sqrt(delta @ (H @ delta)))                  # ‖y − y*‖_H (monotone laws: H̃ = H)
        assert err <= res.tol, (err, res.tol)
        bscale = max(1.0, float(np.sqrt(np.sum(b * b / w))))
        assert res.tol <= 1e-10 * bscale                          # and the bound is not vacuous
        if res.exact:                                             # what exact=True promises
            assert err <= 1e-12 * bscale
            exact += 1
    # closed-form laws: most bounds are at the rounding level of b (the others are ill-conditioned
    # problems, margins down to 0.01, whose true error is itself above 1e-12 ‖b‖ or near it)
    assert exact >= 30


def test_the_bound_is_the_residual_of_an_exact_selection():
    """error_bound(y) for a perturbed y grows with the perturbation: it is the residual's norm, not a
    constant (a y off by 1e-6 in one entry gets a bound of that order)."""
    rng = np.random.default_rng(5)
    bands, level, visc, s, lam, w, b = _problem(rng, 1)
    inc = mt.BandedInclusion(bands, [mt.Coulomb(level=float(a), viscous=float(v)) for a, v in zip(level, visc)],
                             w, lam, scale=s)
    res = inc.solve(b)
    y = res.value.copy()
    j = int(np.argmax(np.abs(y)))
    y[j] += 1e-6
    f = res.info["selection"]
    bound = error_bound(inc, b, y, f)
    true = 1e-6 * np.sqrt(bands[0][j])                     # ‖1e-6 e_j‖_H, a lower bound on the error of y
    assert bound >= true and bound < 1e3 * true


def test_a_point_outside_the_domain_has_no_finite_bound():
    n = 6
    inc = mt.BandedInclusion([np.full(n, 3.0), -np.ones(n - 1)], mt.NormalCone(0.0, 1.0), np.ones(n), 1.0)
    res = inc.solve(np.linspace(-2, 4, n))
    assert np.isfinite(res.tol)
    y = res.value.copy()
    y[0] = -0.5                                             # outside dom N_[0, 1]
    assert error_bound(inc, np.linspace(-2, 4, n), y, res.info["selection"]) == np.inf
