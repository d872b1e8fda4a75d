"""drill.model.wellbore: the survey's minimum-curvature arcs and the Coulomb side-force friction per metre
(gravity-only soft string and Johancsik's tension × curvature form) against hand computations on a
vertical, a slant, a build and a turn section; the sections' field convention (ρ J_p, G J_p)."""
import math

import numpy as np
import pytest

from drill.model.wellbore import Survey, Tubular, Wellbore, average_tubulars, polar_moment, steel_area

MU, G_ACC = 0.3, 9.81
PIPE = dict(outer_diameter=0.146529, inner_diameter=0.123024, density=7850.0, shear_modulus=61e9)


def _pipe(L, mud=0.0):
    return Tubular(L, mud_density=mud, **PIPE)


def _wb(survey, L, form, mud=0.0, **kw):
    return Wellbore(survey, [_pipe(L, mud)], mu_static=MU, form=form, g=G_ACC, **kw)


def _w(mud=0.0):
    return steel_area(PIPE["outer_diameter"], PIPE["inner_diameter"]) * (7850.0 - mud) * G_ACC


R = 0.5 * PIPE["outer_diameter"]


@pytest.mark.parametrize("form", ["soft", "johancsik"])
def test_vertical_section_has_no_side_force(form):
    wb = _wb(Survey([0, 1000], [0, 0]), 1000.0, form)
    xi = np.linspace(0, 1000, 11)
    np.testing.assert_array_equal(wb.friction_torque(xi), 0.0)
    assert wb.break_off_torque() == 0.0
    np.testing.assert_allclose(wb.tension(xi), _w() * (1000 - xi), rtol=1e-13)


@pytest.mark.parametrize("form", ["soft", "johancsik"])
@pytest.mark.parametrize("mud", [0.0, 1200.0])
def test_slant_section(form, mud):
    """θ = 35° throughout: N = w_b sin θ in both forms (no curvature), T = w_b cos θ (ℓ − ξ),
    τ_m = μ r w_b sin θ ℓ; w_b = A (ρ_s − ρ_mud) g."""
    th = math.radians(35.0)
    wb = _wb(Survey([0, 800], [35, 35]), 800.0, form, mud)
    xi = np.linspace(0, 800, 9)
    np.testing.assert_allclose(wb.friction_torque(xi), MU * R * _w(mud) * math.sin(th), rtol=1e-13)
    np.testing.assert_allclose(wb.tension(xi), _w(mud) * math.cos(th) * (800 - xi), rtol=1e-12, atol=1e-9)
    assert wb.break_off_torque() == pytest.approx(MU * R * _w(mud) * math.sin(th) * 800, rel=1e-13)
    np.testing.assert_allclose(wb.torque_below(xi), MU * R * _w(mud) * math.sin(th) * (800 - xi), rtol=1e-12,
                               atol=1e-9)


TH1, TH2, LB = math.radians(10.0), math.radians(70.0), 1200.0
K = (TH2 - TH1) / LB


def test_build_section_inclination_and_tvd():
    """Constant azimuth: the minimum-curvature arc is θ linear in md; TVD = (sin θ(s) − sin θ1)/k."""
    sv = Survey([0, LB], [10, 70])
    s = np.linspace(0, LB, 13)
    np.testing.assert_allclose(sv.inclination(s), TH1 + K * s, rtol=0, atol=1e-13)
    np.testing.assert_allclose(sv.tvd(s), (np.sin(TH1 + K * s) - math.sin(TH1)) / K, rtol=1e-12)


def test_build_section_soft():
    """Soft string: F_c = μ r w sin θ(ξ), τ_m = μ r w (cos θ1 − cos θ2)/k."""
    wb = _wb(Survey([0, LB], [10, 70]), LB, "soft")
    xi = np.linspace(0, LB, 7)
    np.testing.assert_allclose(wb.friction_torque(xi), MU * R * _w() * np.sin(TH1 + K * xi), rtol=1e-12)
    exact = MU * R * _w() * (math.cos(TH1) - math.cos(TH2)) / K
    assert wb.break_off_torque() == pytest.approx(exact, rel=1e-12)


