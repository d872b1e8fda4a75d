"""The funnel controller (FC): funnel functions, bumps, the implicit update (barrier resolvent),
the measured-mode equation, defaults and the checks of Assumption 4.1 / Theorem 4.1."""
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import drill
from drill.model.friction import ArctanFriction, PaperBitFriction
from drill.control.funnel import (Funnel, FunnelController, FunnelViolation, bump_paper, bump_unit,
                          solve_error_equation)
from drill.model.drill_string import DrillString, Section
from monotone import Coulomb, FunnelBarrier
from monotone.errors import SolverFailure


def uniform(G=1.0, rho=1.0, ell=1.0, J=1.0, Gamma=1.0, law=None, **kw):
    return DrillString(ell, rho, G, J, Gamma, law if law is not None else Coulomb(0.5), **kw)


# -- funnel functions ---------------------------------------------------------------------------
def test_exponential_funnel_bounds_are_exact():
    psi = Funnel(a=8.0, b=1.0, d=0.1)
    lo, hi, lip = psi.bounds(omega=1.0, T=10.0)
    t = np.linspace(-1.0, 60.0, 200001)
    vals = psi(t)
    assert lo == 0.1 and vals.min() >= lo
    assert hi == pytest.approx(vals.max(), rel=1e-12) and hi == pytest.approx(8 * math.e + 0.1)
    slopes = np.abs(np.diff(vals) / np.diff(t))
    assert slopes.max() <= lip * (1 + 1e-9) and slopes.max() >= 0.999 * lip
    assert psi.derivative(0.3) == pytest.approx((psi(0.3 + 1e-7) - psi(0.3 - 1e-7)) / 2e-7, rel=1e-6)


@pytest.mark.parametrize("kw, word", [(dict(a=-1, b=1, d=0.1), "a must be >= 0"),
                                      (dict(a=1, b=-1, d=0.1), "b must be >= 0"),
                                      (dict(a=1, b=1, d=0.0), "d must be > 0"),
                                      (dict(a=1, b=1, d=float("nan")), "finite")])
def test_exponential_funnel_rejects_bad_parameters(kw, word):
    with pytest.raises(ValueError, match=word):
        Funnel(**kw)


def test_callable_funnel_validation():
    ok = Funnel.from_callable(lambda t: 2.0 + np.sin(t), df=lambda t: np.cos(t))
    lo, hi, lip = ok.bounds(1.0, 10.0)
    assert lo == pytest.approx(1.0, abs=1e-4) and hi == pytest.approx(3.0, abs=1e-4)
    assert lip == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(ValueError, match="bounded away from zero"):
        Funnel.from_callable(lambda t: (t - 3.0) ** 2).bounds(1.0, 10.0)
    with pytest.raises(ValueError, match="Lipschitz"):
        Funnel.from_callable(lambda t: 1.0 + np.sqrt(np.abs(t - 2.0))).bounds(1.0, 10.0)
    with pytest.raises(ValueError, match="finite"):
        Funnel.from_callable(lambda t: 1.0 / (t - 2.0) ** 0 * np.where(t > 5, np.inf, 1.0)).bounds(1.0, 10.0)
    with pytest.raises(ValueError, match="callable"):
        Funnel.from_callable(3.0)
    # a user funnel that is not bounded away from zero rejects the controller at bind time
    ctrl = FunnelController(Funnel.from_callable(lambda t: np.abs(np.cos(t)) + 0.0), yref=0.0, k=1.0)
    with pytest.raises(ValueError, match="bounded away from zero"):
        ctrl.bind(uniform(), T=5.0)


# -- bumps --------------------------------------------------------------------------------------
def test_bumps():
    Ts = 0.5
    t = np.linspace(-0.2, 1.0, 12001)
    pu, pp = bump_unit(t, Ts), bump_paper(t, Ts)
    assert bump_unit(0.0, Ts) == 1.0 and bump_paper(0.0, Ts) == 0.0
    assert np.all(pu[t >= Ts] == 0) and np.all(pp[t >= Ts] == 0) and np.all(pu[t < 0] == 0)
    assert pp.max() == pytest.approx(math.exp(-4.0), rel=1e-6)      # max at t = T_s/2
    assert np.all(np.diff(pu[(t >= 0) & (t < Ts)]) <= 0)            # unit bump decreases from 1 to 0
    # smooth at the end of the support: p and p' vanish as τ -> 1
    eps = 1e-3
    assert bump_unit(Ts * (1 - eps), Ts) < 1e-100


# -- the barrier resolvent and the scalar equation -----------------------------------------------
finite = st.floats(-1e4, 1e4, allow_nan=False)


