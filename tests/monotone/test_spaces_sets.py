"""Spaces (inner-product axioms, Riesz maps, products) and closed convex sets (projection
characterisation, membership, minimal-norm element)."""
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings, strategies as st

import monotone as mt

SET = settings(deadline=None, max_examples=40)
seeds = st.integers(0, 2 ** 31 - 1)


def space(rng, n, gram):
    if gram:
        G = rng.standard_normal((n, n))
        return mt.Space(G @ G.T + 0.5 * np.eye(n))
    return mt.Space(rng.uniform(0.1, 10, n))


@SET
@given(seeds, st.integers(1, 6), st.booleans())
def test_inner_product_axioms_and_riesz(seed, n, gram):
    rng = np.random.default_rng(seed)
    X = space(rng, n, gram)
    x, y, z = (rng.standard_normal(n) for _ in range(3))
    a = rng.standard_normal()
    assert np.isclose(X.inner(x, y), X.inner(y, x), rtol=1e-12, atol=1e-12)
    assert np.isclose(X.inner(a * x + z, y), a * X.inner(x, y) + X.inner(z, y), rtol=1e-10, atol=1e-10)
    assert X.inner(x, x) > 0
    assert abs(X.inner(x, y)) <= X.norm(x) * X.norm(y) * (1 + 1e-12)  # Cauchy-Schwarz
    np.testing.assert_allclose(X.inv_riesz(X.riesz(x)), x, rtol=1e-9, atol=1e-9)
    assert np.isclose(X.inner(x, y), x @ X.gram_matrix() @ y, rtol=1e-12, atol=1e-12)


def test_diagonal_and_gram_agree_and_sparse_gram():
    w = np.array([1.0, 2.0, 3.0])
    x, y = np.array([1.0, -1.0, 2.0]), np.array([0.5, 0.0, 1.0])
    assert mt.Space(w).inner(x, y) == pytest.approx(0.5 + 6.0)
    assert mt.Space(np.diag(w)).inner(x, y) == pytest.approx(mt.Space(w).inner(x, y))
    assert mt.Space(sp.diags(w)).inner(x, y) == pytest.approx(6.5)
    assert mt.Space(3).inner(x, y) == pytest.approx(2.5)


def test_product_space_split_join_and_orthogonality():
    X1, X2 = mt.Space([1.0, 2.0]), mt.Space([3.0])
    P = mt.ProductSpace(X1, X2)
    x = np.array([1.0, 2.0, 3.0])
    a, b = P.split(x)
    np.testing.assert_array_equal(P.join([a, b]), x)
    assert P.block(1) == slice(2, 3)
    assert P.inner(x, x) == pytest.approx(X1.inner(a, a) + X2.inner(b, b))
    G = mt.ProductSpace(mt.Space(np.array([[2.0, 1.0], [1.0, 2.0]])), X2)
    assert not G.is_diagonal and G.inner(x, x) == pytest.approx(np.array([1, 2]) @ [[2, 1], [1, 2]] @ [1, 2] + 27)


@pytest.mark.parametrize("bad, match", [
    (0, "dimension"), ([1.0, -1.0], "> 0"), ([1.0, np.nan], "finite"), (np.array([[1.0, 2.0], [0.0, 1.0]]), "symmetric"),
    (np.array([[1.0, 2.0], [2.0, 1.0]]), "positive definite"), (np.ones((2, 3)), "square"), ([], "non-empty"),
])
def test_space_rejects_bad_weights(bad, match):
    with pytest.raises(ValueError, match=match):
        mt.Space(bad)


def test_check_vector_errors():
    X = mt.Space(3)
    with pytest.raises(ValueError, match="shape"):
        X.check_vector(np.ones(2))
    with pytest.raises(ValueError, match="finite"):
        X.check_vector([1.0, np.inf, 0.0])
    with pytest.raises(ValueError, match="ProductSpace"):
        mt.ProductSpace(3)


boxes = st.integers(1, 4).flatmap(lambda n: st.lists(
    st.tuples(st.one_of(st.floats(-5, 5), st.just(-np.inf)), st.one_of(st.floats(0, 5), st.just(np.inf))),
    min_size=n, max_size=n))


@SET
@given(boxes, seeds)
def test_box_projection_is_the_nearest_point(spec, seed):
    lo = np.array([a for a, _ in spec])
    hi = np.array([a + w if np.isfinite(a) else w for a, w in spec])
    B = mt.Box(lo, hi)
    rng = np.random.default_rng(seed)
    v = 10 * rng.standard_normal(B.dim)
    p = B.project(v)
    assert B.contains(p, tol=0)
    # variational characterisation: <v - p, c - p> <= 0 for all c in B
    for _ in range(10):
        c = np.clip(10 * rng.standard_normal(B.dim), lo, hi)
        assert np.dot(v - p, c - p) <= 1e-12 * (1 + np.abs(v).max() ** 2)
        assert np.linalg.norm(v - p) <= np.linalg.norm(v - c) + 1e-12
    z = B.nearest_to_zero()
    assert B.contains(z, tol=0) and np.linalg.norm(z) <= np.linalg.norm(np.clip(rng.standard_normal(B.dim), lo, hi)) + 1e-15
    assert B.contains(v, tol=1e-9) == bool(np.all((v >= lo) & (v <= hi)))


def test_sets_basic():
    I = mt.Interval(-1.0, 2.0)
    assert I.contains(2.0 + 1e-10, tol=1e-9) and not I.contains(2.1, tol=1e-9)
    assert I.nearest_to_zero()[0] == 0.0 and mt.Interval(1.0, 3.0).nearest_to_zero()[0] == 1.0
    assert mt.Point([1.0, 2.0]).is_singleton and not I.is_singleton
    E = mt.EmptySet(2)
    assert not E.contains([0.0, 0.0]) and E.distance([0, 0]) == np.inf
    with pytest.raises(ValueError, match="empty"):
        E.project([0.0, 0.0])
    with pytest.raises(ValueError, match="lo <= hi"):
        mt.Box([1.0], [0.0])
    P = mt.ProductSet([I, mt.Point(5.0)])
    assert P.contains([0.0, 5.0]) and not P.contains([0.0, 4.0]) and P.dim == 2
    np.testing.assert_array_equal(P.nearest_to_zero(), [0.0, 5.0])
    assert not mt.ProductSet([I, E]).contains([0.0, 0.0, 0.0])


def test_space_equality_and_hash_agree():
    """Equal spaces hash alike (a diagonal Space equals the Gram Space of its diagonal), and a
    large diagonal space compares without forming its dense Gram matrix."""
    import numpy as np
    import monotone as mt

    a, b = mt.Space([1.0, 2.0]), mt.Space(np.diag([1.0, 2.0]))
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    assert mt.Space([1.0, 2.0]) != mt.Space([1.0, 3.0])
    big = mt.Space(np.full(10 ** 6, 2.0))
    assert big == mt.Space(np.full(10 ** 6, 2.0))
