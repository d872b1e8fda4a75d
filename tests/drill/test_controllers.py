"""The controller protocol and the industrial stick-slip controllers (drill.control.controllers):
the top's reflection coefficient from the closed loop's own response to an incoming wave, the
textbook physics (a stiff PI sustains stick-slip, impedance matching damps it), PDE against
characteristics as the grid refines, the FC's funnel inequality inside the protocol on every plant."""
import math

import numpy as np
import pytest

import drill
from drill.control.closed_loop import funnel_check, simulate_closed_loop
from drill.control.controllers import (PI, SoftTorque, ZTorque, lowest_mode, reflected_wave, reflection_coefficient,
                                       string_impedance)
from drill.control.funnel import Funnel, FunnelController
from drill.control.protocol import Controller, ControlLaw
from drill.model.drill_string import DrillString
from drill.model.friction import ArctanFriction, PaperBitFriction, Stribeck
from drill.studies.metrics import cycle_period, energy_supplied, severity, stickslip_metrics
from monotone import Coulomb

pytestmark = pytest.mark.filterwarnings("ignore:Theorem 4.1")


# -- the reflection coefficient at the top ---------------------------------------------------------
RHO, G, ELL = 2.0, 8.0, 10.0            # c = 2, Z = G/c = √(Gρ) = 4, ω = ℓ/c = 5


def _pulse(xi):
    """The upward pulse p(ξ) of :func:`_pulse_string`: a Gaussian centred at ξ = 4, width 0.5."""
    return np.exp(-((np.asarray(xi, float) - 4.0) / 0.5) ** 2)


def _pulse_string(amplitude: float) -> DrillString:
    """A long string whose initial data carry one upward wave w+ = p(ξ) (w− = 0): v0 = p/2,
    τ0 = p/(2c), p a Gaussian centred at ξ = 4 (arrives at the top at t ≈ 2); the bit is held by a
    Coulomb law (y = 0 while the incoming invariant is 0)."""
    c = math.sqrt(G / RHO)

    def p(xi):
        return amplitude * _pulse(xi)

    return DrillString(ELL, RHO, G, 1.0, 1.0, Coulomb(5.0), initial_velocity=lambda x: 0.5 * p(x),
                       initial_strain=lambda x: p(x) / (2.0 * c), initial_bit_velocity=0.0)


def _exact_arriving(t):
    """The exact w+ arriving at the top, Δw+(0, t) = p(ct) by transport of the initial invariant
    (w+(ξ, t) = w+_0(ξ + ct) while ξ + ct <= ℓ); after t = ℓ/c it comes from the bit, which stays
    stuck (the wave w− it receives before t = ℓ/c is zero): 0 up to p(ℓ) ~ e^-144."""
    c = math.sqrt(G / RHO)
    t = np.asarray(t, float)
    return np.where(c * t <= ELL, _pulse(c * t), 0.0)


def _pulse_runs(ctrl, dt, solver="characteristics", **kw):
    """The closed loop with and without the pulse, and the response Δ = (with − without) of the
    top's invariants: (t, Δw+ arriving, Δw− leaving)."""
    Z = math.sqrt(G * RHO)
    runs = [simulate_closed_loop(_pulse_string(a), ctrl, T=10.0, dt=dt, solver=solver, **kw) for a in (1.0, 0.0)]
    (wp1, wm1), (wp0, wm0) = (_top_invariants(r, Z) for r in runs)
    return runs[0].t, wp1 - wp0, wm1 - wm0


def _top_invariants(r, Z):
    return r.z + r.u / Z, r.z - r.u / Z          # w+ (arriving), w− (leaving): z = (w+ + w−)/2, u = Z(w+ − w−)/2


def _reflection_error(ctrl, dt, solver="characteristics", **kw):
    """max |Δw− − R[p(c·)]| / max p on [0, 10], with Δ the response to the pulse (the same loop run
    with and without it; the top law is linear and nothing returns from the bit before t = 12) and
    R the documented reflection applied to the *exact* arriving wave p(ct) (:func:`_exact_arriving`),
    not to the plant's own Δw+: for ki = 0, Δw− = r Δw+ holds on any plant that applies the control
    law (Δu = kp Δz gives Δw−/Δw+ = (Z − kp)/(Z + kp) algebraically), so only the comparison with
    exact transport tests the plant.  Returns (that error, max |Δw−|)."""
    Z = math.sqrt(G * RHO)
    t, dwp, dwm = _pulse_runs(ctrl, dt, solver, **kw)
    exact = _exact_arriving(t)
    assert np.max(np.abs(dwp)) > 0.5                          # the pulse arrived at the top (smeared on the PDE plant)
    if isinstance(ctrl, FunnelController):
        pred = np.zeros_like(dwm)                             # κ = Z: r = 0
    else:
        kp, ki = ctrl.gains(_pulse_string(1.0))
        pred = reflected_wave(t, exact, Z, kp, ki)
    return float(np.max(np.abs(dwm - pred)) / np.max(exact)), float(np.max(np.abs(dwm)))


