"""The closed loop (4.3): funnel inequality of Theorem 4.1 (iii), PDE against exact
characteristics, measured against oracle mode, stick-slip start-up, dimensional gains."""
import math

import numpy as np
import pytest

import drill
from drill import presets
from drill.control.closed_loop import funnel_check, simulate_closed_loop
from drill.model.friction import ArctanFriction, PaperBitFriction
from drill.control.funnel import Funnel, FunnelController, FunnelViolation, solve_error_equation
from drill.model.drill_string import DrillString, Section
from monotone import Coulomb

pytestmark = pytest.mark.filterwarnings("ignore:Theorem 4.1")


def paper_model(length=1.0, damping=True):
    return DrillString(length, 1.0, 1.0, 1.0, 1.0, PaperBitFriction(1.0, 1e-3, 0.1, 0.1),
                       distributed_friction=ArctanFriction(0.3) if damping else None)


def assert_funnel(r, psi, omega):
    chk = funnel_check(r, psi, omega)
    assert chk.held, chk
    # the recorded w is the true y(t−ω) − y_ref(t−ω) + I(t), e is its normalisation
    np.testing.assert_allclose(r.w, r.psi * r.e, rtol=1e-9, atol=1e-9)
    return chk


# -- the paper's two cases (oracle mode, as the paper) -------------------------------------------
def test_paper_l1_oracle_acceptance():
    m, ctrl, cfg = presets.paper(length=1.0)
    r = drill.simulate(m, controller=ctrl, **cfg)
    chk = assert_funnel(r, ctrl.psi, m.delay)
    assert chk.max_abs_e < 0.95            # measured 0.925: well inside, not grazing the edge
    assert chk.ratio_independent < 0.95
    assert abs(r.y[-1] - 5.0) < 0.15       # y(10) = 4.894 (ψ(T) = 0.1 and I(T) ≈ 0.04)
    assert chk.max_abs_v < 10.0            # measured 6.44
    assert r.params["exact_delay"] and r.params["cells"] == 50


def test_paper_l10_oracle_preset():
    m, ctrl, cfg = presets.paper(length=10.0)            # Δt = ω/100, Δξ = 0.02 (500 cells)
    with pytest.warns(UserWarning, match="Theorem 4.1.*alpha=1.2"):
        r = drill.simulate(m, controller=ctrl, **cfg)
    chk = assert_funnel(r, ctrl.psi, m.delay)
    assert chk.max_abs_e < 0.97 and abs(r.y[-1] - 5.0) < 0.2 and chk.max_abs_v < 15.0   # 0.955, 4.825, 10.7


@pytest.mark.slow
@pytest.mark.parametrize("length", [1.0, 10.0])
def test_paper_cases_fine_resolution(length):
    """Δt = ω/1000, Δξ = 0.01: the funnel holds; y(T) moves by 0.0005 (ℓ = 1) and 0.047 (ℓ = 10:
    y(100) is mid-way through the slow staircase approach and sensitive to Δt: 4.825, 4.842,
    4.859, 4.872 for Δt = ω/100, ω/200, ω/400, ω/1000) from the preset's."""
    m, ctrl, cfg = presets.paper(length=length)
    r = simulate_closed_loop(m, ctrl, T=cfg["T"], dt=m.delay / 1000, cells=2 * cfg["cells"])
    r0 = simulate_closed_loop(m, ctrl, **cfg)
    assert_funnel(r, ctrl.psi, m.delay)
    assert abs(r.y[-1] - r0.y[-1]) < (0.01 if length == 1.0 else 0.08)


@pytest.mark.parametrize("length", [1.0, 10.0])
@pytest.mark.parametrize("solver", ["pde", "characteristics"])
def test_funnel_holds_for_coarse_steps_and_narrow_funnel(length, solver):
    """Δt = ω/10 and ψ narrowing to 0.01: the implicit update keeps |e_k| < 1 and v bounded, and
    the independently evaluated w(t) = y(t) − y_ref + I(t+ω) stays inside ψ(t)."""
    m = paper_model(length, damping=(solver == "pde"))
    psi = Funnel(8.0, 1.0, 0.01)
    ab = 1.0 if length == 1.0 else 1.2
    ctrl = FunnelController(psi, 5.0, 1.0, alpha=ab, beta=ab, v_hat=1.0, gains="paper", bump="paper")
    T = 10.0 * length
    r = simulate_closed_loop(m, ctrl, T=T, dt=m.delay / 10, cells=20 if length == 1.0 else 50, solver=solver)
    chk = assert_funnel(r, psi, m.delay)
    assert chk.max_abs_e < 1.0 - 1e-6 and chk.max_abs_v < 1e3
    assert abs(r.y[-1] - 5.0) < 0.1


