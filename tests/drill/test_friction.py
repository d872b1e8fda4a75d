"""Friction laws: operator axioms (monotonicity, resolvent inclusion, firm nonexpansiveness),
the monotonicity defect gamma of the non-monotone laws and their step-size condition."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from drill.model.friction import (ArctanFriction, Coulomb, PaperBitFriction, RegularisedCoulomb, Stribeck,
                            resolvent_slope)

MONOTONE_LAWS = [Coulomb(0.5, 0.1), Coulomb(1.0, 0.0), ArctanFriction(0.3), RegularisedCoulomb(0.5, 1e-3),
                 RegularisedCoulomb(2.0, 0.3), Stribeck(0.4, 0.8, 0.2, 0.05)]
reals = st.floats(-50, 50, allow_nan=False)
lams = st.floats(1e-3, 20.0)


def _in_image(law, v, f, tol):
    lo, hi = law.bounds(v)
    return lo - tol <= f <= hi + tol


@pytest.mark.parametrize("law", MONOTONE_LAWS, ids=repr)
@settings(deadline=None, max_examples=60)
@given(v1=reals, v2=reals)
def test_graph_is_monotone(law, v1, v2):
    lo1, hi1 = law.bounds(v1)
    lo2, hi2 = law.bounds(v2)
    for f1 in (lo1, hi1):
        for f2 in (lo2, hi2):
            assert (v1 - v2) * (f1 - f2) >= -1e-12 * (1 + abs(v1 - v2))


@pytest.mark.parametrize("law", MONOTONE_LAWS, ids=repr)
@settings(deadline=None, max_examples=60)
@given(x=reals, y=reals, lam=lams)
def test_resolvent_inclusion_and_firm_nonexpansiveness(law, x, y, lam):
    jx, jy = law.resolvent(x, lam), law.resolvent(y, lam)
    # x - Jx ∈ lam F(Jx)
    assert _in_image(law, jx, (x - jx) / lam, 1e-9 * (1 + abs(x)) / lam)
    # (Jx - Jy)(x - y) >= |Jx - Jy|^2
    assert (jx - jy) * (x - y) >= (jx - jy) ** 2 - 1e-12 * (1 + abs(x) + abs(y)) ** 2


def test_vectorised_resolvent_matches_scalar():
    x = np.linspace(-3, 3, 41)
    for law in MONOTONE_LAWS + [PaperBitFriction()]:
        vec = law.resolvent(x, 0.4)
        sca = np.array([law.resolvent(float(xi), 0.4) for xi in x])
        assert vec.shape == x.shape
        np.testing.assert_allclose(vec, sca, rtol=0, atol=1e-13)


def test_coulomb_sticks_exactly_and_regularised_does_not():
    c, r = Coulomb(0.5), RegularisedCoulomb(0.5, 1e-3)
    x = np.linspace(-0.49, 0.49, 11)
    assert np.all(c.resolvent(x, 1.0) == 0.0)
    assert np.all(np.abs(r.resolvent(x[x != 0], 1.0)) > 0)


def test_arctan_value_and_potential_derivative():
    a = ArctanFriction(0.3)
    v = np.linspace(-4, 4, 81)
    np.testing.assert_allclose(a(v), 0.3 * np.arctan(v))
    d = 1e-6
    np.testing.assert_allclose((a.potential(v + d) - a.potential(v - d)) / (2 * d), a(v), atol=1e-8)
    rc = RegularisedCoulomb(0.7, 0.2)
    np.testing.assert_allclose((rc.potential(v + d) - rc.potential(v - d)) / (2 * d), rc(v), atol=1e-8)


def test_paper_law_gamma_is_the_monotonicity_defect():
    law = PaperBitFriction(A=1.0, eps=1e-3, h=0.1, Delta=0.1)
    assert law.monotone is False
    # independent check of gamma = -inf F' on a fine grid, with F' by central differences of F
    v = np.linspace(1e-4, 0.6, 600001)
    d = 1e-7
    Fp = (law.value(v + d) - law.value(v - d)) / (2 * d)
    assert abs(-Fp.min() - law.gamma) <= 1e-5
    print(f"PaperBitFriction gamma = {law.gamma:.6f}  (A h / Delta = {1.0 * 0.1 / 0.1})")
    assert 0.6 < law.gamma < 1.0          # below the crude bound A h / Delta = 1
    # F + gamma I is monotone, F + 0.9 gamma I is not
    w = np.linspace(-1, 1, 200001)
    assert np.all(np.diff(law.value(w) + law.gamma * w) >= -1e-12)
    assert np.any(np.diff(law.value(w) + 0.9 * law.gamma * w) < 0)
    # the paper's law in its own sign convention is -F (§5)
    s = np.sqrt(0.3 ** 2 + 1e-6)
    assert law.value(0.3) == pytest.approx(0.3 / s * (1 + 0.1 * np.exp(-s / 0.1)))


@settings(deadline=None, max_examples=60)
@given(x=reals, y=reals, frac=st.floats(0.01, 0.95))
def test_paper_law_resolvent_below_step_restriction(x, y, frac):
    law = PaperBitFriction()
    lam = frac / law.gamma                 # 1 - lam*gamma > 0
    jx, jy = law.resolvent(x, lam), law.resolvent(y, lam)
    assert abs(jx + lam * law.value(jx) - x) <= 1e-11 * (1 + abs(x))
    # the resolvent is increasing and (1 - lam*gamma)^-1 Lipschitz
    assert (jx - jy) * (x - y) >= -1e-12
    assert abs(jx - jy) <= abs(x - y) / (1 - lam * law.gamma) + 1e-10


def test_non_monotone_laws_reject_large_steps():
    law = PaperBitFriction()
    with pytest.raises(ValueError, match="1 - lam\\*gamma"):
        law.resolvent(0.3, 1.01 / law.gamma)
    s = Stribeck(1.0, 0.6, 0.1)
    assert s.gamma == pytest.approx(4.0) and not s.monotone
    with pytest.raises(ValueError, match="reduce the step size dt"):
        s.resolvent(2.0, 0.25)
    assert Stribeck(1.0, 0.6, 0.1, viscous=1.0).gamma == pytest.approx(3.0)
    assert Stribeck(0.5, 0.7, 0.1).gamma == 0.0 and Stribeck(0.5, 0.7, 0.1).monotone


@settings(deadline=None, max_examples=60)
@given(x=reals, y=reals, frac=st.floats(0.01, 0.95))
def test_stribeck_graph_and_resolvent(x, y, frac):
    law = Stribeck(1.0, 0.6, 0.1, viscous=0.05)
    lam = frac / law.gamma
    jx = law.resolvent(x, lam)
    assert _in_image(law, jx, (x - jx) / lam, 1e-9 * (1 + abs(x)) / lam)
    if abs(x) <= lam * law.mu_s:
        assert jx == 0.0                     # static friction sticks exactly
    # F + gamma I monotone: (v1 - v2)(f1 - f2 + gamma (v1 - v2)) >= 0
    for v1, v2 in ((x, y), (x / 50, y / 50)):
        lo1, hi1 = law.bounds(v1)
        lo2, hi2 = law.bounds(v2)
        for f1 in (lo1, hi1):
            for f2 in (lo2, hi2):
                assert (v1 - v2) * (f1 - f2 + law.gamma * (v1 - v2)) >= -1e-12 * (1 + abs(v1 - v2))
    # the static level at 0 and the kinetic level far out
    assert law.bounds(0.0) == (-1.0, 1.0)
    assert law.bounds(50.0)[0] == pytest.approx(0.6 + 0.05 * 50.0)


@pytest.mark.parametrize("law", MONOTONE_LAWS + [PaperBitFriction()], ids=repr)
def test_resolvent_slope_matches_finite_differences(law):
    lam = 0.3
    x = np.array([-2.3, -0.9, 0.7, 1.9, 3.1])
    d = 1e-6
    fd = (law.resolvent(x + d, lam) - law.resolvent(x - d, lam)) / (2 * d)
    np.testing.assert_allclose(resolvent_slope(law, x, lam), fd, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("make, match", [
    (lambda: ArctanFriction(-1.0), "gain"),
    (lambda: RegularisedCoulomb(0.5, 0.0), "eps"),
    (lambda: RegularisedCoulomb(-0.5, 0.1), "level"),
    (lambda: PaperBitFriction(Delta=0.0), "Delta"),
    (lambda: PaperBitFriction(A=np.nan), "A"),
    (lambda: Stribeck(1.0, 0.5, 0.0), "v_s"),
    (lambda: Stribeck(-1.0, 0.5, 0.1), "mu_s"),
    (lambda: Coulomb(0.5, -0.1), "viscous"),
])
def test_bad_parameters_raise(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_bad_lambda_raises():
    for law in MONOTONE_LAWS:
        with pytest.raises(ValueError, match="lam"):
            law.resolvent(1.0, 0.0)


def test_paper_bit_law_resolvent_newton_pingpong_regression():
    """Newton on y + lam F(y) = x ping-pongs across the steep core |y| < eps of the paper's bit
    law (x = 0.0087676, lam = 1/101 did not converge in 200 iterations); the bracket safeguard
    must bisect.  The inclusion residual is checked against the law's own value."""
    from drill.model.friction import PaperBitFriction

    law = PaperBitFriction()
    lam = 1.0 / 101.0
    for x in (0.0087676, 0.00876, -0.0087676):
        y = law.resolvent(x, lam)
        assert abs(y + lam * law.value(y) - x) < 1e-13
    xs = np.linspace(-0.05, 0.05, 4001)
    ys = law.resolvent(xs, lam)
    assert np.max(np.abs(ys + lam * law.value(ys) - xs)) < 1e-13
    assert np.all(np.diff(ys) > 0)  # 1 - lam*gamma > 0: the resolvent is strictly increasing


