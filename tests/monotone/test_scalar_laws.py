"""Scalar maximal monotone laws: graph monotonicity, resolvent inclusion against image(),
firm nonexpansiveness, Yosida properties, potentials (subgradient inequality, prox optimality),
inverses, ranges, and errors for bad input."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import monotone as mt

SET = settings(deadline=None, max_examples=40)

ARCTAN = mt.MonotoneFunction(np.arctan)
CUBE = mt.MonotoneFunction(lambda v: v ** 3 + 0.5 * v)
RAMP = mt.MonotoneFunction(lambda v: np.maximum(v, 0.0), lipschitz=1.0)

FIXED_LAWS = [
    mt.Coulomb(level=1.0), mt.Coulomb(level=0.7, viscous=0.3), mt.Coulomb(level=0.0, viscous=2.0),
    mt.Saturation(level=1.5, slope=2.0), mt.DeadZone(0.5, slope=3.0),
    mt.NormalCone(-1.0, 2.0), mt.NormalCone(0.0, np.inf), mt.NormalCone(1.0, 1.0),
    mt.Relay(-0.5, 2.0), mt.Relay(-np.inf, 1.0),
    ARCTAN, CUBE, RAMP, mt.FunnelBarrier(2.0), mt.Zero(),
    mt.Coulomb(0.7, 0.3).inverse(), mt.Coulomb(1.0).inverse(), mt.Saturation(1.5, 2.0).inverse(),
    mt.NormalCone(-1.0, 2.0).inverse(), mt.FunnelBarrier(2.0).inverse(), ARCTAN.inverse(),
]
LAW_IDS = [repr(l) for l in FIXED_LAWS]

pos = st.floats(0.05, 5.0)
laws = st.one_of(
    st.sampled_from(FIXED_LAWS),
    st.builds(mt.Coulomb, st.floats(0, 3), st.one_of(st.just(0.0), st.floats(1e-3, 2))),
    st.builds(mt.Saturation, pos, pos),
    st.builds(mt.DeadZone, st.floats(0, 2), pos),
    st.builds(lambda lo, w: mt.NormalCone(lo, lo + w), st.floats(-3, 1), st.floats(0, 3)),
    st.builds(lambda lo, w: mt.Relay(lo, lo + w), st.floats(-3, 1), st.floats(0, 3)),
    st.builds(mt.FunnelBarrier, pos),
)
reals = st.floats(-20, 20)
lams = st.floats(0.01, 10.0)


def element(law, v, t):
    """An element of F(v), parametrised by t in [0, 1] (infinite ends replaced by finite points)."""
    lo, hi = law.bounds(v)
    assert not np.isnan(lo), f"{law!r}: v={v} expected in the domain"
    if np.isinf(lo) and np.isinf(hi):
        return 10.0 * (2 * t - 1)
    if np.isinf(lo):
        return hi - 10.0 * t
    if np.isinf(hi):
        return lo + 10.0 * t
    return lo + t * (hi - lo)


@SET
@given(laws, reals, reals, st.floats(0, 1), st.floats(0, 1))
def test_graph_is_monotone(law, u1, u2, t1, t2):
    # points of the domain (including end points of proper domains) via the projection-like map J_1
    v1, v2 = law.resolvent(u1, 1.0), law.resolvent(u2, 1.0)
    g1, g2 = element(law, v1, t1), element(law, v2, t2)
    assert (v1 - v2) * (g1 - g2) >= -1e-12 * (1 + abs(g1) + abs(g2))


@SET
@given(laws, reals, lams)
def test_resolvent_inclusion_against_image(law, x, lam):
    y = law.resolvent(x, lam)
    assert isinstance(y, float)
    g = (x - y) / lam
    img = law.image(y)
    assert not isinstance(img, mt.EmptySet), "J x must lie in dom F"
    assert img.contains(g, tol=1e-9 * (1 + abs(g)) + 1e-9 * abs(x) / lam), (law, x, lam, y, g, img)
    # the Yosida approximation is this element: A_lam x ∈ A(J_lam x)
    assert img.contains(law.yosida(x, lam), tol=1e-9 * (1 + abs(g)) + 1e-9 * abs(x) / lam)


@SET
@given(laws, reals, reals, lams)
def test_firmly_nonexpansive_and_yosida_lipschitz(law, x, y, lam):
    jx, jy = law.resolvent(x, lam), law.resolvent(y, lam)
    d = jx - jy
    assert d * d <= d * (x - y) + 1e-12 * (1 + abs(x) + abs(y)) ** 2
    ax, ay = law.yosida(x, lam), law.yosida(y, lam)
    assert abs(ax - ay) <= abs(x - y) / lam * (1 + 1e-9) + 1e-11 * (1 + abs(x) + abs(y)) / lam


@SET
@given(laws, reals)
def test_yosida_increases_to_minimal_section(law, u):
    x = law.resolvent(u, 0.3)  # a point of dom F
    if not law.in_domain(x):
        return
    a0 = abs(law.minimal_section(x))
    # resolvent error (rounding or root tolerance) divided by lam bounds the error of A_lam x; go down to
    # lam = 1e-10 where that is small (the rate |A_lam x - A°x| ~ lam F'(x) F(x) is slow near the barrier)
    err = 8 * np.finfo(float).eps + law.resolvent_tol
    lams = [l for l in 10.0 ** -np.arange(0, 11) if err * (1 + abs(x)) / l <= 1e-5 * (1 + a0)]
    norms = [abs(law.yosida(x, lam)) for lam in lams]
    slack = [1e-9 * (1 + a0) + err * (1 + abs(x)) / l for l in lams]
    assert all(b >= a - sa - sb for a, b, sa, sb in zip(norms, norms[1:], slack, slack[1:])), norms
    assert all(n <= a0 + s for n, s in zip(norms, slack)), (norms, a0)
    assert lams[-1] <= 1e-6 and abs(norms[-1] - a0) <= 1e-3 * (1 + a0), (norms, a0)


@pytest.mark.parametrize("law", FIXED_LAWS, ids=LAW_IDS)
def test_vectorised_matches_scalar(law):
    x = np.linspace(-4, 4, 41)
    yv = law.resolvent(x, 0.7)
    assert isinstance(yv, np.ndarray) and yv.shape == x.shape
    ys = np.array([law.resolvent(float(t), 0.7) for t in x])
    np.testing.assert_allclose(yv, ys, rtol=1e-12, atol=1e-12)
    lo, hi = law.bounds(x)
    for t, a, b in zip(x, lo, hi):
        la, lb = law.bounds(float(t))
        assert (np.isnan(a) and np.isnan(la)) or (a == la and b == lb)


POTENTIAL_LAWS = [l for l in FIXED_LAWS if type(l).__name__ not in ("MonotoneFunction", "_InverseFunction")]


@pytest.mark.parametrize("law", POTENTIAL_LAWS, ids=[repr(l) for l in POTENTIAL_LAWS])
def test_potential_subgradient_and_prox_optimality(law):
    """F = ∂φ: φ(u) >= φ(v) + g (u - v) for g ∈ F(v); J_lam x minimises (y - x)²/2 + lam φ(y)."""
    try:
        law.potential(0.0)
    except NotImplementedError:
        pytest.skip("no closed-form potential")
    rng = np.random.default_rng(1)
    us = np.linspace(-5, 5, 2001)
    phi_u = law.potential(us)
    for v in law.resolvent(rng.uniform(-6, 6, 30), 1.0):
        if not law.in_domain(v):
            continue
        for t in (0.0, 0.5, 1.0):
            g = element(law, v, t)
            ok = np.isinf(phi_u) | (phi_u >= law.potential(v) + g * (us - v) - 1e-10 * (1 + np.abs(us)))
            assert ok.all(), (law, v, g)
    for x in rng.uniform(-6, 6, 30):
        lam = 0.4
        y = law.resolvent(x, lam)
        obj = lambda z: 0.5 * (z - x) ** 2 + lam * law.potential(z)
        grid_min = np.min(np.where(np.isinf(phi_u), np.inf, 0.5 * (us - x) ** 2 + lam * phi_u))
        assert obj(y) <= grid_min + 1e-12 * (1 + abs(grid_min))


@SET
@given(laws, reals, st.floats(0, 1))
def test_inverse_graph_is_swapped_graph(law, u, t):
    v = law.resolvent(u, 1.0)
    g = element(law, v, t)
    inv = law.inverse()
    img = inv.image(g)
    assert img.contains(v, tol=1e-9 * (1 + abs(v))), (law, inv, v, g, img)
    # the range of F contains g (closure)
    assert law.range().contains(g, tol=1e-12 * (1 + abs(g)))


@pytest.mark.parametrize("law", FIXED_LAWS, ids=LAW_IDS)
def test_double_inverse_has_the_same_graph(law):
    inv2 = law.inverse().inverse()
    # 24 points avoid v = ±1 exactly, where the float artefact documented in _InverseFunction
    # (f saturating at an asymptotic range end) makes FunnelBarrier^{-1}^{-1}(±1) nonempty
    for v in np.linspace(-3, 3, 24):
        a, b = law.bounds(v)
        c, d = inv2.bounds(v)
        if np.isnan(a):
            assert np.isnan(c)
        else:
            np.testing.assert_allclose([c, d], [a, b], rtol=1e-8, atol=1e-8)


def test_closed_form_values():
    assert mt.Coulomb(level=1.0).resolvent(3.0, 0.5) == 2.5
    assert mt.Coulomb(level=1.0).resolvent(0.4, 0.5) == 0.0  # exact sticking
    assert mt.Coulomb(level=1.0, viscous=1.0).resolvent(-3.0, 1.0) == -1.0
    assert mt.Saturation(level=1.0, slope=1.0).resolvent(5.0, 1.0) == 4.0
    assert mt.Saturation(level=1.0, slope=1.0).resolvent(1.0, 1.0) == 0.5
    assert mt.DeadZone(1.0, slope=1.0).resolvent(3.0, 1.0) == 2.0
    assert mt.DeadZone(1.0).resolvent(0.5, 7.0) == 0.5
    assert mt.NormalCone(-1.0, 2.0).resolvent(5.0, 3.0) == 2.0
    assert mt.Relay(-1.0, 2.0).resolvent(5.0, 1.0) == 3.0
    assert mt.Relay(-1.0, 2.0).resolvent(1.5, 1.0) == 0.0
    assert mt.Zero().resolvent(1.25, 9.0) == 1.25


def test_funnel_barrier_resolvent_against_cubic_roots_and_barrier():
    F = mt.FunnelBarrier(k=1.5)
    for x in [-7.0, -0.9, -1e-3, 0.0, 0.2, 0.99, 3.0, 40.0]:
        for lam in [1e-3, 0.1, 1.0, 30.0]:
            y = F.resolvent(x, lam)
            c = lam * F.k
            roots = np.roots([-1.0, x, 1.0 + c, -x])  # y(1-y²) + c y - x(1-y²) = 0
            inside = [r.real for r in roots if abs(r.imag) < 1e-9 and abs(r.real) < 1]
            assert len(inside) == 1
            assert abs(y - inside[0]) <= 1e-9, (x, lam, y, inside)
            assert abs(y) < 1
    for x in [1e6, -1e12, 1e300, -1e300]:
        y = F.resolvent(x, 1e-3)
        assert abs(y) < 1 and np.sign(y) == np.sign(x)
    assert F.resolve(0.5, 1.0).exact is False
    assert isinstance(F.image(1.0), mt.EmptySet) and isinstance(F.image(-1.2), mt.EmptySet)
    assert not F.in_domain(1.0) and F.in_domain(0.999)
    assert F.potential(1.0) == np.inf
    with pytest.raises(ValueError, match="domain"):
        F.minimal_section(1.5)


def test_monotone_function_resolvent_residual_and_report():
    x = np.array([-30.0, -1.0, 0.0, 0.3, 12.0])
    r = ARCTAN.resolve(x, 2.0)
    assert r.exact is False and 0 < r.tol <= 1e-12
    res = r.value + 2.0 * np.arctan(r.value) - x
    assert np.max(np.abs(res)) <= 1e-10
    y = CUBE.resolvent(100.0, 5.0)
    assert abs(y + 5.0 * (y ** 3 + 0.5 * y) - 100.0) <= 1e-9


def test_range_examples():
    assert (mt.Coulomb(2.0).range().lower, mt.Coulomb(2.0).range().upper) == (-2.0, 2.0)
    assert mt.Coulomb(2.0, 0.1).range().upper == np.inf
    r = ARCTAN.range()
    assert abs(r.upper - np.pi / 2) < 1e-12 and abs(r.lower + np.pi / 2) < 1e-12
    assert not ARCTAN.inverse().in_domain(np.pi / 2 + 1e-6)
    assert ARCTAN.inverse().in_domain(1.5)
    assert (mt.NormalCone(0, np.inf).range().lower, mt.NormalCone(0, np.inf).range().upper) == (-np.inf, 0.0)


def test_inverse_closed_forms():
    assert isinstance(mt.Coulomb(1.0, 0.5).inverse(), mt.DeadZone)
    assert isinstance(mt.Coulomb(1.0).inverse(), mt.NormalCone)
    assert isinstance(mt.DeadZone(1.0, 2.0).inverse(), mt.Coulomb)
    assert isinstance(mt.NormalCone(-1, 1).inverse(), mt.Relay)
    assert isinstance(mt.Saturation(1.0, 2.0).inverse().inverse(), mt.Saturation)
    # Coulomb^{-1}(y) = 0 for |y| < level: the stick band
    inv = mt.Coulomb(1.0).inverse()
    assert inv.image(0.3).contains(0.0, tol=0) and not inv.in_domain(1.3)


@pytest.mark.parametrize("law", FIXED_LAWS, ids=LAW_IDS)
@pytest.mark.parametrize("lam", [0.0, -1.0, np.nan, np.inf, "a"])
def test_bad_lambda_raises(law, lam):
    with pytest.raises(ValueError, match="lam"):
        law.resolvent(1.0, lam)
    with pytest.raises(ValueError, match="lam"):
        law.yosida(1.0, lam)


def test_nonfinite_x_raises():
    with pytest.raises(ValueError, match="finite"):
        mt.Coulomb().resolvent(np.nan, 1.0)


def test_points_outside_a_proper_domain():
    N = mt.NormalCone(0.0, 1.0)
    assert isinstance(N.image(2.0), mt.EmptySet) and not N.in_domain(-0.1)
    assert N.image(1.0).contains(1e6) and not N.image(1.0).contains(-1.0)
    with pytest.raises(ValueError, match="domain"):
        N.minimal_section(3.0)
    with pytest.raises(ValueError, match="scalar"):
        N.image(np.array([0.1, 0.2]))


@pytest.mark.parametrize("make, match", [
    (lambda: mt.Coulomb(level=-1), "level"),
    (lambda: mt.Coulomb(level=1, viscous=-0.1), "viscous"),
    (lambda: mt.Saturation(level=0.0), "level"),
    (lambda: mt.Saturation(slope=-1.0), "slope"),
    (lambda: mt.DeadZone(-1.0), "width"),
    (lambda: mt.DeadZone(1.0, slope=0.0), "slope"),
    (lambda: mt.NormalCone(2.0, 1.0), "lo <= hi"),
    (lambda: mt.Relay(np.inf, np.inf), "lo <= hi"),
    (lambda: mt.FunnelBarrier(0.0), "k"),
    (lambda: mt.FunnelBarrier(np.nan), "k"),
    (lambda: mt.MonotoneFunction(lambda v: -v), "decreases between v="),
    (lambda: mt.MonotoneFunction(np.sin), "decreases between v="),
    (lambda: mt.MonotoneFunction(lambda v: 2 * v, lipschitz=1.0), "lipschitz"),
    (lambda: mt.MonotoneFunction(lambda v: np.log(np.abs(v) + 1) * np.nan), "finite"),
    (lambda: mt.MonotoneFunction(3.0), "callable"),
])
def test_non_monotone_or_invalid_laws_raise(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_monotone_function_accepts_overflowing_but_monotone_f():
    E = mt.MonotoneFunction(np.exp)
    y = E.resolvent(3.0, 0.5)
    assert abs(y + 0.5 * np.exp(y) - 3.0) < 1e-12


def test_independent_implementations_agree():
    """Relay(-a, a) and Coulomb(a) are the same graph, written twice; so are DeadZone(w, s) and the
    inverse of Coulomb(w, 1/s) via MonotoneFunction root finding."""
    import math

    x = np.linspace(-5, 5, 101)
    np.testing.assert_array_equal(mt.Relay(-0.7, 0.7).resolvent(x, 0.9), mt.Coulomb(0.7).resolvent(x, 0.9))
    dz = mt.DeadZone(0.5, slope=2.0)
    mf = mt.MonotoneFunction(lambda v: 2.0 * math.copysign(max(abs(v) - 0.5, 0.0), v))  # scalar-only f
    np.testing.assert_allclose(mf.resolvent(x, 0.3), dz.resolvent(x, 0.3), atol=1e-11)


def test_funnel_barrier_resolvent_terminates_on_extreme_inputs():
    F = mt.FunnelBarrier(1.0)
    xs = np.concatenate([[5e-324, 1e-320, 2.2e-308], np.logspace(-320, 300, 400)])
    xs = np.concatenate([xs, -xs])
    for lam in (1e-300, 1e-3, 1.0, 1e3, 1e300):
        y = F.resolvent(xs, lam)
        assert np.all(np.abs(y) < 1) and np.all(np.sign(y) * np.sign(xs) >= 0) and np.all(np.abs(y) <= np.abs(xs))