def test_non_dividing_step_uses_interpolated_delays():
    m, ctrl, _ = presets.paper(length=1.0)
    r1 = simulate_closed_loop(m, ctrl, T=10.0, dt=0.01, cells=50)
    r2 = simulate_closed_loop(m, ctrl, T=10.0, dt=1.0 / 97.3, cells=50)
    assert r1.params["delay_handling"] == "index shift"
    assert r2.params["delay_handling"] == "linear interpolation"
    assert_funnel(r2, ctrl.psi, m.delay)
    assert abs(r2.y[-1] - r1.y[-1]) < 0.01


# -- PDE against characteristics ------------------------------------------------------------------
def test_pde_closed_loop_converges_to_characteristics_closed_loop():
    """F_d = 0, constant ρ, G: the PDE loop (implicit Euler, staggered grid) approaches the exact
    characteristics loop at first order as Δt = Δξ/c refine (measured ratios 1.77, 1.85)."""
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1))
    ctrl = FunnelController(Funnel(8.0, 1.0, 0.1), 5.0, 1.0)
    T = 6.0
    ref = simulate_closed_loop(m, ctrl, T=T, dt=1 / 2000, solver="characteristics")
    tc = np.linspace(0.0, T, 61)
    yr = np.interp(tc, ref.t, ref.y)
    errs = []
    for n in (25, 50, 100):
        r = simulate_closed_loop(m, ctrl, T=T, dt=1.0 / n, cells=n)
        errs.append(np.max(np.abs(np.interp(tc, r.t, r.y) - yr)))
    assert errs[0] / errs[1] > 1.6 and errs[1] / errs[2] > 1.7, errs
    assert errs[2] < 0.04, errs


def test_pde_and_characteristic_grid_agree_with_damping():
    """F_d = 0.3 arctan (Table 1): the PDE loop and the characteristic-grid loop (exact transport,
    implicit damping splitting) approach each other at first order (measured 0.035, 0.020, 0.011)."""
    m, ctrl, _ = presets.paper(length=1.0)
    tc = np.linspace(0.0, 10.0, 101)
    d = []
    for n in (50, 100, 200):
        rp = simulate_closed_loop(m, ctrl, T=10.0, dt=1.0 / n, cells=n)
        rc = simulate_closed_loop(m, ctrl, T=10.0, dt=1.0 / n, solver="characteristics")
        assert rc.params["plant"] == "CharacteristicGridPlant"
        d.append(np.max(np.abs(np.interp(tc, rp.t, rp.y) - np.interp(tc, rc.t, rc.y))))
    assert d[0] / d[1] > 1.5 and d[1] / d[2] > 1.5 and d[2] < 0.02, d


# -- measured against oracle --------------------------------------------------------------------
@pytest.mark.parametrize("length, k", [(1.0, 50.0), (10.0, 4.0e5)])
def test_measured_equals_oracle_without_damping(length, k):
    """F_d = 0: the reconstruction y(t−ω) = ½(z + (c/G)u + z(t−2ω) − (c/G)u(t−2ω)) is exact, so the
    measured controller (k above 2‖ψ‖∞/c: 43.7 for ℓ = 1, 3.5e5 for ℓ = 10) reproduces the oracle."""
    m = paper_model(length, damping=False)
    _, co, _ = presets.paper(length=length, k=k)
    _, cm, _ = presets.paper(length=length, mode="measured", k=k)
    T = 10.0 * length
    ro = simulate_closed_loop(m, co, T=T, dt=m.delay / 100, solver="characteristics")
    rm = simulate_closed_loop(m, cm, T=T, dt=m.delay / 100, solver="characteristics")
    assert_funnel(rm, cm.psi, m.delay)
    defect = rm.diagnostics["reconstruction_defect"]
    assert np.nanmax(np.abs(defect)) < 1e-10 * (1 + np.max(np.abs(ro.y)))
    np.testing.assert_allclose(rm.e, ro.e, atol=1e-9)
    np.testing.assert_allclose(rm.y, ro.y, atol=1e-9)