def test_build_section_johancsik():
    """With tension: T(s) = w (sin θ2 − sin θ(s))/k (off bottom), N = |T k − w sin θ| = w |sin θ2 − 2 sin θ|
    (the tension lifts the string to the high side of the build); τ_m = μ r w/k ∫ |sin θ2 − 2 sin θ| dθ with
    the sign change at θ* = arcsin(sin θ2 / 2)."""
    wb = _wb(Survey([0, LB], [10, 70]), LB, "johancsik")
    xi = np.linspace(0, LB, 25)
    th = TH1 + K * xi
    np.testing.assert_allclose(wb.tension(xi), _w() * (math.sin(TH2) - np.sin(th)) / K, rtol=1e-11, atol=1e-8)
    np.testing.assert_allclose(wb.normal_force(xi), _w() * np.abs(math.sin(TH2) - 2 * np.sin(th)), rtol=1e-10,
                               atol=1e-9)
    F = lambda a: math.sin(TH2) * a + 2 * math.cos(a)  # noqa: E731 - antiderivative of sin θ2 − 2 sin θ
    ts = math.asin(0.5 * math.sin(TH2))
    integral = (F(ts) - F(TH1)) - (F(TH2) - F(ts))
    exact = MU * R * _w() / K * integral
    # the kink of |·| at θ* is a piece end (located by the wellbore), so the quadrature is exact to rounding
    assert np.min(np.abs(TH1 + K * wb.pieces() - ts)) < 1e-12
    assert wb.break_off_torque() == pytest.approx(exact, rel=1e-12)
    np.testing.assert_allclose(wb.torque_below(xi)[0], exact, rtol=1e-12)


def test_turn_section_azimuth_term():
    """Horizontal (θ = 90°) turn of 40° over 600 m: the minimum-curvature arc keeps θ = 90° with α linear;
    T = T(ℓ) constant (no vertical rise), N = √((T α')² + w²) (Johancsik's Δα term), soft N = w."""
    Tb, L = 2.0e5, 600.0
    sv = Survey([0, L], [90, 90], [0, 40])
    alpha_p = math.radians(40.0) / L
    wb = _wb(sv, L, "johancsik", bit_tension=Tb)
    xi = np.linspace(0, L, 7)
    np.testing.assert_allclose(sv.inclination(xi), math.pi / 2, atol=1e-13)
    np.testing.assert_allclose(wb.tension(xi), Tb, rtol=1e-12)
    np.testing.assert_allclose(wb.normal_force(xi), math.hypot(Tb * alpha_p, _w()), rtol=1e-12)
    np.testing.assert_allclose(wb.normal_force(xi, form="soft"), _w(), rtol=1e-12)


def test_minimum_curvature_tvd_against_fine_quadrature():
    """A 3-D survey: TVD of the closed-form arcs against a fine trapezoid rule of t_z on the same arcs."""
    sv = Survey([0, 300, 900, 1500], [0, 20, 55, 80], [0, 30, 75, 120])
    s = np.linspace(0, 1500, 300001)
    tz = sv.tangent(s)[0][:, 2]
    fine = np.concatenate([[0.0], np.cumsum(0.5 * (tz[1:] + tz[:-1]) * np.diff(s))])
    q = np.array([0.0, 123.0, 300.0, 612.5, 1499.0, 1500.0])
    np.testing.assert_allclose(sv.tvd(q), np.interp(q, s, fine), rtol=0, atol=1e-6)


def test_tangent_derivative_against_finite_difference():
    sv = Survey([0, 300, 900, 1500], [0, 20, 55, 80], [0, 30, 75, 120])
    s = np.array([10.0, 450.0, 1200.0])
    h = 1e-4
    fd = (sv.tangent(s + h)[0] - sv.tangent(s - h)[0]) / (2 * h)
    np.testing.assert_allclose(sv.tangent(s)[1], fd, atol=1e-9)


def test_well_b_side_force_at_60_degrees():
    """Well B's pipe at 60° (gravity-only form, no mud): F_c = g sin 60° ρ_steel A r μ per metre."""
    from drill.studies.fieldcase import well_b_case

    case = well_b_case()
    wb = case.wellbore
    A = steel_area(0.146529, 0.123024)
    expected = 9.81 * math.sin(math.radians(60.0)) * 7850.0 * A * (0.146529 / 2) * 0.3
    np.testing.assert_allclose(wb.friction_torque([1600.0, 1800.0, 2200.0]), expected, rtol=1e-13)
    assert expected == pytest.approx(7.294, abs=1e-3)


def test_sections_carry_the_polar_moment():
    """density = ρ_steel J_p [kg m], shear_modulus = G J_p [N m²], J_p = π(OD⁴ − ID⁴)/32."""
    wb = _wb(Survey([0, 100], [0, 0]), 100.0, "soft")
    (s,) = wb.sections()
    Jp = math.pi * (0.146529 ** 4 - 0.123024 ** 4) / 32
    assert s.density == pytest.approx(7850.0 * Jp, rel=1e-15)
    assert s.shear_modulus == pytest.approx(61e9 * Jp, rel=1e-15)
    assert polar_moment(0.146529, 0.123024) == pytest.approx(Jp, rel=1e-15)