@pytest.mark.parametrize("ctrl", [PI(1.0, 12.0, 0.0), PI(1.0, 0.5, 0.0), PI(1.0, 12.0, 6.0), SoftTorque(1.0),
                                  ZTorque(1.0, 0.3)], ids=repr)
def test_reflection_coefficient_from_the_closed_loop(ctrl):
    """The wave leaving the top is the documented r(s) = (Z − K(s))/(Z + K(s)), K(s) = kp + ki/s,
    applied to the exactly transported arriving wave (its time-domain form :func:`reflected_wave`):
    exact for ki = 0 (r = (Z − kp)/(Z + kp); the characteristics plant transports exactly), first
    order in Δt for ki > 0 (the implicit Euler integral)."""
    errs = [_reflection_error(ctrl, dt)[0] for dt in (0.02, 0.01, 0.005)]
    print(repr(ctrl), "errors", errs)
    if ctrl.gains(_pulse_string(1.0))[1] == 0.0:
        assert max(errs) < 1e-12
        return
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    print("orders", orders)
    assert errs[-1] < 0.02 and min(orders) > 0.9


@pytest.mark.parametrize("solver", ["characteristics", "layered"])
def test_the_exact_plants_deliver_the_exactly_transported_wave(solver):
    """On the characteristics and the layered plant (exact transport) the arriving wave at the top
    is p(ct) to rounding, and the leaving one r p(ct): the test the ki = 0 identity cannot be."""
    ctrl = PI(1.0, 12.0, 0.0)
    t, dwp, dwm = _pulse_runs(ctrl, 0.01, solver)
    exact = _exact_arriving(t)
    assert np.max(np.abs(dwp - exact)) < 1e-12
    r = reflection_coefficient(12.0, 4.0)
    assert np.max(np.abs(dwm - r * exact)) < 1e-12
    assert _reflection_error(ctrl, 0.01, solver)[0] < 1e-12


def test_the_pde_plants_arriving_wave_converges_to_exact_transport():
    """The PDE plant (implicit Euler on the staggered grid) smears the pulse: its arriving wave is
    off the exact p(ct) by 25 % at 400 cells (Courant number 1) and converges as the grid and the
    step refine together (ratios 1.35-1.8 per halving, tending to first order); its leaving wave
    converges to r p(ct) with it.  A plant that did not transport the wave would not converge."""
    c = math.sqrt(G / RHO)
    ctrl = PI(1.0, 12.0, 0.0)
    errs, refl = [], []
    for cells in (200, 400, 800):
        dt = ELL / cells / c
        t, dwp, _ = _pulse_runs(ctrl, dt, "fast", cells=cells)
        errs.append(float(np.max(np.abs(dwp - _exact_arriving(t)))))
        refl.append(_reflection_error(ctrl, dt, "fast", cells=cells)[0])
    print("arriving-wave errors", errs, "leaving-wave errors", refl)
    assert errs[0] > 0.2                                       # the test is not vacuous on the PDE plant
    assert all(errs[i] / errs[i + 1] > 1.4 for i in range(2)) and errs[-1] < 0.2
    assert all(refl[i] / refl[i + 1] > 1.4 for i in range(2))


def test_reflection_of_the_stiff_and_the_matched_top():
    """The formula's limits, measured: a stiff speed loop reflects (r → −1), the matched top absorbs."""
    stiff = _reflection_error(PI(1.0, 4000.0, 0.0), 0.01)
    matched = _reflection_error(PI(1.0, 4.0, 0.0), 0.01)
    assert stiff[0] < 1e-12 and stiff[1] > 0.99 * (4000.0 - 4.0) / (4000.0 + 4.0)
    assert matched[0] < 1e-12 and matched[1] < 1e-12
    assert reflection_coefficient(4000.0, 4.0) == pytest.approx(-0.998001998)