def test_measured_with_damping_within_stated_bound():
    """F_d = 0.3 arctan: the reconstruction of y(t−ω) from z, u carries the damping defect
    Δ = y(t−ω) − ŷ with |Δ| ≤ ωF_dmax/ρ (invariants; the paper states 2ωF_dmax), and the computed
    e solves the §4 equation F_t(e) = R(t) while the error ẽ with the true y, F_t(ẽ) = R + Δ, lies
    within |Δ|/min|F_t'| ≤ 2ωF_dmax/(ρ(qk/2 − ‖ψ‖∞)) (discrete: q/2 − hβ/(1+hα) for q/2)."""
    m, _, _ = presets.paper(length=1.0)
    psi = Funnel(8.0, 1.0, 1.0)                       # d = 1 > ωF_dmax: the true w can stay inside
    k = 60.0                                          # threshold 2(8e + 1) = 45.5
    kw = dict(alpha=1.0, beta=1.0, v_hat=0.0)
    co = FunnelController(psi, 5.0, k, **kw)
    cm = FunnelController(psi, 5.0, k, mode="measured", **kw)
    ro = simulate_closed_loop(m, co, T=10.0, dt=0.01, solver="characteristics")
    rm = simulate_closed_loop(m, cm, T=10.0, dt=0.01, solver="characteristics")
    assert funnel_check(rm, psi, m.delay).held
    Fd_max, omega = 0.3 * math.pi / 2, m.delay
    D = rm.diagnostics["reconstruction_defect"]
    ok = np.isfinite(D)
    assert np.max(np.abs(D[ok])) <= omega * Fd_max          # measured 0.32 <= 0.47
    assert np.max(np.abs(D[ok])) > 0.05                     # the damping is visible: not a vacuous check
    R, mu = rm.diagnostics["R_paper"], rm.diagnostics["mu_paper"]
    bnd = cm.bind(m, T=10.0, warn=False)
    slope_min = -mu - bnd.psi_sup                            # min |F_t'| over (−1, 1)
    assert slope_min > 0
    worst = 0.0
    for j in np.flatnonzero(np.isfinite(R)):
        psi_j = rm.psi[j]
        Ft = lambda x: psi_j * x + mu * x / (1 - x * x)
        assert abs(Ft(rm.e[j]) - R[j]) < 1e-8 * (1 + abs(R[j]))       # e solves F_t(e) = R(t)
        et, _ = solve_error_equation(psi_j, mu, R[j] + D[j], e_guess=rm.e[j])
        assert abs(rm.e[j] - et) <= abs(D[j]) / slope_min * (1 + 1e-9) + 1e-12
        worst = max(worst, abs(rm.e[j] - et))
    assert worst <= 2 * omega * Fd_max / slope_min and worst <= bnd.error_bound * 1.05
    # the oracle and measured trajectories differ, by about the size of the damping defect
    assert 0.005 < np.max(np.abs(rm.e - ro.e)) < 0.1                 # measured 0.026


# -- stick-slip start-up --------------------------------------------------------------------------
@pytest.mark.parametrize("solver", ["characteristics", "pde"])
def test_stick_slip_start_up(solver):
    """Set-valued Coulomb bit (level 2): the bit stays exactly at rest until the torque reaching it
    exceeds the breakaway level -- strictly after the wave arrival at t = ω -- then the controller
    breaks it free and tracks y_ref = 5."""
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(2.0))
    ctrl = FunnelController(Funnel(8.0, 1.0, 0.1), 5.0, 1.0)
    r = simulate_closed_loop(m, ctrl, T=10.0, dt=0.005, cells=100, solver=solver)
    assert_funnel(r, ctrl.psi, m.delay)
    first = r.sticking_intervals[0]
    assert first[0] == 0.0 and first[1] > m.delay + 0.05         # stuck beyond the wave arrival
    stuck = r.t <= first[1]
    assert np.all(r.y[stuck] == 0.0)                             # exactly zero, no creep
    assert r.y[-1] > 4.8 and abs(r.y[-1] - 5.0) < 0.15
    # breakaway happens once the torque from the string exceeds the Coulomb level:
    # the bit equation gives Γ G φ_ξ(ℓ) = −(ΓG/c)(y − w_in) ∈ −F_e(0) = [−2, 2] while stuck
    assert len(r.sticking_intervals) >= 1


# -- physical units -------------------------------------------------------------------------------
def test_field_scale_dimensional_gains_keep_funnel_and_track():
    m, ctrl, cfg = presets.field_scale(gains="dimensional")
    assert m.delay == pytest.approx(2000 / math.sqrt(79e9 / 7850), rel=1e-12)
    r = simulate_closed_loop(m, ctrl, T=cfg["T"], dt=cfg["dt"], solver="characteristics")
    chk = assert_funnel(r, ctrl.psi, m.delay)
    assert chk.max_abs_e < 0.9                  # measured 0.844
    assert abs(r.y[-1] - 5.0) < 0.2             # measured 4.83 (ψ(∞) = 0.2)
    rp = simulate_closed_loop(m, ctrl, T=cfg["T"], dt=cfg["dt"], cells=cfg["cells"])
    assert_funnel(rp, ctrl.psi, m.delay)
    assert abs(rp.y[-1] - r.y[-1]) < 0.05


