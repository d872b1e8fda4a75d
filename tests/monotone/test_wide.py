"""The compiled band passes for half-bandwidth p >= 1 (monotone.solvers.banded.wide) against LAPACK
and their dense formulas: the LDLᵀ solve equals ``solveh_banded`` to 1e-13 relative on random SPD
band matrices (p = 1..8, n = 1..500), refuses an indefinite matrix, and the vector passes and the
Newton direction are the formulas of their tridiagonal namesakes on a wide band."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.linalg import solveh_banded

from monotone.solvers.banded import kernels as K
from monotone.solvers.banded import wide as W


def _spd_bands(n, p, rng, margin=(0.05, 1.0)):
    """Diagonals [d, e1, ..., ep] of a random symmetric band matrix made SPD by a Gershgorin margin
    (condition number O(10-100): LAPACK's Cholesky and the LDLᵀ then agree to rounding)."""
    off = [rng.uniform(-1.0, 1.0, max(n - q, 0)) for q in range(1, p + 1)]
    rows = np.zeros(n)
    for q, e in enumerate(off, start=1):
        rows[:max(n - q, 0)] += np.abs(e)
        rows[min(q, n):] += np.abs(e)
    return [rows + rng.uniform(*margin, n)] + off


def _dense(bands):
    n = bands[0].size
    A = np.diag(bands[0])
    for q, e in enumerate(bands[1:], start=1):
        if e.size:
            A += np.diag(e, q) + np.diag(e, -q)
    return A


@settings(max_examples=150, deadline=None)
@given(n=st.integers(1, 500), p=st.integers(1, 8), seed=st.integers(0, 2**31 - 1),
       scale=st.sampled_from([1.0, 1e-9, 1e9]))
def test_band_ldl_solve_equals_lapack(n, p, seed, scale):
    rng = np.random.default_rng(seed)
    bands = [scale * b for b in _spd_bands(n, p, rng)]
    ab = W.band_form(bands)
    assert ab.shape == (p + 1, n)
    b = rng.standard_normal(n)
    ref = solveh_banded(ab, b, lower=False) if n > 1 else b / ab[p]
    L = W.BandLDL(bands)
    x = L.solve(b)
    assert np.linalg.norm(x - ref) <= 1e-13 * np.linalg.norm(ref)
    # the upper band form is accepted as well, and several right-hand sides at once
    B = rng.standard_normal((n, 3))
    X = W.BandLDL(ab).solve(B)
    refB = solveh_banded(ab, B, lower=False) if n > 1 else B / ab[p]
    assert np.linalg.norm(X - refB) <= 1e-13 * np.linalg.norm(refB)
    # H x reproduces b (the product pass)
    out = np.empty(n)
    W.matvec(ab, x, out)
    assert np.allclose(out, _dense(bands) @ x, rtol=1e-13, atol=1e-13 * scale * np.abs(x).max())


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 60), p=st.integers(1, 8), seed=st.integers(0, 2**31 - 1))
def test_band_ldl_refuses_an_indefinite_matrix(n, p, seed):
    rng = np.random.default_rng(seed)
    bands = _spd_bands(n, p, rng)
    j = int(rng.integers(0, n))
    bands[0][j] = -abs(bands[0][j]) - 1.0           # a negative diagonal entry: e_jᵀ H e_j < 0
    with pytest.raises(ValueError, match="not positive definite"):
        W.BandLDL(bands)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 80), p=st.integers(1, 8), seed=st.integers(0, 2**31 - 1), stick=st.floats(0.0, 1.0))
