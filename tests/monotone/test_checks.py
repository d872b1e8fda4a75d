"""The user-runnable checks pass on correct operators and *detect* deliberately broken ones."""
import numpy as np
import pytest

import monotone as mt
from monotone.checks import (CheckFailed, check_firmly_nonexpansive, check_lemma_2_7, check_minty,
                             check_monotone, check_resolvent_inclusion, dot_test)


def weighted_problem(n=6, seed=0):
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.5, 3.0, n)
    X = mt.Space(w)
    K = rng.standard_normal((n, n))
    D = mt.Linear(X, (K - K.T) / w[:, None])
    B = mt.Nemytskii(X, [mt.Coulomb(level=a, viscous=b) for a, b in zip(rng.uniform(0.1, 1, n), rng.uniform(0, 1, n))])
    return X, D, B


class AntiIdentity(mt.MaximalMonotone):
    """-I: not monotone.  Its 'resolvent' (I - lam I)^{-1} = 1/(1 - lam) is expansive."""

    def __init__(self, X):
        self.space = X

    def image(self, x):
        return mt.Point(-np.asarray(x, float))

    def resolve(self, x, lam):
        return mt.ResolventResult(np.asarray(x, float) / (1 - lam), True, 0.0, "closed")


class WrongCoulomb(mt.Coulomb):
    """A Coulomb law with a resolvent that ignores the viscous part (an inclusion bug)."""

    def _resolvent(self, x, lam):
        return np.sign(x) * np.maximum(np.abs(x) - lam * self.level, 0.0)


class FailingSolver(mt.Coulomb):
    def _resolvent(self, x, lam):
        if np.any(np.abs(x) > 2):
            raise mt.ConvergenceError("no convergence for |x| > 2")
        return super()._resolvent(x, lam)


def test_monotone_and_firm_nonexpansive_pass_on_correct_operators():
    X, D, B = weighted_problem()
    for A in (D, B, mt.Product(mt.FunnelBarrier(1.0), mt.Coulomb(0.5)), mt.Saturation(1.0, 2.0)):
        r = check_monotone(A, rng=1, n=25)
        assert r.passed and r.samples > 25 * 24 / 2 - 1, r
        assert check_firmly_nonexpansive(A, 0.7, rng=2, n=25).passed
        assert check_minty(A, 0.3, rng=3, n=10).passed


def test_checks_detect_a_non_monotone_operator():
    A = AntiIdentity(mt.Space([1.0, 2.0]))
    r = check_monotone(A, rng=0, n=10, lam=0.5)
    assert not r.passed and r.worst > 0.5 and "pair" in r.detail
    f = check_firmly_nonexpansive(A, 0.5, rng=0, n=10)
    assert not f.passed and f.worst > 0.5
    with pytest.raises(CheckFailed, match="monotone"):
        check_monotone(A, rng=0, n=10, lam=0.5, require=True)
    assert isinstance(CheckFailed("x"), ValueError)


def test_inclusion_check_uses_the_image_and_detects_a_wrong_resolvent():
    good, bad = mt.Coulomb(1.0, 2.0), WrongCoulomb(1.0, 2.0)
    xs = np.linspace(-5, 5, 21)
    assert check_resolvent_inclusion(good, xs, 0.5, tol=1e-12).passed
    r = check_resolvent_inclusion(bad, xs, 0.5)
    assert not r.passed and r.worst > 0.1
    X, D, B = weighted_problem()
    assert check_resolvent_inclusion(B, np.random.default_rng(0).standard_normal((5, 6)), 0.2, tol=1e-12).passed


def test_minty_reports_unsolved_right_hand_sides():
    r = check_minty(FailingSolver(1.0), 1.0, samples=np.array([[0.5], [3.0], [-1.0]]))
    assert not r.passed and "1 right-hand sides not solved" in r.detail and "ConvergenceError" in r.detail


def test_dot_test_skew_and_adjoint():
    X, D, B = weighted_problem(8, seed=4)
    r = dot_test(D, rng=0, n=5)
    assert r.passed and r.worst < 1e-13
    M = mt.Linear(X, np.random.default_rng(1).standard_normal((8, 8)))
    assert not dot_test(M, rng=0).passed
    assert dot_test(M, rng=0, adjoint=M.adjoint()).passed
    # the Euclidean transpose is not the adjoint in a weighted space
    assert not dot_test(M, rng=0, adjoint=mt.Linear(X, M.matrix.T)).passed
    with pytest.raises(ValueError, match="both"):
        dot_test(D, x=np.ones(8))


def test_lemma_2_7_holds_for_translations_and_fails_otherwise():
    X, D, B = weighted_problem(5, seed=2)
    rng = np.random.default_rng(3)
    f0, f1 = rng.standard_normal(5), rng.standard_normal(5)
    f = lambda t: f0 * np.sin(3 * t) + f1 * t
    At = lambda t: D + B + f(t)
    z = 2 * rng.standard_normal(5)
    r = check_lemma_2_7(At, np.linspace(0, 1, 5), 0.3, z, tol=1e-7)
    assert r.passed and r.samples == 10
    # A_t = D + (1 + t) B is not a translation family: with f = 0 the bound fails
    Ct = lambda t: D + mt.Scaled(B, 1.0 + 10 * t)
    r = check_lemma_2_7(Ct, [0.0, 1.0], 0.3, z, f=lambda t: np.zeros(5))
    assert not r.passed


def test_check_input_validation():
    X, D, B = weighted_problem()
    with pytest.raises(ValueError, match="lam"):
        check_firmly_nonexpansive(B, 0.0)
    with pytest.raises(ValueError, match="samples"):
        check_monotone(B, samples=np.ones((3, 2)))
    with pytest.raises(ValueError, match="at least two"):
        check_lemma_2_7(lambda t: B, [0.0], 1.0, np.zeros(6))


def test_demo_prints_verified_results(capsys):
    from monotone.demo import main

    main()
    out = capsys.readouterr().out
    assert "resolvent inclusion: passed" in out and "firmly nonexpansive: passed" in out
    assert "A.image(y).contains((x - y)/lam, tol=1e-6): True" in out
    assert "resolvent(3.0, 0.5) = 2.5" in out and "f decreases between v=" in out