def test_field_scale_paper_gains_do_not_track():
    """The G = 1 formulas on the SI string (κ = 1/c ≈ 3e−4 instead of √(Gρ) ≈ 2.5e7,
    β = GΓ/J ≈ 2.5e3 instead of Γ/J ≈ 3e−8): w stays in the funnel only because I absorbs the
    whole error (I → y_ref); the bit never moves."""
    m, ctrl, cfg = presets.field_scale(gains="paper")
    r = simulate_closed_loop(m, ctrl, T=cfg["T"], dt=cfg["dt"], solver="characteristics")
    assert funnel_check(r, ctrl.psi, m.delay).held
    assert np.max(np.abs(r.y)) < 0.1            # measured: exactly 0 (Coulomb bit never breaks free)
    assert abs(r.I[-1] - 5.0) < 0.01


def test_design_hint_paper_versus_dimensional_forms():
    """G = 4, ρ = 1, ℓ = 2, J = Γ = 1, Coulomb 0.5 + viscous 0.1, k = 1, T = 12 (characteristics):
    both forms keep w in the funnel; the paper's forms settle near 6.06–6.08 (I does not cancel
    the delayed input), the dimensional forms near 4.904 (within ψ(∞) = 0.1 of y_ref = 5)."""
    m = DrillString(2.0, 1.0, 4.0, 1.0, 1.0, Coulomb(0.5, 0.1))
    out = {}
    for gains in ("paper", "dimensional"):
        ctrl = FunnelController(Funnel(8.0, 1.0, 0.1), 5.0, 1.0, v_hat=1.0, bump="paper", gains=gains)
        r = simulate_closed_loop(m, ctrl, T=12.0, dt=m.delay / 500, solver="characteristics")
        assert_funnel(r, ctrl.psi, m.delay)
        out[gains] = r.y[-1]
    assert 5.95 < out["paper"] < 6.2, out               # measured 6.081
    assert 4.88 < out["dimensional"] < 4.93, out        # measured 4.904


# -- the explicit update (comparison) ------------------------------------------------------------
def test_explicit_update_leaves_funnel_for_coarse_steps():
    """DESIGN: ℓ = 1, F_d = 0, explicit update: Δt = ω/200 leaves the funnel near t ≈ 8, while
    Δt = ω/1000 stays inside (max|e| ≈ 0.92, y(10) ≈ 4.90).  The implicit update never leaves."""
    m = paper_model(1.0, damping=False)
    kw = dict(alpha=1.0, beta=1.0, v_hat=1.0, gains="paper", bump="paper")
    ce = FunnelController(Funnel(8.0, 1.0, 0.1), 5.0, 1.0, update="explicit", **kw)
    with pytest.raises(FunnelViolation, match=r"t = (7\.[5-9]|8\.[0-4])"):
        simulate_closed_loop(m, ce, T=10.0, dt=1 / 200, solver="characteristics")
    r = simulate_closed_loop(m, ce, T=10.0, dt=1 / 1000, solver="characteristics")
    assert 0.90 < np.max(np.abs(r.e)) < 0.94 and abs(r.y[-1] - 4.90) < 0.01
    ci = FunnelController(Funnel(8.0, 1.0, 0.1), 5.0, 1.0, **kw)
    ri = simulate_closed_loop(m, ci, T=10.0, dt=1 / 200, solver="characteristics")
    assert funnel_check(ri, ci.psi, m.delay).held and abs(ri.y[-1] - 4.90) < 0.01


