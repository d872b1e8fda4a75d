"""Operators on R^n with weighted inner products: Linear, Nemytskii, Product, Translate, Scaled,
Inverse, Sum, Zero.  Every resolvent is checked against image(), which is written independently
of the resolvent formula; monotonicity and firm nonexpansiveness in the space's inner product."""
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import example, given, settings, strategies as st

import monotone as mt

SET = settings(deadline=None, max_examples=30)
seeds = st.integers(0, 2 ** 31 - 1)
dims = st.integers(1, 7)
lams = st.floats(0.01, 10.0)

LAW_POOL = [
    lambda r: mt.Coulomb(level=r.uniform(0, 2), viscous=r.uniform(0, 1)),
    lambda r: mt.Saturation(level=r.uniform(0.1, 2), slope=r.uniform(0.1, 3)),
    lambda r: mt.DeadZone(r.uniform(0, 1), slope=r.uniform(0.1, 3)),
    lambda r: mt.NormalCone(-r.uniform(0, 2), r.uniform(0, 2)),
    lambda r: mt.Relay(-r.uniform(0, 2), r.uniform(0, 2)),
    lambda r: mt.FunnelBarrier(r.uniform(0.2, 3)),
    lambda r: mt.Zero(),
]


def weighted_space(rng, n, gram=False):
    if gram:
        G = rng.standard_normal((n, n))
        return mt.Space(G @ G.T + n * np.eye(n))
    return mt.Space(rng.uniform(0.2, 5.0, n))


def monotone_matrix(rng, X, skew=False):
    n = X.dim
    K = rng.standard_normal((n, n))
    K = K - K.T
    S = np.zeros((n, n))
    if not skew:
        R = rng.standard_normal((n, n))
        S = R @ R.T * rng.uniform(0, 1)
    if X.is_diagonal:
        return (K + S) / X.weights[:, None]  # W M = K + S: skew + PSD
    return np.linalg.solve(X.gram_matrix(), K + S)


def nemytskii(rng, X, scale=True):
    laws = [LAW_POOL[rng.integers(len(LAW_POOL))](rng) for _ in range(X.dim)]
    s = rng.uniform(0.3, 3.0, X.dim) if scale else None
    return mt.Nemytskii(X, laws, scale=s)


def assert_inclusion(A, x, lam, tol=1e-9):
    r = A.resolve(x, lam)
    y = np.asarray(r.value, float)
    g = (x - y) / lam
    img = A.image(y)
    assert not isinstance(img, mt.EmptySet), "J x outside dom A"
    slack = tol * (1 + np.linalg.norm(g) + np.linalg.norm(x) / lam) + (r.tol / lam if not r.exact else 0.0)
    assert img.distance(g) <= slack, (A, img.distance(g), slack)
    return y, g


def box_element(C, rng):
    lo, hi = C.lo, C.hi
    u = rng.random(lo.size)
    e = rng.exponential(1.0, lo.size)
    with np.errstate(invalid="ignore"):
        return np.where(np.isfinite(lo) & np.isfinite(hi), lo + u * (hi - lo),
                        np.where(np.isfinite(lo), lo + e, np.where(np.isfinite(hi), hi - e,
                                                                   rng.standard_normal(lo.size))))


# ------------------------------------------------------------------------------------------ Linear
@SET
@given(seeds, dims, st.booleans(), st.booleans(), lams)
def test_linear_resolvent_monotone_and_firmly_nonexpansive(seed, n, gram, sparse, lam):
    rng = np.random.default_rng(seed)
    X = weighted_space(rng, n, gram)
    M = monotone_matrix(rng, X)
    D = mt.Linear(X, sp.csr_matrix(M) if sparse else M)
    assert D.is_monotone()
    x1, x2 = rng.standard_normal(n), rng.standard_normal(n)
    y1, _ = assert_inclusion(D, x1, lam)
    # independent: (I + lam M) y = x
    np.testing.assert_allclose(y1 + lam * (M @ y1), x1, atol=1e-10 * (1 + np.abs(x1).max()))
    y2 = D.resolvent(x2, lam)
    d = y1 - y2
    assert X.inner(d, d) <= X.inner(d, x1 - x2) + 1e-10 * (1 + X.norm(x1 - x2)) ** 2
    assert X.inner(x1 - x2, D.apply(x1) - D.apply(x2)) >= -1e-10 * X.norm(x1 - x2) ** 2 * np.abs(M).max()


