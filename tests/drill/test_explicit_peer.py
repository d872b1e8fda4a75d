"""The explicit peer of the field benchmark (drill.bench.explicit_peer): first-order convergence to
the toolkit's PDE and layered plants with rotor + PI on a sectioned string with monotone friction (f_rat = 1),
its discrete energy balance, the steady torque of the start-up analytics, and its checks."""
from __future__ import annotations

import numpy as np
import pytest

import drill
from drill import DrillString, Section
from drill.bench.explicit_peer import Karnopp, TopDrive, explicit_peer, karnopp_from_law
from drill.model.friction import Stribeck
from monotone import Coulomb
from monotone.evolution import observed_orders

T = 2.0


def _model(fd=Coulomb(0.3, 0.05), bit=Coulomb(0.0)):
    # pipe + a stiffer, heavier collar section; top rotor; bit off bottom
    return DrillString.from_sections([Section(0.7, 1.0, 1.0), Section(0.3, 3.0, 2.0)], bit_inertia=0.2, Gamma=1.0,
                                     bit_friction=bit, distributed_friction=fd, top_inertia=0.5)


DRIVE = TopDrive(kp=2.0, ki=1.0, setpoint=1.0, filter_time=0.5)


@pytest.fixture(scope="module", params=["pde", "layered"])
def reference(request):
    """The toolkit's plant with rotor + PI (the PDE plant at 800 and 1600 cells with dt = Δξ; the layered
    exact-transport plant at dt = 1/800 and 1/1600), extrapolated at first order."""
    import warnings

    m = _model()
    tc = np.linspace(0.0, T, 201)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # the layered plant's note on the layering's length change
        runs = [drill.simulate(m, controller=DRIVE.controller(), T=T, dt=1.0 / n, solver=request.param,
                               cells=n if request.param == "pde" else None) for n in (800, 1600)]
    Y = [np.interp(tc, r.t, r.y) for r in runs]
    U = [np.interp(tc, r.t, r.u) for r in runs]
    return tc, 2 * Y[1] - Y[0], 2 * U[1] - U[0], float(np.max(np.abs(Y[1] - Y[0])))


def test_converges_first_order_to_the_toolkit_plants(reference):
    tc, y_ref, u_ref, ref_diff = reference
    m = _model()
    ey, eu = [], []
    for n in (50, 100, 200, 400):
        r = explicit_peer(m, DRIVE, T=T, cells=n)
        assert 0.97 < r.params["courant"] <= 0.99
        ey.append(np.max(np.abs(np.interp(tc, r.t, r.y) - y_ref)))
        eu.append(np.max(np.abs(np.interp(tc, r.t, r.u) - u_ref)))
    # the reference is far more accurate than the finest peer run
    assert ref_diff < 0.5 * ey[-1]
    for e in (ey, eu):
        p = observed_orders(np.array(e), 2.0)
        assert np.all(p > 0.85) and np.all(p < 1.3), p
    assert ey[-1] < 1e-3


def test_energy_balance_per_step_and_first_order_numerical_dissipation():
    # f_rat < 1 (Karnopp with a threshold) and friction varying along the string
    fr = Karnopp(static=lambda x: 0.2 + 0.3 * x, f_rat=0.6, band=0.05, viscous=0.02)
    m = _model(bit=Coulomb(0.05, 0.1))
    tot = []
    for n in (50, 100, 200):
        r = explicit_peer(m, DRIVE, T=T, cells=n, friction=fr)
        eb = r.energy
        # the remainder of the balance is the scheme's dissipation: >= 0 at every step (up to rounding)
        scale = np.max(np.abs(eb.stored)) + np.max(np.abs(eb.supplied))
        inc = np.diff(eb.numerical_dissipation)
        assert np.all(inc >= -1e-13 * scale), inc.min()
        assert np.all(np.diff(eb.dissipated_friction) >= -1e-15)   # friction only takes energy out
        np.testing.assert_allclose(eb.residual(), 0.0, atol=1e-12 * scale)
        tot.append(eb.numerical_dissipation[-1])
    p = observed_orders(np.array(tot), 2.0)
    assert np.all(np.abs(p - 1.0) < 0.15), p


def test_steady_torque_is_the_breakoff_torque_plus_viscous():
    # f_rat = 1: in steady rotation at the set-point the motor torque balances ∫F_c dξ + c_v r ℓ + the
    # bit's Coulomb level (Aarsnes & Shor's break-off torque τ_m plus the viscous part)
    m = _model(bit=Coulomb(0.04))
    drive = TopDrive(kp=2.0, ki=1.0, setpoint=0.8, filter_time=0.2)
    level = lambda x: 0.1 + 0.2 * x                                      # noqa: E731  ∫₀¹ = 0.2
    r = explicit_peer(m, drive, T=150.0, cells=40, stride=10, friction=Karnopp(static=level))
    assert r.y[-1] == pytest.approx(0.8, abs=1e-12) and r.z[-1] == pytest.approx(0.8, abs=1e-12)
    assert -r.u[-1] == pytest.approx(0.2 + 0.04, rel=1e-12)
    # with a viscous part the cells move at z − Δξ F/(2Z) (the upwind face states), so the viscous
    # torque is first order in Δξ
    err = []
    for n in (40, 80, 160):
        r = explicit_peer(m, drive, T=150.0, cells=n, stride=10, friction=Karnopp(static=level, viscous=0.03))
        err.append(-r.u[-1] - (0.2 + 0.03 * 0.8 * 1.0 + 0.04))
    assert np.all(np.abs(observed_orders(np.abs(err), 2.0) - 1.0) < 0.05) and abs(err[-1]) < 2e-5