def test_averaged_collars():
    """The paper's averaging: length-weighted polar moment (and steel area) of the pieces."""
    pcs = [Tubular(48.70, 0.150473, 0.096207, shear_modulus=67e9), Tubular(114.80, 0.187322, 0.098912, shear_modulus=67e9),
           Tubular(56.70, 0.209550, 0.071438, shear_modulus=67e9), Tubular(38.88, 0.247280, 0.123391, shear_modulus=67e9)]
    av = average_tubulars(pcs, length=230.0)
    ls = np.array([p.length for p in pcs])
    assert ls.sum() == pytest.approx(259.08, abs=1e-12)
    J = sum(p.length * math.pi * (p.outer_diameter ** 4 - p.inner_diameter ** 4) / 32 for p in pcs) / ls.sum()
    assert av.polar_moment == pytest.approx(J, rel=1e-14) and av.length == 230.0
    A = sum(p.length * math.pi * (p.outer_diameter ** 2 - p.inner_diameter ** 2) / 4 for p in pcs) / ls.sum()
    assert av.area == pytest.approx(A, rel=1e-14)
    assert av.section().density == pytest.approx(7850.0 * J, rel=1e-14)


def test_distributed_friction_laws():
    from drill.model.friction import Coulomb, Stribeck

    wb = Wellbore(Survey([0, 500], [60, 60]), [_pipe(500.0)], mu_static=MU, f_rat=0.65, v_scale=0.5, g=G_ACC)
    Fc = MU * R * _w() * math.sin(math.radians(60))
    c = wb.distributed_friction("coulomb")(100.0)
    assert isinstance(c, Coulomb) and c.level == pytest.approx(0.65 * Fc, rel=1e-13)
    s = wb.distributed_friction("stribeck", viscous=2.0)(100.0)
    assert isinstance(s, Stribeck) and s.mu_s == pytest.approx(Fc) and s.mu_k == pytest.approx(0.65 * Fc)
    assert s.v_s == 0.5 and s.viscous == 2.0 and not s.monotone
    law = wb.distributed_friction("coulomb")
    assert law(10.0) is law(400.0)        # one object per level


def test_linear_law_and_the_vectorised_face():
    """The "linear" law (LinearDrop, the Stribeck levels and v_scale) and ``laws_at``: the laws at an array of
    positions are the very objects the callable gives one by one, also through DrillString and the plants."""
    from drill.model.friction import LinearDrop
    from drill.studies.fieldcase import well_b_case

    wb = Wellbore(Survey([0, 500], [60, 60]), [_pipe(500.0)], mu_static=MU, f_rat=0.65, v_scale=0.5, g=G_ACC)
    Fc = MU * R * _w() * math.sin(math.radians(60))
    ld = wb.distributed_friction("linear", viscous=1.0)(100.0)
    assert isinstance(ld, LinearDrop) and ld.mu_s == pytest.approx(Fc) and ld.mu_k == pytest.approx(0.65 * Fc)
    assert ld.gamma == pytest.approx(0.35 * Fc / 0.5 - 1.0) and ld.v_s == 0.5
    for law in ("coulomb", "stribeck", "linear"):
        case = well_b_case(f_rat=0.65, law=law)
        fd = case.wellbore.distributed_friction(law)
        xi = np.concatenate([np.linspace(0.0, case.wellbore.length, 777), case.wellbore.pieces()])
        many = fd.laws_at(xi)
        assert all(a is fd(float(x)) for a, x in zip(many, xi))
        m = case.model()
        got = m.distributed_friction_laws(xi)
        assert [id(a) for a in got] == [id(m.distributed_friction_at(float(x))) for x in xi]


@pytest.mark.parametrize("kw, match", [
    (dict(mu_static=-0.1), "mu_static"), (dict(f_rat=1.5), "f_rat"), (dict(f_rat=0.0), "f_rat"),
    (dict(v_scale=0.0), "v_scale"), (dict(form="stiff"), "form"), (dict(mu_static=float("nan")), "mu_static")])
def test_bad_wellbore_parameters(kw, match):
    args = dict(mu_static=MU)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        Wellbore(Survey([0, 100], [0, 0]), [_pipe(100.0)], **args)


def test_bad_geometry():
    with pytest.raises(ValueError, match="inner_diameter"):
        Tubular(10.0, 0.1, 0.2)
    with pytest.raises(ValueError, match="mud_density"):
        Tubular(10.0, 0.2, 0.1, mud_density=9000.0)
    with pytest.raises(ValueError, match="md must start at 0"):
        Survey([10, 20], [0, 0])
    with pytest.raises(ValueError, match="longer than the survey"):
        Wellbore(Survey([0, 100], [0, 0]), [_pipe(200.0)], mu_static=MU)
    wb = _wb(Survey([0, 100], [0, 0]), 100.0, "soft")
    with pytest.raises(ValueError, match="xi must lie"):
        wb.friction_torque([150.0])