@SET
@given(seeds, dims, st.booleans(), st.booleans())
def test_linear_skew_dot_test_and_adjoint(seed, n, gram, sparse):
    rng = np.random.default_rng(seed)
    X = weighted_space(rng, n, gram)
    M = monotone_matrix(rng, X, skew=True)
    D = mt.Linear(X, sp.csr_matrix(M) if sparse else M)
    assert D.is_skew()
    x, y = rng.standard_normal(n), rng.standard_normal(n)
    scale = X.norm(x) * X.norm(D.apply(y)) + X.norm(D.apply(x)) * X.norm(y)
    assert abs(X.inner(x, D.apply(y)) + X.inner(D.apply(x), y)) <= 1e-12 * scale
    # adjoint of a general monotone operator: <Mx, y> = <x, M* y>
    L = mt.Linear(X, monotone_matrix(rng, X))
    La = L.adjoint()
    assert abs(X.inner(L.apply(x), y) - X.inner(x, La.apply(y))) <= 1e-11 * (1 + X.norm(L.apply(x)) * X.norm(y))
    # skew: D* = -D
    np.testing.assert_allclose(D.adjoint().apply(x), -D.apply(x), atol=1e-11 * (1 + np.abs(D.apply(x)).max()))


def test_weighted_skewness_differs_from_euclidean():
    rng = np.random.default_rng(3)
    X = mt.Space(np.array([1.0, 10.0, 0.1, 3.0]))
    M = monotone_matrix(rng, X, skew=True)
    assert mt.Linear(X, M).is_skew()
    assert not mt.Linear(mt.Space(4), M).is_skew()


def test_linear_rejects_non_monotone_and_bad_shapes():
    X = mt.Space([1.0, 2.0])
    A = mt.Linear(X, np.array([[1.0, 0.0], [0.0, -0.5]]))
    assert not A.is_monotone()
    with pytest.raises(ValueError, match="not monotone"):
        A.resolvent(np.ones(2), 1.0)
    with pytest.raises(ValueError, match="not monotone"):
        A + mt.Zero(X)
    # monotone in the Euclidean sense but not in X: W M = diag(1, 2) [[1, 2], [-2, 1]] has sym part [[1, -1], [-1, 2]]... 
    Mw = np.array([[0.0, 1.0], [-1.0, 0.0]])  # Euclidean skew, but W M not skew in X
    assert not mt.Linear(X, Mw).is_skew()
    with pytest.raises(ValueError, match="shape"):
        mt.Linear(X, np.eye(3))
    with pytest.raises(ValueError, match="finite"):
        mt.Linear(X, np.array([[np.nan, 0], [0, 1]]))
    with pytest.raises(ValueError, match="shape"):
        mt.Linear(X, np.eye(2)).apply(np.ones(3))
    with pytest.raises(ValueError, match="lam"):
        mt.Linear(X, np.eye(2)).resolvent(np.ones(2), 0.0)


def test_large_sparse_monotonicity_check():
    n = 4000
    X = mt.Space(np.full(n, 2.0))
    lap = sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csr")
    skew = sp.diags([np.ones(n - 1), -np.ones(n - 1)], [-1, 1], format="csr")
    assert mt.Linear(X, lap + skew).is_monotone()          # Gershgorin certificate
    bad = mt.Linear(X, lap - 0.5 * sp.identity(n, format="csr"))
    assert not bad.is_monotone()                           # Lanczos: least eigenvalue ≈ -0.5
    D = mt.Linear(X, skew)
    x = np.random.default_rng(0).standard_normal(n)
    y = D.resolvent(x, 0.3)
    assert np.abs(y + 0.3 * (skew @ y) - x).max() < 1e-12


