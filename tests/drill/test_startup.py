"""drill.studies.startup: Aarsnes & Shor's (2018) start-up analytics (eqs. 27–35) against hand computations
on uniform and two-section strings, the fixed-free period against an independent eigen-solve, and the
stick-slip measures on a synthetic record."""
import math

import numpy as np
import pytest
import scipy.linalg as sla

from drill.model.drill_string import DrillString, Section
from drill.studies.startup import fixed_free_period, measure_stick_slip, startup_analytics, travel_time
from monotone.laws import Zero

L, RHO, GJ = 2000.0, 0.18, 1.4e6         # a field-convention string: ρ J_p [kg m], G J_p [N m²]


def _uniform(J=1e-3):
    return DrillString(L, RHO, GJ, J, 1.0, Zero())


@pytest.mark.parametrize("f_rat", [1.0, 0.65, 0.3])
def test_uniform_constant_friction(f_rat):
    """F_c = f: τ_m = f L, band [τ_m(2 f_rat − 1), τ_m], τ(ξ) = f(L − ξ), Δφ(0) = 2(1 − f_rat) f L²/(2 JG),
    t_bu = Δφ/ω_TD, period = t_bu + t_fp."""
    f, w = 7.3, 4.2
    a = startup_analytics(_uniform(), lambda x: np.full(np.shape(x), f), f_rat=f_rat, omega_td=w)
    assert a.tau_m == pytest.approx(f * L, rel=1e-14)
    assert a.band_low == pytest.approx(f * L * (2 * f_rat - 1), rel=1e-13, abs=1e-10)
    assert a.band_high == pytest.approx(f * L, rel=1e-14)
    dphi = (1 - f_rat) * f * L ** 2 / GJ
    assert a.twist_change == pytest.approx(dphi, rel=1e-13, abs=1e-15)
    assert a.build_up_time == pytest.approx(dphi / w, rel=1e-13, abs=1e-15)
    assert a.period == pytest.approx(a.build_up_time + a.fundamental_period, rel=1e-14)


def test_uniform_linear_friction():
    """F_c = a ξ: τ_m = a L²/2, ∫ τ/JG = a L³/(3 JG)."""
    a_ = 0.01
    r = startup_analytics(_uniform(), lambda x: a_ * np.asarray(x), f_rat=0.5, omega_td=1.0)
    assert r.tau_m == pytest.approx(a_ * L ** 2 / 2, rel=1e-13)
    assert r.twist_change == pytest.approx(2 * 0.5 * a_ * L ** 3 / (3 * GJ), rel=1e-13)


def test_two_sections_twist_change():
    """Pipe (l1, G1) over collars (l2, G2) with F_c = f1, f2: ∫ F_c C ds with C(s) = s/G1 on the pipe and
    l1/G1 + (s − l1)/G2 on the collars, by hand."""
    l1, l2, G1, G2, f1, f2 = 1800.0, 200.0, 1.4e6, 9.0e6, 5.0, 30.0
    m = DrillString.from_sections([Section(l1, 0.18, G1), Section(l2, 1.1, G2)], 1.0, 1.0, Zero())
    F = lambda x: np.where(np.asarray(x) < l1, f1, f2)  # noqa: E731
    r = startup_analytics(m, F, f_rat=0.65, omega_td=4.0)
    I = f1 * l1 ** 2 / (2 * G1) + f2 * (l2 * l1 / G1 + l2 ** 2 / (2 * G2))
    assert r.tau_m == pytest.approx(f1 * l1 + f2 * l2, rel=1e-14)
    assert r.twist_change == pytest.approx(2 * 0.35 * I, rel=1e-13)
    # the same by the definition ∫ τ(ξ)/JG(ξ) dξ on a fine grid (independent of Fubini)
    # (τ is quadratic on each section: Simpson's rule per section is exact for it)
    def simpson(f, a, b, n=2000):
        x = np.linspace(a, b, n + 1)
        y = f(x)
        return (b - a) / (3 * n) * (y[0] + y[-1] + 4 * y[1:-1:2].sum() + 2 * y[2:-1:2].sum())
    tau = lambda x: np.where(x < l1, f1 * (l1 - x) + f2 * l2, f2 * (l1 + l2 - x))  # noqa: E731
    direct = simpson(lambda x: tau(x) / G1, 0, l1) + simpson(lambda x: tau(x) / G2 + 0 * x, l1, l1 + l2)
    assert r.twist_change == pytest.approx(2 * 0.35 * direct, rel=1e-12)


def test_fixed_free_period_uniform():
    """Uniform string: J → 0 gives 4 ℓ/c; with J the root of x tan x = Γρℓ/J (drill.control.controllers.lowest_mode,
    an independent implementation)."""
    from drill.control.controllers import lowest_mode

    c = math.sqrt(GJ / RHO)
    assert travel_time(_uniform()) == pytest.approx(L / c, rel=1e-14)
    assert fixed_free_period(_uniform(1e-9)) == pytest.approx(4 * L / c, rel=1e-9)
    m = _uniform(50.0)
    assert fixed_free_period(m) == pytest.approx(lowest_mode(m)[1], rel=1e-10)