def test_safeguarded_newton_keeps_newton_steps_when_they_converge(monkeypatch):
    """The safeguard bisects only when a step did not halve the residual: Newton converging from
    one side of the bracket (which shrinks the bracket from that side only) is not interrupted.
    A bracket-width test forced a bisection every other step (28 iterations instead of ~4)."""
    import drill.model.friction as fr
    import monotone.laws.scalar as ms

    calls = []
    orig = ms.bracketed_roots

    def counting(fun, *a, **k):
        def f(v, *idx):
            calls.append(1)
            return fun(v, *idx)
        return orig(f, *a, **k)

    monkeypatch.setattr(ms, "bracketed_roots", counting)
    law = fr.ArctanFriction(0.3)
    x = np.linspace(-3.0, 3.0, 101)
    v = law.resolvent(x, 0.1)
    assert np.max(np.abs(v + 0.1 * law.value(v) - x)) <= 1e-14 * (1 + np.max(np.abs(x)))
    assert len(calls) <= 6
    # the steep regularised law still converges (bisection where Newton ping-pongs)
    calls.clear()
    law = fr.RegularisedCoulomb(0.5, 1e-6)
    v = law.resolvent(x, 0.1)
    assert np.max(np.abs(v + 0.1 * law.value(v) - x)) <= 1e-13 * (1 + np.max(np.abs(x)))