@settings(deadline=None, max_examples=150)
@given(psi=st.floats(1e-3, 1e2), mu=st.floats(1e-8, 1e3), R=finite)
def test_error_equation_oracle_form_solves_in_open_interval(psi, mu, R):
    e, _ = solve_error_equation(psi, mu, R)
    assert -1.0 < e < 1.0
    # residual of the cubic form g(e) = (1 − e²)(ψe + μb(e) − R) relative to its scale
    g = ((-psi * e + R) * e + (psi + mu)) * e - R
    assert abs(g) <= 1e-12 * (abs(R) + psi + mu)
    # agrees with the resolvent of the maximal monotone FunnelBarrier (monotone core)
    ref = FunnelBarrier(1.0).resolvent(R / psi, mu / psi)
    assert e == pytest.approx(ref, abs=1e-12)


@settings(deadline=None, max_examples=100)
@given(x=finite, y=finite, lam=st.floats(1e-6, 1e3), k=st.floats(1e-3, 1e2))
def test_implicit_update_map_is_firmly_nonexpansive(x, y, lam, k):
    """e = J_{λB}(x): (Jx − Jy)(x − y) ≥ (Jx − Jy)² (B maximal monotone)."""
    jx, _ = solve_error_equation(1.0, lam * k, x)
    jy, _ = solve_error_equation(1.0, lam * k, y)
    assert (jx - jy) * (x - y) >= (jx - jy) ** 2 - 1e-12 * (1 + abs(x) + abs(y))


@settings(deadline=None, max_examples=100)
@given(psi=st.floats(1e-2, 10.0), excess=st.floats(1e-3, 1e2), R=finite, guess=st.floats(-0.99, 0.99))
def test_error_equation_measured_form_unique_above_threshold(psi, excess, R, guess):
    """F_t(e) = ψe − |μ|e/(1−e²) with |μ| > ψ is strictly decreasing: one root, found from any guess."""
    mu = -(psi + excess)
    e, _ = solve_error_equation(psi, mu, R, e_guess=guess)
    assert -1.0 < e < 1.0
    g = ((-psi * e + R) * e + (psi + mu)) * e - R
    assert abs(g) <= 1e-11 * (abs(R) + psi + abs(mu))
    e0, _ = solve_error_equation(psi, mu, R, e_guess=0.0)
    assert e == pytest.approx(e0, abs=1e-9)


def test_error_equation_measured_form_follows_nearest_root():
    # below the threshold there are three roots; the one nearest the previous value is kept
    psi, mu, R = 8.1, -3.794, -0.45
    e, _ = solve_error_equation(psi, mu, R, e_guess=-0.1074)
    assert e == pytest.approx(-0.10555, abs=1e-4)
    assert abs(psi * e + mu * e / (1 - e * e) - R) < 1e-12


def test_implicit_update_stays_inside_for_any_step_size():
    """|e_k| < 1 for every h, however large the data; v_k and I_k follow (FC) exactly."""
    m = uniform()
    b = FunnelController(Funnel(8, 1, 0.01), yref=5.0, k=1.0).bind(m, T=10)
    b.start(0.0)
    for h in (1e-4, 1e-2, 1.0, 1e3):
        for Y in (-1e6, 1e6):                      # extreme data: still strictly inside
            e, v, I = b.implicit_update(20.0, h, Y, I_prev=0.3, v_2w=-2.0)
            assert abs(e) < 1.0 and np.isfinite(v)
        for Y in (-5.0, 0.0, 3.0, 50.0):
            e, v, I = b.implicit_update(20.0, h, Y, I_prev=0.3, v_2w=-2.0)
            assert abs(e) < 1.0
            assert v == pytest.approx(b.k * e / (1 - e * e) + b.p_hat(20.0))
            assert I == pytest.approx((0.3 - h * b.beta * (v + 2.0)) / (1 + h * b.alpha))
            # e solves the implicit relation ψ e = Y + I_k
            psi = b.ctrl.psi(20.0 - b.omega)
            assert psi * e == pytest.approx(Y + I, rel=1e-8, abs=1e-8 * (1 + abs(Y)))


def test_explicit_update_reports_leaving_the_funnel():
    b = FunnelController(Funnel(8, 1, 0.1), yref=5.0, k=1.0, update="explicit").bind(uniform(), T=10)
    b.start(0.0)
    with pytest.raises(FunnelViolation, match="t = 3"):
        b.explicit_update(3.0, 0.01, Y=5.0, I_prev=0.0, v_prev=0.0, v_2w_prev=0.0)