# -- bad input ------------------------------------------------------------------------------------
def test_closed_loop_bad_input():
    m = paper_model(1.0)
    ctrl = FunnelController(Funnel(8.0, 1.0, 0.1), 5.0, 1.0)
    with pytest.raises(ValueError, match="dt must be <= ω"):
        simulate_closed_loop(m, ctrl, T=10.0, dt=1.5, cells=20)
    with pytest.raises(ValueError, match="needs dt dividing ω"):
        simulate_closed_loop(m, ctrl, T=0.95, dt=0.095, solver="characteristics")
    with pytest.raises(ValueError, match="measured mode needs solver='characteristics'"):
        simulate_closed_loop(m, FunnelController(Funnel(8.0, 1.0, 0.1), 5.0, 50.0, mode="measured"),
                             T=1.0, dt=0.1, cells=10)
    with pytest.raises(ValueError, match="controller must be"):
        simulate_closed_loop(m, object(), T=1.0, dt=0.1)
    with pytest.raises(ValueError, match="solver"):
        simulate_closed_loop(m, ctrl, T=1.0, dt=0.1, solver="rk4")
    with pytest.raises(ValueError, match="T must be"):
        simulate_closed_loop(m, ctrl, T=-1.0, dt=0.1)
    ms = DrillString.from_sections([Section(0.5, 1.0, 1.0), Section(0.5, 2.0, 1.0)], 1.0, 1.0, Coulomb(0.5))
    with pytest.raises(ValueError, match="Assumption 4.1 \\(ii\\)"):
        simulate_closed_loop(ms, ctrl, T=1.0, dt=0.1, cells=10)
    # infeasible: the history leaves the funnel (Assumption 4.1 (iv)) -> FunnelViolation
    narrow = FunnelController(Funnel(1.0, 1.0, 0.1), 5.0, 1.0)
    with pytest.raises(FunnelViolation, match="Assumption 4.1 \\(iv\\)"):
        simulate_closed_loop(m, narrow, T=1.0, dt=0.1, cells=10)
    with pytest.raises(ValueError, match="k > 2"):
        simulate_closed_loop(m, FunnelController(Funnel(8.0, 1.0, 0.1), 5.0, 1.0, mode="measured"),
                             T=1.0, dt=0.1, solver="characteristics")


@pytest.mark.parametrize("solver", ["characteristics", "pde"])
def test_time_varying_reference_and_history(solver):
    """y_ref(t) = 3 + sin t with the bit spinning at y_hist = 2.5 before t = 0 (Assumption 4.1 (iv)
    holds: |2.5 − 3 − sin t| < ψ(t) on [−ω, 0]); G = 4 string with dimensional gains."""
    m = DrillString(2.0, 1.0, 4.0, 1.0, 1.0, Coulomb(0.5), initial_velocity=2.5, initial_bit_velocity=2.5)
    psi = Funnel(2.0, 1.0, 0.05)
    ctrl = FunnelController(psi, lambda t: 3.0 + np.sin(t), 1.0, shaping_time=0.5)
    r = simulate_closed_loop(m, ctrl, T=15.0, dt=m.delay / 100, cells=100, solver=solver, y_hist=2.5)
    chk = funnel_check(r, psi, m.delay)
    assert chk.held and chk.max_abs_e < 0.99
    # the bit tracks the dynamically adjusted reference y_ref(t) − I(t+ω) (§1.1), not y_ref itself:
    # with a moving reference I stays of order one (it cancels the delayed input v(t−2ω))
    M = int(round(m.delay / r.params["dt"]))
    late = np.flatnonzero(r.t[:-M] > 8.0)
    adj = 3.0 + np.sin(r.t[late]) - r.I[late + M]
    assert np.max(np.abs(r.y[late] - adj)) < psi(r.t[late]).max()
    assert np.max(np.abs(r.I[late + M])) > 0.3


@pytest.mark.parametrize("scheme", ["euler", "theta"])
def test_pde_plant_lean_loop_equals_the_pure_stepper(monkeypatch, scheme):
    """The PDE plant runs drill.numerics.fastloop's lean loop; the pure Stepper.step gives the same closed
    loop (§5 preset, ℓ = 1: smooth F_d, non-monotone bit law, implicit top impedance κ)."""
    from drill.numerics.plant import PDEPlant as _PDEPlant

    m, c, cfg = presets.paper(1.0)
    kw = dict(T=3.0, dt=cfg["dt"], cells=cfg["cells"], scheme=scheme, warn=False)
    lean = simulate_closed_loop(m, c, **kw)
    assert lean.params["loop_cpu_s"] >= 0 and lean.params["setup_cpu_s"] >= 0

    def pure_step(self, k, vk):
        self.state = self.st.step(self.state, k * self.h, vk, impedance=self.kappa)
        return self.state.y, self.state.z, self.state.traction

    monkeypatch.setattr(_PDEPlant, "step", pure_step)
    pure = simulate_closed_loop(m, c, **kw)
    for name in ("y", "z", "u", "e", "v", "I"):
        np.testing.assert_allclose(getattr(lean, name), getattr(pure, name), rtol=0, atol=1e-12, err_msg=name)
    assert np.max(np.abs(lean.y)) > 0.5            # the bit has started to turn


def test_closed_loop_step_count_is_limited_naming_dt():
    m, c, cfg = presets.paper(1.0)
    with pytest.raises(ValueError, match=r"steps is too many \(limit 5e7\): dt must be >= T/5e7"):
        simulate_closed_loop(m, c, T=10.0, dt=1e-162, cells=10, warn=False)