# --------------------------------------------------------------------------------------- Nemytskii
@SET
@given(seeds, dims, lams, st.booleans())
def test_nemytskii_inclusion_monotone_firm(seed, n, lam, scale):
    rng = np.random.default_rng(seed)
    X = weighted_space(rng, n)
    B = nemytskii(rng, X, scale)
    x1, x2 = 3 * rng.standard_normal(n), 3 * rng.standard_normal(n)
    y1, g1 = assert_inclusion(B, x1, lam)
    y2, g2 = assert_inclusion(B, x2, lam)
    d = y1 - y2
    assert X.inner(d, d) <= X.inner(d, x1 - x2) + 1e-10 * (1 + X.norm(x1 - x2)) ** 2
    # monotone on graph points sampled from the images (not from the resolvent)
    h1, h2 = box_element(B.image(y1), rng), box_element(B.image(y2), rng)
    assert X.inner(y1 - y2, h1 - h2) >= -1e-10 * (1 + X.norm(y1 - y2) * X.norm(h1 - h2))
    # Yosida: A_lam x ∈ A(J_lam x), Lipschitz 1/lam
    a1, a2 = B.yosida(x1, lam), B.yosida(x2, lam)
    assert B.image(y1).distance(a1) <= 1e-9 * (1 + np.linalg.norm(a1) + np.linalg.norm(x1) / lam)
    assert X.norm(a1 - a2) <= X.norm(x1 - x2) / lam * (1 + 1e-9) + 1e-10


@SET
@given(seeds, dims)
@example(seed=5326, n=4)
def test_nemytskii_minimal_section_and_yosida_limit(seed, n):
    rng = np.random.default_rng(seed)
    X = weighted_space(rng, n)
    B = nemytskii(rng, X)
    x = B.resolvent(2 * rng.standard_normal(n), 0.5)  # a point of dom B
    m = B.minimal_section(x)
    C = B.image(x)
    assert C.contains(m, tol=0.0)
    for _ in range(5):  # every element of Bx is at least as large in each entry (hence in the W-norm)
        g = box_element(C, rng)
        assert np.all(np.abs(m) <= np.abs(g) + 1e-15)
    norms = [X.norm(B.yosida(x, lam)) for lam in (1.0, 0.1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6)]
    a0 = X.norm(m)
    assert all(b >= a - 1e-7 * (1 + a0) for a, b in zip(norms, norms[1:]))
    # ||A_lam x|| -> ||A°x||: exact once lam is small for the polyhedral laws, and at first order
    # in lam for a smooth law (A_lam x = F(x - lam A_lam x) = F(x) - lam F'(x) F(x) + O(lam²)),
    # whose constant |F'F| is unbounded near the funnel barrier's poles (found: seed 5326, n = 4,
    # errors 1.3e-1, 1.4e-2 at lam = 1e-5, 1e-6): within 1e-3, or still shrinking at first order
    e5, e6 = abs(norms[-2] - a0), abs(norms[-1] - a0)
    assert e6 <= 1e-3 * (1 + a0) or e6 <= 0.2 * e5, (e5, e6)


@SET
@given(seeds, dims)
def test_nemytskii_potential_subgradient_inequality(seed, n):
    """B = ∇Φ in the inner product of X: Φ(u) >= Φ(v) + <g, u - v>_X for g ∈ B(v)."""
    rng = np.random.default_rng(seed)
    X = weighted_space(rng, n)
    B = nemytskii(rng, X)
    v = B.resolvent(2 * rng.standard_normal(n), 1.0)
    g = box_element(B.image(v), rng)
    for _ in range(10):
        u = B.resolvent(3 * rng.standard_normal(n), 0.2)
        assert B.potential(u) >= B.potential(v) + X.inner(g, u - v) - 1e-9 * (1 + abs(B.potential(u)))