def test_sticks_below_breakoff_and_laws_map():
    # the drive's torque (at most kp·r = 1) stays below ∫F_s = 5: the string holds it near the top and
    # the bit does not move, up to the scheme's numerical diffusion of torque through stuck cells,
    # which decays geometrically with the number of cells between the drive's reach and the bit
    fr = Karnopp(static=5.0)
    ymax = [np.max(np.abs(explicit_peer(_model(), TopDrive(kp=1.0, ki=0.0, setpoint=1.0), T=1.0, cells=n,
                                        friction=fr).y)) for n in (20, 40, 80)]
    assert ymax[0] < 1e-7 and ymax[1] < 1e-5 * ymax[0] and ymax[2] < 1e-10 * ymax[1]
    k = karnopp_from_law(Stribeck(0.6, 0.39, 0.3, 0.01))
    assert k.f_rat == pytest.approx(0.65) and k.v_s == 0.3 and k.static == 0.6 and k.viscous == 0.01
    assert karnopp_from_law(Coulomb(0.3, 0.1)) == Karnopp(static=0.3, f_rat=1.0, band=1e-3, viscous=0.1)
    assert karnopp_from_law(Stribeck(0.0, 0.0, 0.5, 0.2)) == Karnopp(static=0.0, band=1e-3, viscous=0.2)
    from drill.model.friction import LinearDrop

    kl = karnopp_from_law(LinearDrop(0.6, 0.39, 0.3, 0.01))
    assert (kl.f_rat, kl.v_s, kl.static, kl.viscous, kl.drop) == (pytest.approx(0.65), 0.3, 0.6, 0.01, "linear")
    # the linear clip level is the law's level F(|ω|) − viscous·|ω| above the threshold
    w = np.array([0.01, 0.1, 0.3, 0.5, 2.0])
    law = LinearDrop(0.6, 0.39, 0.3, 0.0)
    np.testing.assert_allclose(kl.kinetic(np.full(w.size, 0.6), w), law.bounds(w)[0], rtol=1e-14)
    with pytest.raises(ValueError, match="drop"):
        Karnopp(1.0, f_rat=0.5, v_s=0.1, drop="cubic")
    # below the threshold the clip level is static, above it the kinetic one
    s = np.array([1.0, 1.0])
    np.testing.assert_allclose(Karnopp(1.0, f_rat=0.5, band=0.1).kinetic(s, np.array([0.05, 0.2])), [1.0, 0.5])


@pytest.mark.parametrize("kw, match", [
    (dict(cells=1), "cells"), (dict(cells=True), "cells"), (dict(cfl=1.2), "cfl"), (dict(T=-1.0), "T"),
    (dict(stride=0), "stride"), (dict(T=float("nan")), "T"),
])
def test_bad_arguments(kw, match):
    args = dict(T=1.0, cells=10)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        explicit_peer(_model(), DRIVE, **args)


def test_bad_laws():
    with pytest.raises(ValueError, match="f_rat"):
        Karnopp(1.0, f_rat=1.5)
    with pytest.raises(ValueError, match="band"):
        Karnopp(1.0, band=0.0)
    with pytest.raises(ValueError, match="kp"):
        TopDrive(kp=-1.0, ki=0.0, setpoint=1.0)
    with pytest.raises(ValueError, match="static"):
        explicit_peer(_model(), DRIVE, T=1.0, cells=10, friction=Karnopp(static=lambda x: -x))


def test_model_friction_profile_is_read_at_the_cell_centres():
    # the model's callable ξ ↦ Coulomb(level(ξ), viscous) gives the same run as the Karnopp profile
    m = _model(fd=lambda x: Coulomb(0.2 + 0.3 * x, 0.02))
    a = explicit_peer(m, DRIVE, T=1.0, cells=30)
    b = explicit_peer(_model(), DRIVE, T=1.0, cells=30, friction=Karnopp(static=lambda x: 0.2 + 0.3 * x, viscous=0.02))
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.u, b.u)
    with pytest.raises(ValueError, match="one kinetic/static ratio"):
        explicit_peer(_model(fd=lambda x: Stribeck(0.5, 0.4, 0.3, 1.0) if x > 0.5 else Coulomb(0.5)), DRIVE,
                      T=1.0, cells=30)


def test_peer_converges_to_the_toolkit_with_the_linear_drop():
    """Well B's start-up (3 s) with LinearDrop along the string: the peer (Karnopp clipping with the linear
    drop, first order) and the layered plant on the same grid differ in the torque band and the top speed by
    a discretisation error that falls as the grid is refined (the peer reads the same law).  The difference
    of two first-order codes need not halve level by level (their errors partly cancel): measured with the
    layered plant's two friction passes, worst 0.80, 0.50, 0.23, 0.21, 0.14 % and max|Δz| 1.6e-3, 7.7e-4,
    5.7e-4, 4.7e-4, 2.9e-4 rad/s at 100 … 1600 cells; asserted: both fall at every level, at a least-squares
    rate > 0.5 in the cells, to below a quarter of the coarsest."""
    from drill.bench.field_case import field_case, run_field_case

    cells = (100, 200, 400, 800, 1600)
    worst, dz = [], []
    for n in cells:
        s = run_field_case(field_case(dict(fc_T=3.0, fc_cells=n, fc_f_rat=0.65), "linear"))
        worst.append(s["agreement"]["worst"])
        dz.append(s["max_abs_dz"])
    print("worst", worst, "max|dz|", dz)
    assert worst[0] < 0.05
    for e in (worst, dz):
        assert np.all(np.diff(e) < 0) and e[-1] < 0.25 * e[0]
        assert -np.polyfit(np.log(cells), np.log(e), 1)[0] > 0.5
