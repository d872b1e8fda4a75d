"""The compiled passes of the banded path (monotone.solvers.banded.kernels) against their formulas written densely."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from monotone.solvers.banded import kernels as K


def _tri(n, rng):
    """A random SPD tridiagonal H̃ (diagonally dominant, negative couplings as on a staggered grid),
    the metric Γ (Γ⁻¹ ≻ H̃ by Gershgorin) and the dense matrix."""
    e = -rng.uniform(0.1, 1.0, n - 1)
    rows = np.zeros(n)
    rows[:-1] += np.abs(e)
    rows[1:] += np.abs(e)
    d = rows + rng.uniform(1e-3, 1.0, n)
    gam = 0.9 / (d + rows)
    H = np.diag(d) + np.diag(e, 1) + np.diag(e, -1)
    return d, e, gam, H


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 40), seed=st.integers(0, 2**31 - 1))
def test_passes_equal_their_dense_formulas(n, seed):
    rng = np.random.default_rng(seed)
    d, e, gam, H = _tri(max(n, 2), rng) if n > 1 else (np.array([2.0]), np.zeros(0), np.array([0.3]), np.array([[2.0]]))
    n = d.size
    u, b, dd, p = (rng.standard_normal(n) for _ in range(4))
    s, w = rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n)
    ginv = 1.0 / gam
    z = np.empty(n)
    K.fb_point(d, e, u, b, gam, z)
    assert np.allclose(z, u - gam * (H @ u - b), rtol=1e-13, atol=1e-13)
    ut, zt = np.empty(n), np.empty(n)
    K.fb_line(d, e, u, dd, 0.37, b, gam, ut, zt)
    assert np.allclose(ut, u + 0.37 * dd, rtol=0, atol=1e-15)
    assert np.allclose(zt, ut - gam * (H @ ut - b), rtol=1e-13, atol=1e-13)
    R = np.empty(n)
    assert K.residual(u, p, ginv, R) == pytest.approx(float(np.sum(ginv * (u - p) ** 2)), rel=1e-13)
    assert np.array_equal(R, u - p)
    out = np.empty(n)
    rows = 1.0 / d
    a0 = ginv - d
    c2, crit = K.certificate(a0, e, R, s * s / w, s * rows, out)
    ref = ginv * R - H @ R
    assert np.allclose(out, ref, rtol=1e-13, atol=1e-13)
    assert c2 == pytest.approx(float(np.sum((s * ref) ** 2 / w)), rel=1e-12)
    assert crit == pytest.approx(float(np.max(np.abs(s * ref) * rows)), rel=1e-12)
    c2b, critb = K.certificate(a0, e, R, s * s / w, np.empty(0), out)
    assert c2b == c2 and critb == 0.0
    Ad = np.empty(n)
    assert K.apply_A(a0, e, dd, R, Ad) == pytest.approx(float(R @ (ginv * dd - H @ dd)), rel=1e-11, abs=1e-12)


@settings(max_examples=80, deadline=None)
@given(n=st.integers(2, 40), seed=st.integers(0, 2**31 - 1), stick=st.floats(0.0, 1.0))
def test_direction_solves_the_newton_system(n, seed, stick):
    """(I − P(I − ΓH̃)) x = −R for slopes P in [0, 1] with sticking rows (P = 0) anywhere, and the
    kept factorisation gives the same x for a new right-hand side."""
    rng = np.random.default_rng(seed)
    d, e, gam, H = _tri(n, rng)
    P = rng.uniform(0.0, 1.0, n)
    P[rng.uniform(size=n) < stick] = 0.0
    P[rng.uniform(size=n) < 0.3] = 1.0
    R = rng.standard_normal(n)
    x, piv, mul = np.empty(n), np.empty(n), np.empty(n)
    assert K.direction(P, R, gam, d, e, x, piv, mul, True)
    G = np.eye(n) - np.diag(P) @ (np.eye(n) - np.diag(gam) @ H)
    assert np.allclose(G @ x, -R, rtol=1e-10, atol=1e-10 * (1 + np.abs(R).max()))
    R2 = rng.standard_normal(n)
    x2 = np.empty(n)
    assert K.direction(P, R2, gam, d, e, x2, piv, mul, False)
    assert np.allclose(G @ x2, -R2, rtol=1e-10, atol=1e-10 * (1 + np.abs(R2).max()))


def test_direction_reports_an_indefinite_matrix():
    d = np.array([1.0, -1.0, 1.0])
    e = np.array([0.1, 0.1])
    x, piv, mul = np.empty(3), np.empty(3), np.empty(3)
    assert not K.direction(np.ones(3), np.ones(3), np.ones(3), d, e, x, piv, mul, True)


def test_kernels_refuse_non_contiguous_arrays():
    """The kernels are compiled for C-contiguous float64 vectors only (no silent recompilation inside
    a timed step): a strided view is a TypeError, not a slow path."""
    a = np.ones(20)
    z = np.empty(10)
    with pytest.raises(TypeError):
        K.fb_point(a[::2], a[:9], a[::2], a[::2], a[::2], z)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 41), seed=st.integers(0, 2**31 - 1))
def test_twisted_ldl_solves_the_tridiagonal_system(n, seed):
    """ldl_factor/ldl_solve (the twisted LDLᵀ: top and bottom eliminated towards the middle row) solve
    H̃x = b for every length, odd and even, including 1 and 2."""
    rng = np.random.default_rng(seed)
    d, e, _, H = _tri(n, rng) if n > 1 else (np.array([2.5]), np.zeros(0), None, np.array([[2.5]]))
    b = rng.standard_normal(n)
    piv, mul, x = np.empty(n), np.empty(n), np.empty(n)
    K.ldl_factor(d, e, piv, mul)
    K.ldl_solve(piv, mul, b, x)
    assert np.allclose(H @ x, b, rtol=1e-12, atol=1e-12 * (1 + np.abs(b).max()))
    assert np.all(piv > 0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_rhs_stats_sees_a_non_finite_entry(bad):
    """The compiled passes use reassociated sums but no flag that assumes finite values: a NaN or an
    infinity anywhere in b is reported (and the tridiagonal inclusion refuses it by name)."""
    from monotone.solvers.banded import BandedInclusion
    from monotone.laws import Coulomb

    n = 1001
    b, one, out = np.ones(n), np.ones(n), np.empty(n)
    assert K.rhs_stats(b, one, one, one, out)[0]
    b[537] = bad
    assert not K.rhs_stats(b, one, one, one, out)[0]
    inc = BandedInclusion([np.full(n, 3.0), np.full(n - 1, -1.0)], Coulomb(0.2), np.ones(n), 0.1)
    with pytest.raises(ValueError, match="b must be a finite vector"):
        inc.solve(b)