def test_nemytskii_acceptance_and_groups():
    rng = np.random.default_rng(7)
    n = 50
    weights, levels, viscous = rng.uniform(0.5, 2, n), rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    X = mt.Space(weights)
    B = mt.Nemytskii(X, [mt.Coulomb(level=a, viscous=b) for a, b in zip(levels, viscous)])
    x = rng.standard_normal(n)
    y = B.resolvent(x, 0.5)
    expect = np.sign(x) * np.maximum(np.abs(x) - 0.5 * levels, 0) / (1 + 0.5 * viscous)
    np.testing.assert_allclose(y, expect, rtol=0, atol=0)
    one = mt.Coulomb(0.3)
    B1 = mt.Nemytskii(X, one)
    assert len(B1.laws) == n and all(l is one for l in B1.laws)
    assert np.array_equal(B1.resolvent(x, 2.0), one.resolvent(x, 2.0))
    assert B.resolve(x, 0.5).exact and B1.full_domain
    assert not mt.Nemytskii(X, mt.NormalCone(0, 1)).full_domain


def test_nemytskii_errors_and_proper_domain():
    X = mt.Space([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="diagonal"):
        mt.Nemytskii(mt.Space(np.eye(3) + 0.1), mt.Coulomb())
    with pytest.raises(ValueError, match="list of 3"):
        mt.Nemytskii(X, [mt.Coulomb()] * 2)
    with pytest.raises(ValueError, match="laws\\[1\\]"):
        mt.Nemytskii(X, [mt.Coulomb(), "x", mt.Coulomb()])
    with pytest.raises(ValueError, match="scale"):
        mt.Nemytskii(X, mt.Coulomb(), scale=[1.0, 0.0, 1.0])
    B = mt.Nemytskii(X, [mt.Coulomb(), mt.FunnelBarrier(1.0), mt.NormalCone(0, 1)])
    with pytest.raises(ValueError, match="shape"):
        B.resolvent(np.ones(2), 1.0)
    bad = np.array([0.0, 1.0, 0.5])  # entry 1 on the barrier's boundary
    assert isinstance(B.image(bad), mt.EmptySet) and not B.in_domain(bad)
    with pytest.raises(ValueError, match="entry 1"):
        B.minimal_section(bad)
    y = B.resolvent(np.array([5.0, 1e9, -4.0]), 1.0)
    assert abs(y[1]) < 1 and y[2] == 0.0 and B.in_domain(y)


def test_nemytskii_inverse_swaps_graph():
    rng = np.random.default_rng(11)
    X = weighted_space(rng, 6)
    B = mt.Nemytskii(X, [mt.Coulomb(1.0, 0.5), mt.Saturation(1.0, 2.0), mt.DeadZone(0.5), mt.NormalCone(-1, 1),
                         mt.Coulomb(0.4), mt.FunnelBarrier(1.0)])
    Bi = B.inverse()
    for _ in range(10):
        v = B.resolvent(3 * rng.standard_normal(6), 1.0)
        g = box_element(B.image(v), rng)
        assert Bi.image(g).contains(v, tol=1e-8)
    Bs = mt.Nemytskii(X, mt.Coulomb(1.0, 1.0), scale=2.0)
    v = rng.standard_normal(6)
    assert Bs.inverse().image(box_element(Bs.image(v), rng)).contains(v, tol=1e-12)


# ------------------------------------------------------------------- Product, Translate, Scaled, Zero
@SET
@given(seeds, lams)
def test_product_translate_scaled_inclusions(seed, lam):
    rng = np.random.default_rng(seed)
    X1, X2 = weighted_space(rng, 3), weighted_space(rng, 2)
    P = mt.Product(mt.Linear(X1, monotone_matrix(rng, X1)), nemytskii(rng, X2), mt.FunnelBarrier(2.0))
    assert P.space.dim == 6 and P.space.block(1) == slice(3, 5)
    x1, x2 = 2 * rng.standard_normal(6), 2 * rng.standard_normal(6)
    y1, _ = assert_inclusion(P, x1, lam)
    y2 = P.resolvent(x2, lam)
    W = P.space
    d = y1 - y2
    assert W.inner(d, d) <= W.inner(d, x1 - x2) + 1e-9 * (1 + W.norm(x1 - x2)) ** 2
    assert isinstance(P.image(y1), mt.ProductSet)
    f = rng.standard_normal(6)
    T = P + f
    assert isinstance(T, mt.Translate)
    y, g = assert_inclusion(T, x1, lam)
    assert P.image(y).distance(g - f) <= 1e-8 * (1 + np.linalg.norm(g))
    S = 2.5 * P
    assert isinstance(S, mt.Scaled)
    y, g = assert_inclusion(S, x1, lam)
    assert P.image(y).distance(g / 2.5) <= 1e-8 * (1 + np.linalg.norm(g))


def test_product_of_scalar_laws_blockwise_values():
    P = mt.Product(mt.Coulomb(1.0), mt.NormalCone(0.0, 1.0))
    np.testing.assert_array_equal(P.resolvent(np.array([3.0, 5.0]), 0.5), [2.5, 1.0])
    assert not P.full_domain and isinstance(P.image(np.array([0.0, 2.0])), mt.EmptySet)
    np.testing.assert_array_equal(P.minimal_section(np.array([0.0, 1.0])), [0.0, 0.0])
    with pytest.raises(ValueError, match="MaximalMonotone"):
        mt.Product(mt.Coulomb(), np.eye(2))


def test_zero_operator():
    X = mt.Space([1.0, 2.0, 3.0])
    Z = mt.Zero(X)
    x = np.array([1.0, -2.0, 0.5])
    np.testing.assert_array_equal(Z.resolvent(x, 4.0), x)
    assert Z.image(x).contains(np.zeros(3), tol=0) and not Z.image(x).contains(np.ones(3))
    assert Z.full_domain
    assert Z.inverse().image(np.zeros(3)).contains(x) and isinstance(Z.inverse().image(x), mt.EmptySet)


def test_scaling_rules():
    A = mt.Coulomb(1.0)
    assert isinstance(2.0 * A, mt.Scaled)
    neg = -1.0 * A
    assert not isinstance(neg, mt.MaximalMonotone) and isinstance(neg, mt.Relation)
    assert neg.image(1.0).contains(-1.0) and not neg.image(1.0).contains(1.0)
    with pytest.raises(TypeError):
        A * 2.0
    with pytest.raises(ValueError, match="c must be"):
        mt.Scaled(A, 0.0)


def test_generic_inverse_by_moreau():
    rng = np.random.default_rng(5)
    X = weighted_space(rng, 4)
    M = monotone_matrix(rng, X)
    L = mt.Linear(X, M)
    Li = L.inverse()
    x = rng.standard_normal(4)
    for lam in (0.1, 1.0, 7.0):
        y = Li.resolvent(x, lam)
        # (x - y)/lam ∈ L^{-1} y  <=>  y = M (x - y)/lam
        np.testing.assert_allclose(M @ ((x - y) / lam), y, atol=1e-10)
    with pytest.raises(NotImplementedError, match="inverse"):
        Li.image(x)
    assert Li.inverse() is L


# ---------------------------------------------------------------------------------------------- Sum
def test_sum_flattening_linear_part_and_nonlinear_part():
    rng = np.random.default_rng(2)
    X = weighted_space(rng, 5)
    M1, M2 = monotone_matrix(rng, X), monotone_matrix(rng, X, skew=True)
    D1, D2 = mt.Linear(X, M1), mt.Linear(X, sp.csr_matrix(M2))
    B = nemytskii(rng, X)
    f = rng.standard_normal(5)
    S = (D1 + B) + (D2 + f) + mt.Zero(X)
    assert isinstance(S, mt.Sum) and len(S.terms) == 3
    x = rng.standard_normal(5)
    np.testing.assert_allclose(S.linear_part().apply(x), M1 @ x + M2 @ x, atol=1e-12)
    N = S.nonlinear_part()
    assert isinstance(N, mt.Translate) and N.operator is B and np.array_equal(N.shift, f)
    y = B.resolvent(x, 1.0)  # a point of dom B
    img = S.image(y)
    expect = mt.set_translate(B.image(y), M1 @ y + M2 @ y + f)
    assert np.allclose(img.lo, expect.lo) and np.allclose(img.hi, expect.hi)
    assert (D1 + D2).nonlinear_part() is None and (B + mt.Zero(X)).linear_part() is None


@SET
@given(seeds, dims, lams)
def test_sum_of_linear_terms_and_translation_is_exact(seed, n, lam):
    rng = np.random.default_rng(seed)
    X = weighted_space(rng, n)
    M1, M2 = monotone_matrix(rng, X), monotone_matrix(rng, X, skew=True)
    f = rng.standard_normal(n)
    S = mt.Linear(X, M1) + mt.Linear(X, M2) + f
    x = rng.standard_normal(n)
    r = S.resolve(x, lam)
    assert r.exact
    np.testing.assert_allclose(r.value + lam * ((M1 + M2) @ r.value + f), x, atol=1e-9 * (1 + np.abs(x).max()))


@SET
@given(seeds, dims, lams)
def test_sum_single_nonlinear_term_with_shift(seed, n, lam):
    rng = np.random.default_rng(seed)
    X = weighted_space(rng, n)
    B = nemytskii(rng, X)
    f = rng.standard_normal(n)
    S = mt.Sum(B, mt.Translate(mt.Zero(X), f))
    y, g = assert_inclusion(S, 3 * rng.standard_normal(n), lam)
    assert B.image(y).distance(g - f) <= 1e-8 * (1 + np.linalg.norm(g))


def test_sum_rockafellar_condition_and_space_mismatch():
    with pytest.raises(ValueError, match="Rockafellar"):
        mt.NormalCone(0.0, 1.0) + mt.NormalCone(2.0, 3.0)
    with pytest.raises(ValueError, match="Rockafellar"):
        mt.NormalCone(0.0, 1.0) + mt.NormalCone(1.0, 3.0)  # touching domains: interiors do not meet
    ok = mt.NormalCone(0.0, 2.0) + mt.FunnelBarrier(1.0)  # interiors meet on (0, 1)
    assert isinstance(ok, mt.Sum)
    with pytest.raises(ValueError, match="same space"):
        mt.Zero(mt.Space([1.0, 2.0])) + mt.Linear(mt.Space([1.0, 3.0]), np.eye(2)) + mt.Nemytskii(mt.Space([1.0, 2.0]), mt.Coulomb())


def test_acceptance_interface_of_issue_2():
    rng = np.random.default_rng(42)
    n = 8
    weights, levels, viscous = rng.uniform(0.5, 2, n), rng.uniform(0.1, 1, n), rng.uniform(0, 1, n)
    X = mt.Space(weights)
    B = mt.Nemytskii(X, [mt.Coulomb(level=a, viscous=b) for a, b in zip(levels, viscous)])
    K = rng.standard_normal((n, n))
    M = (K - K.T) / weights[:, None]  # W M skew
    D = mt.Linear(X, M)
    A = D + B
    x, lam = 2 * rng.standard_normal(n), 0.5
    y = A.resolvent(x, lam)
    v = (x - y) / lam
    assert A.image(y).contains(v, tol=1e-6)
    # the inclusion by hand: v - M y ∈ B(y) = box of Coulomb intervals
    assert B.image(y).contains(v - M @ y, tol=1e-6)
    assert mt.Coulomb(level=1.0).resolvent(3.0, 0.5) == 2.5


@SET
@given(seeds, st.integers(1, 30), lams)
def test_nemytskii_batched_evaluation_matches_entrywise_scalar_laws(seed, n, lam):
    """Grouping/batching of distinct law objects must not change anything: compare with a loop over
    the scalar laws, (J x)_i = J^{F_i}_{lam s_i}(s_i x_i) / s_i and (Bx)_i = F_i(s_i x_i)."""
    rng = np.random.default_rng(seed)
    X = weighted_space(rng, n)
    B = nemytskii(rng, X)
    x = 3 * rng.standard_normal(n)
    y = B.resolvent(x, lam)
    s = B.scale
    expect = np.array([law.resolvent(si * xi, lam * si) / si for law, si, xi in zip(B.laws, s, x)])
    np.testing.assert_allclose(y, expect, rtol=1e-13, atol=1e-13)
    v = rng.standard_normal(n) * 0.5
    lo, hi = B.bounds(v)
    for i, law in enumerate(B.laws):
        a, b = law.bounds(s[i] * v[i])
        assert (np.isnan(a) and np.isnan(lo[i])) or (a == lo[i] and b == hi[i])