def test_wide_passes_equal_their_dense_formulas(n, p, seed, stick):
    rng = np.random.default_rng(seed)
    bands = _spd_bands(n, p, rng, margin=(1e-3, 1.0))
    H = _dense(bands)
    ab = W.band_form(bands)
    rows = np.abs(H).sum(axis=1)
    gam = 0.9 / rows
    ginv = 1.0 / gam
    u, b, dd, R = (rng.standard_normal(n) for _ in range(4))
    s, w = rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n)
    z = np.empty(n)
    W.fb_point(ab, u, b, gam, z)
    assert np.allclose(z, u - gam * (H @ u - b), rtol=1e-13, atol=1e-13)
    ut, zt = np.empty(n), np.empty(n)
    W.fb_line(ab, u, dd, 0.37, b, gam, ut, zt)
    assert np.allclose(zt, ut - gam * (H @ ut - b), rtol=1e-13, atol=1e-13)
    a0 = ginv - bands[0]
    out = np.empty(n)
    c2, crit = W.certificate(ab, a0, R, s * s / w, s / bands[0], out)
    ref = ginv * R - H @ R
    assert np.allclose(out, ref, rtol=1e-12, atol=1e-12)
    assert c2 == pytest.approx(float(np.sum((s * ref) ** 2 / w)), rel=1e-12)
    assert crit == pytest.approx(float(np.max(np.abs(s * ref) / bands[0])), rel=1e-12)
    Ad = np.empty(n)
    assert W.apply_A(ab, a0, dd, R, Ad) == pytest.approx(float(R @ (ginv * dd - H @ dd)), rel=1e-10, abs=1e-10)
    # the Newton direction: (I − P(I − ΓH̃)) x = −R with sticking rows (P = 0) anywhere
    P = rng.uniform(0.05, 1.0, n)
    P[rng.uniform(size=n) < stick] = 0.0
    x = np.empty(n)
    work, f = np.empty_like(ab), np.empty((n, p + 1))
    assert W.direction(P, R, gam, ab, x, work, f, True)
    M = np.eye(n) - np.diag(P) @ (np.eye(n) - np.diag(gam) @ H)
    assert np.allclose(M @ x, -R, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(x).max()))
    R2 = rng.standard_normal(n)
    x2 = np.empty(n)
    assert W.direction(P, R2, gam, ab, x2, work, f, False)       # the kept factor
    assert np.allclose(M @ x2, -R2, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(x2).max()))
    # p = 1: the same direction as the tridiagonal kernel's twisted LDLᵀ
    if p == 1 and n > 1:
        xt, piv, mul = np.empty(n), np.empty(n), np.empty(n)
        assert K.direction(P, R, gam, bands[0], bands[1], xt, piv, mul, True)
        assert np.allclose(x, xt, rtol=1e-11, atol=1e-11 * max(1.0, np.abs(x).max()))


def test_wide_passes_refuse_another_matrix():
    rng = np.random.default_rng(3)
    bands = _spd_bands(20, 3, rng)
    wp = W.WidePasses(bands)
    other = [b.copy() for b in bands]
    z = np.empty(20)
    with pytest.raises(ValueError, match="another matrix"):
        wp.fb_point(other[0], other[1], np.ones(20), np.ones(20), np.ones(20), z)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(4, 120), p=st.integers(2, 8), seed=st.integers(0, 2**31 - 1),
       kind=st.sampled_from(["coulomb", "cone", "mixed"]))
def test_banded_inclusion_on_a_wide_band_equals_its_numpy_path(n, p, seed, kind):
    """BandedInclusion with p >= 2 runs the compiled wide passes; the numpy passes (the path before
    them) give the same solution to rounding, and the inclusion holds with the selection."""
    import monotone as mt
    from monotone.solvers.banded import BandedInclusion
    from monotone.solvers.banded import inclusion as inc_mod

    rng = np.random.default_rng(seed)
    n = max(n, p + 1)
    bands = _spd_bands(n, p, rng)
    w = rng.uniform(0.5, 2.0, n)
    if kind == "coulomb":
        laws = mt.Coulomb(0.7, 0.1)
    elif kind == "cone":
        laws = mt.NormalCone(-0.3, 0.5)
    else:
        laws = [mt.Coulomb(0.4) if i % 3 else mt.NormalCone(-0.2, 0.2) for i in range(n)]
    b = 3.0 * rng.standard_normal(n)
    fast = BandedInclusion(bands, laws, w, 0.8, tol=1e-13)
    assert isinstance(fast._k, W.WidePasses)
    r = fast.solve(b)
    keep = inc_mod._wide_passes
    inc_mod._wide_passes = lambda Ht: None
    try:
        slow = BandedInclusion(bands, laws, w, 0.8, tol=1e-13)
    finally:
        inc_mod._wide_passes = keep
    assert slow._k is None
    r0 = slow.solve(b)
    H = _dense(bands)
    scale = max(1.0, np.abs(r0.value).max())
    assert np.allclose(r.value, r0.value, rtol=0, atol=1e-11 * scale)
    f = r.info["selection"]
    assert np.allclose(H @ r.value + 0.8 * w * f, b, rtol=0, atol=1e-10 * max(1.0, np.abs(b).max()))
    lawl = laws if isinstance(laws, list) else [laws] * n
    for i in range(n):
        lo, hi = lawl[i].bounds(np.array([r.value[i]]))
        assert lo[0] - 1e-10 <= f[i] <= hi[0] + 1e-10