# -- defaults: α, β, κ, v̂ -----------------------------------------------------------------------
def test_default_gains_dimensional_and_paper():
    m = uniform(G=4.0, rho=1.0, ell=2.0, J=2.0, Gamma=3.0)
    c = 2.0
    bd = FunnelController(Funnel(8, 1, 0.1), 5.0, 1.0).bind(m, T=10)
    assert bd.kappa == pytest.approx(4.0 / c) and bd.q == pytest.approx(c / 4.0)
    assert bd.alpha == pytest.approx(4 * 3 / (c * 2)) and bd.beta == pytest.approx(3 / 2)
    bp = FunnelController(Funnel(8, 1, 0.1), 5.0, 1.0, gains="paper").bind(m, T=10)
    assert bp.kappa == pytest.approx(1 / c) and bp.q == pytest.approx(c)
    assert bp.alpha == pytest.approx(4 * 3 / (c * 2)) and bp.beta == pytest.approx(4 * 3 / 2)
    # G = 1: the two forms coincide
    m1 = uniform(G=1.0, rho=4.0)
    b1, b2 = (FunnelController(Funnel(8, 1, 0.1), 5.0, 1.0, gains=g).bind(m1, T=10) for g in ("dimensional", "paper"))
    assert (b1.kappa, b1.alpha, b1.beta, b1.q) == pytest.approx((b2.kappa, b2.alpha, b2.beta, b2.q))


def test_v_hat_default_from_initial_data():
    m0 = uniform(G=4.0)
    assert FunnelController(Funnel(8, 1, 0.1), 0.0, 1.0).bind(m0, T=5).v_hat == 0.0
    m = uniform(G=4.0, rho=1.0, initial_strain=0.25, initial_velocity=0.5, initial_bit_velocity=0.5)
    b = FunnelController(Funnel(8, 1, 0.1), 0.0, 1.0).bind(m, T=5)
    assert b.v_hat == pytest.approx(4.0 * 0.25 - (4.0 / 2.0) * 0.5)      # Gφ_ξ(0,0) − κ v0(0)
    assert FunnelController(Funnel(8, 1, 0.1), 0.0, 1.0, v_hat=1.0).bind(m, T=5).v_hat == 1.0


def test_acceptance_constructor_and_exports():
    ctrl = drill.FunnelController(psi=drill.Funnel(a=8.0, b=1.0, d=0.1), yref=5.0, k=1.0, alpha=1.0, beta=1.0,
                                  v_hat=1.0, mode="oracle")
    assert ctrl.mode == "oracle" and ctrl.yref(3.0) == 5.0
    assert issubclass(drill.FunnelViolation, SolverFailure)
    c2 = FunnelController(Funnel(1, 1, 1), yref=lambda t: np.sin(t), k=2.0)
    assert c2.yref(np.array([0.0, np.pi / 2])) == pytest.approx([0.0, 1.0])


# -- bad input and Theorem 4.1 checks ------------------------------------------------------------
@pytest.mark.parametrize("kw, word", [(dict(k=0.0), "k must be > 0"), (dict(k=-1.0), "k must be > 0"),
                                      (dict(k=1.0, alpha=0.0), "alpha must be > 0"),
                                      (dict(k=1.0, beta=-1.0), "beta must be > 0"),
                                      (dict(k=1.0, mode="spy"), "mode"), (dict(k=1.0, gains="si"), "gains"),
                                      (dict(k=1.0, bump="square"), "bump"), (dict(k=1.0, update="rk4"), "update"),
                                      (dict(k=50.0, update="explicit", mode="measured"), "mode='oracle' only"),
                                      (dict(k=float("inf")), "k must be finite"),
                                      (dict(k=1.0, shaping_time=0.0), "shaping_time")])
def test_bad_controller_parameters(kw, word):
    with pytest.raises(ValueError, match=word):
        FunnelController(Funnel(8, 1, 0.1), 5.0, **kw)
    with pytest.raises(ValueError, match="psi must be a drill.Funnel"):
        FunnelController(lambda t: 1.0, 5.0, 1.0)


def test_measured_threshold_names_k_and_value():
    m = uniform()
    ctrl = FunnelController(Funnel(8, 1, 0.1), 5.0, k=1.0, mode="measured")
    thr = 2 * (8 * math.e + 0.1)                       # ψ lives on [−ω, ∞): sup = ψ(−1)
    with pytest.raises(ValueError, match=r"k > 2‖ψ‖∞/q = 43\.69.*got k = 1"):
        ctrl.bind(m, T=10)
    b = FunnelController(Funnel(8, 1, 0.1), 5.0, k=thr * 1.01, mode="measured").bind(m, T=10)
    assert b.threshold == pytest.approx(thr)
    # dimensional form: threshold 2 (G/c) ‖ψ‖∞
    mG = uniform(G=4.0)
    with pytest.raises(ValueError, match="k > "):
        FunnelController(Funnel(8, 1, 0.1), 5.0, k=2 * 2.0 * (8 * math.exp(0.5) + 0.1) * 0.99,
                         mode="measured").bind(mG, T=10)
    FunnelController(Funnel(8, 1, 0.1), 5.0, k=2 * 2.0 * (8 * math.exp(0.5) + 0.1) * 1.01, mode="measured").bind(mG, T=10)