def test_funnel_controller_top_does_not_reflect():
    """The FC's κ = G/c makes the top non-reflecting: the pulse leaves no wave (oracle mode reads
    the bit, which has not yet felt the pulse)."""
    fc = FunnelController(Funnel(8.0, 1.0, 0.1), yref=0.5, k=1.0)
    err, amp = _reflection_error(fc, 0.01)
    assert err < 1e-12 and amp < 1e-12


# -- the tuning rules ----------------------------------------------------------------------------
def test_tuning_rules_from_the_model():
    m = DrillString(2.0, RHO, G, 3.0, 1.5, Coulomb(1.0))
    Z, c = string_impedance(m), math.sqrt(G / RHO)
    assert Z == pytest.approx(math.sqrt(G * RHO)) and Z == pytest.approx(G / c)
    om1, period = lowest_mode(m)
    x = om1 * 2.0 / c                                            # x tan x = Γρℓ/J
    assert x * math.tan(x) == pytest.approx(1.5 * RHO * 2.0 / 3.0, rel=1e-12)
    assert period == pytest.approx(2 * math.pi / om1) and period > 4 * 2.0 / c   # bit inertia lowers ω₁
    light = DrillString(2.0, RHO, G, 1e-9, 1.0, Coulomb(1.0))
    assert lowest_mode(light)[1] == pytest.approx(4 * 2.0 / c, rel=1e-6)        # 4ℓ/c for a light bit
    st = SoftTorque(1.0, reflection=0.2)
    kp, ki = st.gains(m)
    assert kp == pytest.approx(Z) and abs(st.reflection(m)) == pytest.approx(0.2, rel=1e-12)
    st2 = SoftTorque(1.0, reflection=0.3, kp_ratio=0.7)
    assert abs(st2.reflection(m)) == pytest.approx(0.3, rel=1e-12)
    zt = ZTorque(1.0, 0.01)
    assert zt.gains(m) == (pytest.approx(Z), 0.01) and abs(zt.reflection(m, 1e6)) < 1e-8
    assert ZTorque(1.0, 0.0, impedance=7.0).gains(m) == (7.0, 0.0)
    # with a top-drive rotor J_t: K&N's I constant J_t ω₁² cancels the rotor's reactance at ω₁
    mr = DrillString(2.0, RHO, G, 3.0, 1.5, Coulomb(1.0), top_inertia=0.8)
    kpr, kir = st.gains(mr)
    assert kpr == pytest.approx(Z) and kir == pytest.approx(ki + 0.8 * om1 ** 2, rel=1e-12)
    assert abs(st.reflection(mr)) == pytest.approx(0.2, rel=1e-12)


@pytest.mark.parametrize("make, match", [
    (lambda: PI(0.0, 1.0, 1.0), "target"), (lambda: PI(1.0, -1.0, 1.0), "kp"), (lambda: PI(1.0, 1.0, math.nan), "ki"),
    (lambda: SoftTorque(1.0, reflection=1.0), "reflection"), (lambda: SoftTorque(1.0, reflection=0.1, kp_ratio=3.0),
                                                                "reflection"),
    (lambda: ZTorque(1.0, 0.1, impedance=0.0), "impedance")])
def test_bad_input(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_not_a_controller():
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5))
    with pytest.raises(ValueError, match="controller must be"):
        drill.simulate(m, controller=object(), T=1.0, dt=0.1, cells=10)


class _Recorder(Controller):
    """A constant-torque controller that records what the loop lets it measure."""

    def __init__(self, needs):
        self.needs_bit_speed = needs
        self.seen = []

    def law(self, model, T=10.0, warn=True):
        outer = self

        class Law(ControlLaw):
            needs_bit_speed = outer.needs_bit_speed

            def prepare(self, grid):
                self.kappa = 0.0
                return 0.0

            def start(self, plant, y_hist):
                return -0.3

            def input(self, k, t, plant):
                return -0.3

            def observe(self, k, y, z, u):
                outer.seen.append(y)

            def result(self, t, y, z, u):
                return drill.SimulationResult(t=t, y=y.copy(), z=z.copy(), u=u.copy())
        return Law()


@pytest.mark.parametrize("needs", [False, True])
def test_bit_speed_only_for_controllers_that_declare_it(needs):
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.1))
    ctrl = _Recorder(needs)
    r = drill.simulate(m, controller=ctrl, T=2.0, dt=0.05, cells=20)
    assert len(ctrl.seen) == r.t.size
    if needs:
        np.testing.assert_array_equal(np.array(ctrl.seen, float), r.y)
    else:
        assert all(s is None for s in ctrl.seen)
    np.testing.assert_allclose(r.u, -0.3)                       # κ = 0: u = v


