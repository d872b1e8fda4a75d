"""Relations (paper §2): images, domain, range, inverse, λA, A + B, Cartesian products, functions,
and the set algebra behind image sums (checked by membership of sampled elements)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import monotone as mt

SET = settings(deadline=None, max_examples=40)
finite = st.floats(-10, 10)


def boxes(n):
    return st.lists(st.tuples(finite, st.floats(0, 5)), min_size=n, max_size=n).map(
        lambda p: mt.Box([a for a, _ in p], [a + w for a, w in p]))


@SET
@given(st.integers(1, 4).flatmap(lambda n: st.tuples(boxes(n), boxes(n), st.integers(0, 2 ** 31))))
def test_minkowski_sum_of_boxes(args):
    C1, C2, seed = args
    rng = np.random.default_rng(seed)
    S = mt.set_sum(C1, C2)
    a = C1.lo + rng.random(C1.dim) * (C1.hi - C1.lo)
    b = C2.lo + rng.random(C2.dim) * (C2.hi - C2.lo)
    assert S.contains(a + b, tol=1e-12)
    # a point beyond the sum of the upper ends is outside
    assert not S.contains(C1.hi + C2.hi + 1.0, tol=1e-9)


@SET
@given(st.integers(1, 4).flatmap(lambda n: st.tuples(boxes(n), st.one_of(st.just(0.0), st.floats(0.01, 5), st.floats(-5, -0.01)),
                                                           st.integers(0, 2 ** 31))))
def test_scaling_and_translation_of_sets(args):
    C, lam, seed = args
    rng = np.random.default_rng(seed)
    c = C.lo + rng.random(C.dim) * (C.hi - C.lo)
    p = rng.standard_normal(C.dim)
    assert mt.set_scale(lam, C).contains(lam * c, tol=1e-12)
    assert mt.set_translate(C, p).contains(c + p, tol=1e-12)
    if lam != 0:
        # scaling is a bijection: lam*C contains lam*v only if C contains v
        v = C.hi + 1.0
        assert not mt.set_scale(lam, C).contains(lam * v, tol=1e-9 * abs(lam))


def test_set_algebra_special_cases():
    P = mt.Point([1.0, 2.0])
    B = mt.Box([0.0, -np.inf], [1.0, 0.0])
    S = mt.set_sum(P, B)
    assert S.contains([1.5, -100.0]) and not S.contains([2.5, 0.0])
    assert isinstance(mt.set_sum(P, mt.EmptySet(2)), mt.EmptySet)
    assert isinstance(mt.set_scale(0.0, B), mt.Point)  # 0·C = {0} for nonempty C
    Q = mt.ProductSet([mt.Interval(0, 1), mt.Point(3.0)])
    QS = mt.set_sum(Q, mt.Box([1.0, 1.0], [2.0, 1.0]))
    assert QS.contains([2.5, 4.0]) and not QS.contains([0.5, 4.0])
    F = mt.FiniteSet([[0.0], [1.0]])
    assert mt.set_sum(F, mt.FiniteSet([[10.0]])).contains([11.0])
    with pytest.raises(NotImplementedError):
        mt.set_sum(F, mt.Interval(0, 1))
    with pytest.raises(ValueError, match="dimensions"):
        mt.set_sum(P, mt.Point(1.0))


def test_function_is_a_relation_with_singleton_images():
    f = mt.Function(lambda x: np.array([x[0] ** 2, x[0] + x[1]]), 2, 2)
    img = f.image([3.0, 1.0])
    assert isinstance(img, mt.Point) and img.contains([9.0, 4.0], tol=0) and img.is_singleton
    assert f.in_domain([0.0, 0.0])
    np.testing.assert_array_equal(f([1.0, 2.0]), [1.0, 3.0])
    g = mt.Function(lambda x: np.sqrt(x), 1, domain=lambda x: x[0] >= 0)
    assert not g.in_domain([-1.0]) and isinstance(g.image([-1.0]), mt.EmptySet)
    with pytest.raises(NotImplementedError, match="range"):
        f.range()
    with pytest.raises(ValueError, match="shape"):
        f.image([1.0])
    with pytest.raises(ValueError, match="callable"):
        mt.Function(3, 1)


def test_graph_relation_inverse_range_sum_and_scaling():
    G = mt.GraphRelation([([0.0], [1.0]), ([0.0], [2.0]), ([1.0], [5.0])], 1)
    assert len(G.image([0.0])) == 2 and G.image([0.0]).contains([2.0])
    assert not G.in_domain([3.0])
    R = G.range()
    assert R.contains([1.0]) and R.contains([5.0]) and not R.contains([0.0])
    Gi = G.inverse()
    assert Gi.image([2.0]).contains([0.0]) and Gi.image([5.0]).contains([1.0]) and not Gi.in_domain([3.0])
    # (A^{-1})^{-1} = A as graphs
    back = Gi.inverse()
    assert sorted(p.tolist()[0] for p in back.image([0.0]).points) == [1.0, 2.0]
    # λA and A + B on images
    assert (3.0 * G).image([0.0]).contains([6.0]) and (-1.0 * G).image([1.0]).contains([-5.0])
    H = mt.GraphRelation([([0.0], [10.0])], 1)
    S = G + H
    assert S.image([0.0]).contains([12.0]) and not S.in_domain([1.0])  # dom(A+B) = dom A ∩ dom B
    # (λA)^{-1}(y) = A^{-1}(y/λ)
    assert (2.0 * G).inverse().image([10.0]).contains([1.0])


def test_cartesian_products():
    A = mt.GraphRelation([([0.0], [1.0])], 1)
    f = mt.Function(lambda x: 2 * x, 1)
    P = mt.cartesian(A, mt.GraphRelation([([1.0], [3.0]), ([1.0], [4.0])], 1))
    assert P.image([0.0, 1.0]).contains([1.0, 4.0]) and len(P.image([0.0, 1.0])) == 2
    assert not P.in_domain([1.0, 1.0])
    Q = mt.cartesian(f, mt.Function(lambda x: -x, 1))
    assert Q.image([1.0, 2.0]).contains([2.0, -2.0], tol=0)
    M = mt.cartesian(mt.Coulomb(1.0), mt.NormalCone(0, 1))
    assert isinstance(M, mt.Product) and isinstance(M, mt.MaximalMonotone)
    assert M.inverse().image(np.array([0.5, 3.0])).contains([0.0, 1.0])


def test_maximal_monotone_operators_are_relations():
    C = mt.Coulomb(1.0, 0.5)
    assert isinstance(C, mt.Relation)
    assert C.X.dim == 1 and C.Y.dim == 1
    inv = C.inverse()
    assert isinstance(inv, mt.MaximalMonotone)
    # graph of C^{-1} is the swapped graph of C: (v, g) ∈ C  <=>  (g, v) ∈ C^{-1}
    for v in (-2.0, 0.0, 0.7):
        lo, hi = C.bounds(v)
        for g in (lo, 0.5 * (lo + hi), hi):
            assert inv.image(g).contains(v, tol=1e-12)
    # sums of a maximal monotone operator with a plain relation are plain relations
    f = mt.Function(lambda x: x ** 3, 1)
    S = C + f
    assert isinstance(S, mt.Relation) and not isinstance(S, mt.MaximalMonotone)
    assert S.image(1.0).contains(2.5, tol=1e-12)
    # an array translation keeps maximal monotonicity
    X = mt.Space([1.0, 2.0])
    T = np.array([1.0, -1.0]) + mt.Nemytskii(X, mt.Coulomb(1.0))
    assert isinstance(T, mt.Translate)
    assert T.image(np.array([1.0, 0.0])).contains([2.0, -1.5])


def test_relation_from_image_map_and_errors():
    A = mt.Relation(lambda x: mt.Interval(x[0], x[0] + 1) if x[0] >= 0 else mt.EmptySet(1), 1)
    assert A.in_domain([0.5]) and not A.in_domain([-0.5])
    assert (2.0 * A).image([1.0]).contains([3.9]) and not (2.0 * A).image([1.0]).contains([1.9])
    assert (A - A).image([0.0]).contains([0.0]) and (A - A).image([0.0]).contains([-1.0])
    with pytest.raises(NotImplementedError, match="inverse"):
        A.inverse().image([0.5])
    with pytest.raises(ValueError, match="callable"):
        mt.Relation(5, 1)
    with pytest.raises(ValueError, match="different spaces"):
        mt.Relation(lambda x: mt.Point(x), 1) + mt.Relation(lambda x: mt.Point(x), 2)


def test_ranges_of_operators():
    X = mt.Space([1.0, 2.0, 3.0])
    B = mt.Nemytskii(X, [mt.Coulomb(1.0), mt.Saturation(2.0), mt.Coulomb(0.5, 1.0)], scale=[2.0, 1.0, 0.5])
    R = B.range()
    rng = np.random.default_rng(0)
    for _ in range(20):  # every image element lies in the range
        x = 3 * rng.standard_normal(3)
        C = B.image(x)
        assert R.contains(C.lo, tol=0) and R.contains(C.hi, tol=0)
    assert not R.contains([1.5, 0.0, 0.0])
    P = mt.Product(mt.Coulomb(1.0), B)
    assert P.range().contains([1.0, -1.0, 2.0, 100.0])
    with pytest.raises(NotImplementedError, match="range"):
        mt.Linear(X, np.eye(3)).range()
