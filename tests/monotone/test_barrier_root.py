"""The compiled root of barrier_equation (monotone.laws.barrier_root), the funnel controller's update
ψ e + μ e/(1−e²) = R of (FC) (paper §4), against the rule it compiles: monotone.roots.scalar_root on the
same cubic g(e) = (1−e)(1+e)(ψe − R) + μe with barrier_equation's stopping rules, written out here in
Python.  The same float operations in the same order: the same root and iteration count, bit for bit.
And the mathematics: for μ > 0 the root is the resolvent e = J_{(μ/ψ)B}(R/ψ) of the barrier
B(e) = e/(1−e²), inside (−1, 1) for every R (the funnel inequality of the implicit update), firmly
nonexpansive in R/ψ; a root not found is a ConvergenceError naming the data."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from monotone.errors import ConvergenceError
from monotone.laws import barrier_equation
from monotone.roots import scalar_root


def reference(psi, mu, R, e_guess=0.0, tol=1e-15, maxiter=200):
    """barrier_equation for μ > 0 by monotone.roots.scalar_root (the Python rule the kernel compiles)."""
    e = min(max(float(e_guess), -1.0 + 1e-3), 1.0 - 1e-3) if abs(e_guess) < 1 else 0.0

    def fun(v):
        a = (1.0 - v) * (1.0 + v)
        r = psi * v - R
        return a * r + mu * v, -2.0 * v * r + a * psi + mu

    def tol_at(v):
        return 2e-16 * ((1.0 - v * v) * (abs(psi * v) + abs(R)) + abs(mu * v))

    return scalar_root(fun, -1.0, 1.0, e if -1.0 < e < 1.0 else None, tol=tol_at, width=4e-16, xtol=tol,
                       maxit=maxiter, name="barrier_equation")


data = dict(psi=st.floats(1e-3, 1e2), mu=st.floats(1e-10, 1e6), R=st.floats(-1e4, 1e4),
            guess=st.floats(-1.5, 1.5))


@settings(max_examples=2000, deadline=None)
@given(**data)
@example(psi=0.2, mu=1e-10, R=5.0, guess=0.0)              # a root within 1e-11 of the edge
@example(psi=8.2, mu=1e6, R=-1e4, guess=0.99)
@example(psi=1.0, mu=1.0, R=0.0, guess=0.0)
def test_compiled_root_is_the_reference_bit_for_bit(psi, mu, R, guess):
    assert barrier_equation(psi, mu, R, guess) == reference(psi, mu, R, guess)


@settings(max_examples=500, deadline=None)
@given(**data)
def test_root_is_the_barrier_resolvent_inside_the_funnel(psi, mu, R, guess):
    """|e| < 1 for every R (the implicit update keeps the funnel inequality), and e is the root to 1e-14:
    the increasing cubic g (g(−1) = −μ < 0 < μ = g(1)) changes sign on [e − δ, e + δ] ∩ [−1, 1],
    δ = 1e-14 max(1, |e|) (the stopping rules: a Newton step <= 1e-15, a bracket <= 4e-16, or |g| at the
    rounding of its terms); e has the sign of R (B is odd and monotone), to δ."""
    e, it = barrier_equation(psi, mu, R, guess)
    assert -1.0 < e < 1.0 and 1 <= it <= 200

    def g(v):
        return (1.0 - v) * (1.0 + v) * (psi * v - R) + mu * v

    d = 1e-14 * max(1.0, abs(e))
    assert g(max(-1.0, e - d)) <= 0.0 <= g(min(1.0, e + d))
    assert e * R >= 0.0 or abs(e) <= d


@settings(max_examples=300, deadline=None)
@given(psi=st.floats(1e-2, 1e2), lam=st.floats(1e-6, 1e3), x=st.floats(-50, 50), y=st.floats(-50, 50))
def test_firmly_nonexpansive_in_the_data(psi, lam, x, y):
    """J = J_{λB} with λ = μ/ψ: (J x − J y)(x − y) >= |J x − J y|² (to rounding)."""
    jx, _ = barrier_equation(psi, lam * psi, psi * x)
    jy, _ = barrier_equation(psi, lam * psi, psi * y)
    assert (jx - jy) * (x - y) >= (jx - jy) ** 2 - 1e-12 * (1.0 + abs(x) + abs(y))


def test_not_converged_is_a_convergence_error_naming_the_data():
    with pytest.raises(ConvergenceError, match=r"did not converge in 1 iterations \(psi=0.5, mu=0.001, R=0.3"):
        barrier_equation(0.5, 1e-3, 0.3, maxiter=1)


@pytest.mark.parametrize("psi, mu, R", [(0.0, 1.0, 0.1), (math.nan, 1.0, 0.1), (1.0, math.inf, 0.1),
                                        (1.0, 1.0, math.nan)])
def test_bad_data_is_a_value_error(psi, mu, R):
    with pytest.raises(ValueError, match="psi|non-finite"):
        barrier_equation(psi, mu, R)


def test_the_measured_form_keeps_its_bracketing():
    """μ < 0 (measured mode's F_t(e) = ψe − |μ|e/(1−e²)) with |μ| > ψ: the unique root, from any guess."""
    for guess in np.linspace(-0.9, 0.9, 7):
        e, _ = barrier_equation(1.0, -3.0, 0.4, float(guess))
        assert abs((1 - e) * (1 + e) * (e - 0.4) - 3.0 * e) <= 1e-15
        assert e == pytest.approx(barrier_equation(1.0, -3.0, 0.4, 0.0)[0], abs=1e-15)