def test_measured_error_bound_formula():
    m = uniform(law=Coulomb(0.5), distributed_friction=ArctanFriction(0.3))
    k = 100.0
    b = FunnelController(Funnel(8, 1, 0.1), 5.0, k=k, mode="measured").bind(m, T=10)
    Fd_max = 0.3 * math.pi / 2
    assert b.mc.Fd_max == pytest.approx(Fd_max, rel=1e-6)
    assert b.error_bound == pytest.approx(2 * 1.0 * Fd_max / (k / 2 - (8 * math.e + 0.1)), rel=1e-6)


def test_non_uniform_string_rejected():
    m = DrillString.from_sections([Section(0.5, 1.0, 1.0), Section(0.5, 3.0, 2.0)], 1.0, 1.0, Coulomb(0.5))
    with pytest.raises(ValueError, match="Assumption 4.1"):
        FunnelController(Funnel(8, 1, 0.1), 5.0, 1.0).bind(m, T=10)


def test_non_uniform_string_outside_theorem_4_1():
    """allow_nonuniform runs a sectioned string in oracle mode with a warning naming Theorem 4.1:
    ω is the travel time Σ ℓ_i/c_i, κ the top impedance, α the bit-end one; measured mode and the
    paper's G = 1 forms are refused.  The implicit update keeps |e| < 1 and w inside ±ψ."""
    secs = [Section(0.5, 1.0, 1.0), Section(0.5, 3.0, 2.0)]
    m = DrillString.from_sections(secs, 1.0, 1.0, Coulomb(0.5))
    ctrl = FunnelController(Funnel(8, 1, 0.1), 5.0, 1.0, allow_nonuniform=True)
    with pytest.warns(UserWarning, match="Theorem 4.1.*not uniform"):
        b = ctrl.bind(m, T=10)
    assert b.omega == pytest.approx(0.5 / 1.0 + 0.5 / math.sqrt(2.0 / 3.0), rel=1e-12)
    assert b.kappa == pytest.approx(1.0) and b.beta == pytest.approx(1.0)
    assert b.alpha == pytest.approx(math.sqrt(2.0 * 3.0) * 1.0 / 1.0, rel=1e-12)   # G/c = sqrt(G rho) at ℓ
    for kw in ({"mode": "measured"}, {"gains": "paper"}):
        with pytest.raises(ValueError, match="non-uniform"):
            FunnelController(Funnel(8, 1, 0.1), 5.0, 60.0, allow_nonuniform=True, **kw).bind(m, T=10)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = drill.simulate(m, controller=ctrl, T=6.0, dt=b.omega / 50, cells=40)
    assert np.max(np.abs(r.e)) < 1.0 and np.all(np.abs(r.w) < r.psi)


def test_allow_nonuniform_changes_nothing_on_a_uniform_string():
    m = uniform()
    base = FunnelController(Funnel(8, 1, 0.1), 5.0, 1.0)
    ext = FunnelController(Funnel(8, 1, 0.1), 5.0, 1.0, allow_nonuniform=True)
    r1 = drill.simulate(m, controller=base, T=4.0, dt=0.02, cells=20)
    r2 = drill.simulate(m, controller=ext, T=4.0, dt=0.02, cells=20)
    assert np.array_equal(r1.y, r2.y) and np.array_equal(r1.e, r2.e)


def test_theorem_warnings():
    m = uniform(law=PaperBitFriction(1.0, 1e-3, 0.1, 0.1))
    with pytest.warns(UserWarning, match="Theorem 4.1.*not monotone"):
        FunnelController(Funnel(8, 1, 0.1), 5.0, 1.0).bind(m, T=10)
    with pytest.warns(UserWarning, match="Theorem 4.1.*alpha=1.2"):
        FunnelController(Funnel(8, 1, 0.1), 5.0, 1.0, alpha=1.2, beta=1.2).bind(uniform(), T=10)
    with pytest.warns(UserWarning, match="not bounded"):
        FunnelController(Funnel(8, 1, 0.1), 5.0, 1.0).bind(uniform(law=Coulomb(0.5, 0.1)), T=10)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        FunnelController(Funnel(8, 1, 0.1), 5.0, 1.0).bind(uniform(), T=10)   # all hypotheses hold


def test_initial_history_outside_the_funnel():
    b = FunnelController(Funnel(1, 1, 0.1), 5.0, 1.0).bind(uniform(), T=10)
    with pytest.raises(FunnelViolation, match="Assumption 4.1 \\(iv\\)"):
        b.check_history(lambda s: 0.0)
    with pytest.raises(FunnelViolation, match="e\\(0\\)"):
        b.start(0.0)