# -- the textbook physics ------------------------------------------------------------------------
def test_stiff_pi_sustains_stick_slip_impedance_matching_converges():
    """Unit string (ℓ = ρ = G = J = Γ = 1, impedance Z = 1), set-valued Stribeck bit μ_s = 1, μ_k = 0.6,
    v_s = 0.1, viscous 0.05, target 0.2 rad/s.  At the target the law's slope is −0.49: negative
    (velocity weakening) and smaller in size than the string's damping ΓZ = 1 at the bit.  A stiff
    PI (kp = ki = 30, |r| ≈ 0.94 at ω₁) makes the top reflect, the string is a resonator pumped by
    the negative damping: stick-slip.  ZTorque (kp = Z, slow ki = 0.2) absorbs at the top, the net
    damping ΓZ + F' = 0.51 > 0 at the target wins: steady rotation at the target."""
    law = Stribeck(1.0, 0.6, 0.1, 0.05)
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, law)
    r0 = 0.2
    slope = -(1.0 - 0.6) / 0.1 * math.exp(-r0 / 0.1) + 0.05     # dF/dv at the target: −0.491
    assert -m.impedance * m.Gamma < slope < 0
    stiff = drill.simulate(m, controller=PI(r0, 30.0, 30.0), T=120.0, dt=0.01, cells=100, solver="characteristics")
    zt = drill.simulate(m, controller=ZTorque(r0, 0.2), T=120.0, dt=0.01, cells=100, solver="characteristics")
    ms = stickslip_metrics(stiff.t, stiff.y, stiff.z, stiff.u, t_from=80.0)
    mz = stickslip_metrics(zt.t, zt.y, zt.z, zt.u, t_from=90.0)
    mz_early = stickslip_metrics(zt.t[zt.t <= 90.0], zt.y[zt.t <= 90.0], zt.z[zt.t <= 90.0], zt.u[zt.t <= 90.0],
                                 t_from=60.0)
    print("stiff PI", ms, "\nZTorque", mz, "\nZTorque [60, 90]", mz_early)
    assert ms.regime == "stick-slip" and ms.stuck_fraction > 0.2 and ms.severity > 2.0
    assert abs(ms.y_mean - r0) < 0.02                          # the mean still follows the target
    assert mz.regime == "steady" and mz.severity < 0.05 and abs(mz.y_mean - r0) < 0.005
    assert mz.severity < 0.5 * mz_early.severity               # converging
    assert mz.peak_torque < ms.peak_torque


# -- characteristics against PDE as the grid refines -----------------------------------------------
def _ramp(t):
    """A smooth start of the target, 0 → 1 rad/s over 1 s (a jump of the target is a jump of the top
    speed under a stiff loop: a discontinuous wave, which implicit Euler resolves at order 1/2 only)."""
    t = np.asarray(t, float)
    return np.where(t < 1.0, 0.5 * (1.0 - np.cos(np.pi * np.clip(t, 0.0, 1.0))), 1.0)


def _controllers():
    return [PI(_ramp, 3.0, 2.0), SoftTorque(_ramp), ZTorque(_ramp, 0.3),
            FunnelController(Funnel(8.0, 1.0, 0.1), yref=1.0, k=1.0)]


@pytest.mark.parametrize("ctrl", _controllers(), ids=lambda c: type(c).__name__)
def test_characteristics_equals_pde_as_the_grid_refines(ctrl):
    """Unit string, set-valued Coulomb bit (level 0.5), the target started smoothly (:func:`_ramp`;
    the FC's bump): max |y_pde − y_char| on [0, 6] at Δξ = c Δt (cells N, Δt = 1/N) falls at
    first order (implicit Euler on both; the printed orders 0.9..1)."""
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5))
    errs = []
    for N in (25, 50, 100, 200, 400):
        dt = 1.0 / N
        rp = simulate_closed_loop(m, ctrl, T=6.0, dt=dt, cells=N, solver="pde")
        rc = simulate_closed_loop(m, ctrl, T=6.0, dt=dt, solver="characteristics", char_scheme="euler")
        errs.append(float(np.max(np.abs(rp.y - rc.y))))
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(len(errs) - 1)]
    print(type(ctrl).__name__, "errors", errs, "orders", orders)
    # pre-asymptotic on the coarse grids (the PI: 0.68, 0.81, 0.89, ...), first order on the fine ones
    assert errs[-1] < 0.005 and orders[-1] > 0.9 and all(o > 0.6 for o in orders)