@settings(deadline=None, max_examples=40)
@given(seed=st.integers(0, 2**31), n=st.integers(1, 300), arr=st.booleans())
def test_stribeck_compiled_resolvent_is_the_numpy_path(seed, n, arr):
    """The compiled vectorised Stribeck resolvent (drill.model.friction_kernels) runs the iterates of
    the numpy bracketed_roots path it replaced (same start, safeguard, stopping rules): equal to
    rounding (a few ulps: numba's exp against numpy's), with number or array parameters and an
    array λ, non-monotone entries included (λγ < 1); and it solves v + λF(v) ∋ x to its tolerance."""
    rng = np.random.default_rng(seed)
    m = rng.uniform(0.05, 2.0, n) if arr else float(rng.uniform(0.05, 2.0))
    vs = rng.uniform(0.05, 1.0, n) if arr else float(rng.uniform(0.05, 1.0))
    law = Stribeck(m, 0.6 * np.asarray(m) if arr else 0.6 * m, vs, 0.01)
    g = np.broadcast_to(law.defects(), (n,))
    lam = rng.uniform(0.01, 0.95, n) / np.maximum(g, 1e-3)        # λ_i γ_i < 1
    x = rng.standard_normal(n) * rng.choice([0.1, 1.0, 10.0])
    y, ref = law._resolvent(x, lam), law._resolvent_numpy(x, lam)
    assert np.all(np.abs(y - ref) <= 8 * np.finfo(float).eps * (1.0 + np.abs(x)))
    lo, hi = law.bounds(y)
    r = (x - y) / lam                                             # the selection: x − y ∈ λF(y)
    tol = 2e-14 * (1.0 + np.abs(x)) / lam
    assert np.all(r >= lo - tol) and np.all(r <= hi + tol)
    with pytest.raises(ValueError, match="not finite"):
        law._resolvent(np.full(n, np.nan), lam)


def test_linear_drop_pieces_kept_per_step_are_the_recomputed_ones():
    """LinearDrop.pieces_at keeps its last scalar step's pieces: the same arrays for the same λ,
    recomputed (equal to a fresh law's) for another λ and for an array λ."""
    import numpy as np
    from drill.model.friction import LinearDrop

    law = LinearDrop(np.array([0.6, 0.9, 1.2]), np.array([0.3, 0.5, 1.2]), 0.5, 0.01)
    a = law.pieces_at(0.2)
    assert law.pieces_at(0.2) is a
    b = law.pieces_at(0.3)
    fresh = LinearDrop(np.array([0.6, 0.9, 1.2]), np.array([0.3, 0.5, 1.2]), 0.5, 0.01).pieces_at(0.3)
    for x, y in zip(b, fresh):
        assert np.array_equal(x, y)
    lam = np.array([0.1, 0.2, 0.3])
    c = law.pieces_at(lam)
    assert np.array_equal(c[0], lam * law.mu_s) and law.pieces_at(0.3) is b
    x = np.linspace(-2, 2, 3)
    assert np.array_equal(law.resolvent(x, 0.3), LinearDrop(law.mu_s, law.mu_k, 0.5, 0.01).resolvent(x, 0.3))