def test_fixed_free_period_two_sections_against_finite_elements():
    """Pipe + collars + bit inertia: the transfer-matrix period against linear finite elements (consistent
    mass, clamped top, the bit inertia J/Γ at the last node) on 4000 elements, to 1e-5."""
    secs = [Section(2270.0, 7850 * 2.277e-5, 61e9 * 2.277e-5), Section(230.0, 7850 * 1.498e-4, 67e9 * 1.498e-4)]
    J = 3.0
    m = DrillString.from_sections(secs, J, 1.0, Zero())
    n1, n2 = 3632, 368
    h = np.concatenate([np.full(n1, 2270.0 / n1), np.full(n2, 230.0 / n2)])
    rho = np.concatenate([np.full(n1, secs[0].density), np.full(n2, secs[1].density)])
    G = np.concatenate([np.full(n1, secs[0].shear_modulus), np.full(n2, secs[1].shear_modulus)])
    k, mm = G / h, rho * h / 6
    # tridiagonal stiffness and consistent mass on the nodes 1..N (node 0 clamped)
    Kd = np.concatenate([k[:-1] + k[1:], [k[-1]]])
    Md = np.concatenate([2 * (mm[:-1] + mm[1:]), [2 * mm[-1] + J]])
    Kd_off, Md_off = -k[1:], mm[1:]
    # the lowest eigenvalue of K v = λ M v by inverse iteration with banded solves
    Kb = np.vstack([np.concatenate([[0.0], Kd_off]), Kd])
    v = np.ones(Kd.size)
    for _ in range(200):
        Mv = Md * v
        Mv[:-1] += Md_off * v[1:]
        Mv[1:] += Md_off * v[:-1]
        v = sla.solveh_banded(Kb, Mv)
        v /= np.linalg.norm(v)
    Kv = Kd * v
    Kv[:-1] += Kd_off * v[1:]
    Kv[1:] += Kd_off * v[:-1]
    Mv = Md * v
    Mv[:-1] += Md_off * v[1:]
    Mv[1:] += Md_off * v[:-1]
    lam = float(v @ Kv) / float(v @ Mv)
    assert fixed_free_period(m) == pytest.approx(2 * math.pi / math.sqrt(lam), rel=1e-5)


def test_bad_analytics_input():
    with pytest.raises(ValueError, match="f_rat"):
        startup_analytics(_uniform(), lambda x: np.ones_like(x), f_rat=1.2, omega_td=1.0)
    with pytest.raises(ValueError, match="omega_td"):
        startup_analytics(_uniform(), lambda x: np.ones_like(x), f_rat=1.0, omega_td=0.0)
    with pytest.raises(ValueError, match="friction_torque"):
        startup_analytics(_uniform(), lambda x: -np.ones_like(x), f_rat=1.0, omega_td=1.0)


def test_measures_on_a_synthetic_stick_slip_record():
    """A bit stuck for 3 s and slipping for 2 s, period 5 s, torque rising linearly while stuck: period 5,
    stuck fraction 0.6, band = the torque's min and max."""
    t = np.linspace(0.0, 50.0, 50001)
    ph = np.mod(t, 5.0)
    y = np.where(ph < 3.0, 0.0, 8.0 * np.sin(math.pi * (ph - 3.0) / 2.0) + 1.0)
    M = np.where(ph < 3.0, 10.0 + 2.0 * ph, 12.0)
    m = measure_stick_slip(t, M, y, (10.0, 50.0), stick_speed=0.5)
    assert m.onset_period == pytest.approx(5.0, abs=2e-3)
    assert m.period == pytest.approx(5.0, rel=2e-3)          # the torque's autocorrelation
    assert m.stuck_fraction == pytest.approx(0.6, abs=2e-3)
    assert m.torque_min == pytest.approx(10.0) and m.torque_max == pytest.approx(16.0, abs=1e-2)
    # chatter about the sticking threshold inside a stuck phase counts once (hysteresis to slip_speed)
    yc = y + np.where((ph > 1.0) & (ph < 1.2), 0.6 * (np.sin(200 * t) > 0), 0.0)
    mc = measure_stick_slip(t, M, yc, (10.0, 50.0), stick_speed=0.5, slip_speed=4.0)
    assert mc.onset_period == pytest.approx(5.0, abs=2e-3) and mc.onsets.size == 8
    steady = measure_stick_slip(t, np.full_like(t, 3.0), np.full_like(t, 4.0), (10.0, 50.0), 0.5)
    assert steady.period is None and steady.onset_period is None and steady.stuck_fraction == 0.0
    assert steady.torque_mean == pytest.approx(3.0)
    with pytest.raises(ValueError, match="window"):
        measure_stick_slip(t, M, y, (20.0, 10.0), 0.5)


def test_autocorrelation_period():
    """A sine of period 3.7 s plus its second harmonic, on a non-uniform grid: the period to 1e-3; a
    monotone ramp has none."""
    from drill.studies.startup import autocorrelation_period

    t = np.sort(np.random.default_rng(1).uniform(0.0, 40.0, 20000))
    x = np.sin(2 * np.pi * t / 3.7) + 0.3 * np.sin(4 * np.pi * t / 3.7 + 0.4)
    assert autocorrelation_period(t, x) == pytest.approx(3.7, rel=1e-3)
    assert autocorrelation_period(t, t) is None