# -- the FC inside the protocol, on every plant ------------------------------------------------------
@pytest.mark.parametrize("solver, damping, plant", [("pde", True, "PDEPlant"),
                                                    ("characteristics", True, "CharacteristicGridPlant"),
                                                    ("characteristics", False, "CharacteristicsPlant")])
def test_funnel_inequality_inside_the_protocol(solver, damping, plant):
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, PaperBitFriction(1.0, 1e-3, 0.1, 0.1),
                    distributed_friction=ArctanFriction(0.3) if damping else None)
    fc = FunnelController(Funnel(8.0, 1.0, 0.1), yref=5.0, k=1.0)
    assert isinstance(fc, Controller) and fc.needs_bit_speed
    r = drill.simulate(m, controller=fc, T=6.0, dt=m.delay / 100, cells=50, solver=solver)
    assert r.params["plant"] == plant
    chk = funnel_check(r, fc.psi, m.delay)
    assert chk.held and chk.max_abs_e < 1.0, chk


# -- the metrics -----------------------------------------------------------------------------------
def test_metrics_of_known_signals():
    t = np.linspace(0.0, 20.0, 20001)
    y = 1.0 + 0.5 * np.sin(2 * np.pi * t / 2.5)
    assert severity(y) == pytest.approx(1.0, rel=1e-6)           # (1.5 − 0.5)/1
    assert cycle_period(t, y) == pytest.approx(2.5, rel=1e-4)
    assert cycle_period(t, y, tail=1.0) == pytest.approx(2.5, rel=1e-4)
    z, u = np.full_like(t, 2.0), np.full_like(t, -3.0)
    assert energy_supplied(t, z, u) == pytest.approx(120.0)     # ∫ −u z = 6·20
    m = stickslip_metrics(t, y, z, u, t_from=10.0)
    assert m.regime == "oscillating" and m.stuck_fraction == 0.0 and m.peak_torque == 3.0 and m.rms_torque == 3.0
    assert m.energy_supplied == pytest.approx(60.0)
    ys = np.maximum(0.0, np.sin(t))
    assert stickslip_metrics(t, ys, z, u).regime == "stick-slip"
    assert stickslip_metrics(t, np.full_like(t, 0.3), z, u).regime == "steady"
    assert stickslip_metrics(t, np.zeros_like(t), z, u).regime == "sticking"
    with pytest.raises(ValueError, match="t_from"):
        stickslip_metrics(t, y, z, u, t_from=30.0)
    with pytest.raises(ValueError, match="tail"):
        cycle_period(t, y, tail=0.0)


# -- the comparison study --------------------------------------------------------------------------
def test_comparison_study_pieces(tmp_path):
    """The study's cases and figures on a few unit-string cases: the boundary r* solves
    (μ_s − μ_k)/v_s e^{−r*/v_s} − viscous = ΓZ; the stiff PI is in stick-slip above r* where
    ZTorque is steady; the figures are written."""
    from drill.cli import build_parser
    from drill.plotting.controllers import plot_controller_regimes, plot_controller_series
    from drill.studies.controllers import CONTROLLER_STUDY, _case, slope_boundary

    P = CONTROLLER_STUDY["unit"]
    rs = slope_boundary("unit", 1.0)
    assert (0.4 / P["v_s"]) * math.exp(-rs / P["v_s"]) - P["viscous"] == pytest.approx(1.0, rel=1e-12)
    assert slope_boundary("unit", 0.01) == 0.0
    rows = []
    for c in ("PI", "ZTorque"):
        row = {"string": "unit", "controller": c, "target": 0.6, "mu_s": 1.0, "T": 40.0, "r_star": rs}
        row.update(_case(row))
        rows.append(row)
    assert rows[0]["regime"] == "stick-slip" and rows[1]["regime"] == "steady", rows
    plot_controller_regimes(rows, "unit", str(tmp_path / "map.png"))
    t = np.linspace(0, 1, 11)
    plot_controller_series({"unit": {"PI": {"t": t, "y": t, "u": -t}}}, CONTROLLER_STUDY, str(tmp_path / "s.png"))
    assert (tmp_path / "map.png").stat().st_size > 0 and (tmp_path / "s.png").stat().st_size > 0
    a = build_parser().parse_args(["compare-controllers", "--out", str(tmp_path), "--quick"])
    assert a.quick and a.out == str(tmp_path)
