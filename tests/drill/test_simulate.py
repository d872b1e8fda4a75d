"""drill.simulate: the acceptance interface of issue 4, accuracy against the exact
characteristics solution, exact sticking vs creep, result objects, input validation."""
import numpy as np
import pytest

import drill
from drill import DrillString, Section
from drill.model.friction import ArctanFriction, Coulomb, RegularisedCoulomb, Stribeck


def paper_case():
    return drill.DrillString(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                             bit_friction=Coulomb(level=0.5, viscous=0.1))


def test_acceptance_interface_and_accuracy():
    import drill
    from drill.model.friction import Coulomb
    m = drill.DrillString(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                          bit_friction=Coulomb(level=0.5, viscous=0.1))
    r = drill.simulate(m, torque=lambda t: -min(t, 1.0), T=10.0, dt=1e-3, cells=200)
    for a in (r.t, r.y, r.z, r.u):
        assert isinstance(a, np.ndarray) and a.shape == r.t.shape == (10001,)
    if not hasattr(drill, "characteristics"):
        pytest.skip("drill.numerics.characteristics not available")
    rc = drill.numerics.characteristics.simulate(m, torque=lambda t: -min(t, 1.0), T=10.0, dt=1e-4)
    for a in (rc.t, rc.y, rc.z, rc.u):
        assert a.shape == rc.t.shape
    err = np.max(np.abs(r.y - np.interp(r.t, rc.t, rc.y)))
    print(f"implicit Euler, dt=1e-3, 200 cells: sup_t |y - y_exact| = {err:.3e}; wall {r.params['wall_s']:.2f} s")
    assert err < 1e-2
    # the torque ramp: u = -min(t, 1) exactly
    np.testing.assert_allclose(r.u, -np.minimum(r.t, 1.0))


def test_theta_scheme_accuracy_against_characteristics():
    if not hasattr(drill, "characteristics"):
        pytest.skip("drill.numerics.characteristics not available")
    m = paper_case()
    tq = lambda t: -min(t, 1.0)
    rc = drill.numerics.characteristics.simulate(m, torque=tq, T=10.0, dt=1e-4)
    r = drill.simulate(m, torque=tq, T=10.0, dt=5e-3, cells=200, scheme="theta")
    err = np.max(np.abs(r.y - np.interp(r.t, rc.t, rc.y)))
    print(f"theta=1/2, dt=5e-3, 200 cells: sup_t |y - y_exact| = {err:.3e}")
    assert err < 1.5e-3


def test_convergence_in_time_and_space_against_characteristics():
    """Implicit Euler with Δt and Δξ refined together (Δt = Δξ/5): first order in sup_t |y − y_exact|."""
    if not hasattr(drill, "characteristics"):
        pytest.skip("drill.numerics.characteristics not available")
    m = paper_case()
    tq = lambda t: -min(t, 1.0)
    rc = drill.numerics.characteristics.simulate(m, torque=tq, T=6.0, dt=1e-4)
    errs = []
    for cells in (50, 100, 200):
        r = drill.simulate(m, torque=tq, T=6.0, dt=0.2 / cells, cells=cells)
        errs.append(np.max(np.abs(r.y - np.interp(r.t, rc.t, rc.y))))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    print(f"sup errors {errs}, observed orders {orders}")
    assert np.all(orders > 0.8) and errs[-1] < 2e-2


@pytest.mark.parametrize("scheme, torque", [("euler", -0.2), ("euler", lambda t: -0.2 * min(t, 1.0)),
                                            ("theta", lambda t: -0.2 * min(t, 1.0))])
def test_exact_sticking_below_breakaway(scheme, torque):
    """|u| <= 0.2: the bit sees at most 2|u| = 0.4 < 0.5 (wave reflection), so it never moves.
    (θ = ½ is not dissipative: a torque *step* excites dispersive oscillations that overshoot
    the static level at the bit, so the θ case uses a ramp.)"""
    m = paper_case()
    r = drill.simulate(m, torque=torque, T=20.0, dt=2e-3, cells=80, scheme=scheme)
    assert np.max(np.abs(r.y)) <= 1e-12
    assert r.sticking_intervals == [(0.0, 20.0)]
    assert np.max(np.abs(r.z)) > 0.1                 # the string itself does move


def test_breakaway_after_the_reflected_wave():
    """|u| = 0.3 (2|u| = 0.6 > 0.5): the bit stays stuck until the wave has reached it and the
    reflected torque exceeds the static level, a little after the travel time ω = 1."""
    m = paper_case()
    r = drill.simulate(m, torque=-0.3, T=3.0, dt=1e-3, cells=200)
    first = r.t[np.argmax(np.abs(r.y) > 1e-12)]
    assert 1.0 <= first <= 1.1
    assert r.sticking_intervals[0][0] == 0.0 and r.sticking_intervals[0][1] == pytest.approx(first - 1e-3)


def test_regularised_law_creeps():
    """The regularised law never sticks: the bit creeps, on average at the velocity y* with
    F(y*) = Γ|u|, i.e. y* = ε |u| / sqrt(level² − u²)."""
    eps, level, u = 1e-3, 0.5, 0.2
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, RegularisedCoulomb(level, eps))
    r = drill.simulate(m, torque=-u, T=80.0, dt=2e-2, cells=30)
    ystar = eps * u / np.sqrt(level ** 2 - u ** 2)
    late = r.t >= 64.0                        # four periods 4ℓ/c of the slowest mode
    creep = r.y[late].mean()
    print(f"creep velocity {creep:.3e} (steady-state prediction {ystar:.3e}); Coulomb: exactly 0")
    assert np.all(r.y[r.t > 1.5] > 1e-6)
    assert creep == pytest.approx(ystar, rel=0.1)


def test_stribeck_bit_stick_slip():
    """A Stribeck bit (static 0.6 > kinetic 0.4) under a slow torque ramp sticks, breaks away and
    re-sticks: several sticking intervals with exact zeros."""
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Stribeck(0.6, 0.4, 0.2), distributed_friction=ArctanFriction(0.05))
    r = drill.simulate(m, torque=lambda t: -0.33, T=20.0, dt=1e-2, cells=40)
    assert len(r.sticking_intervals) >= 2
    assert r.params["bit_gamma"] == pytest.approx(1.0)


def test_result_object_exports(tmp_path):
    m = DrillString.from_sections([Section(0.8, 1.0, 1.0), Section(0.2, 3.0, 2.0)], 1.0, 1.0, Coulomb(0.5, 0.1))
    r = drill.simulate(m, torque=lambda t: -min(t, 1.0), T=2.0, dt=1e-2, cells=40, store_fields=[0.5, 1.0, 2.0])
    f = r.fields
    assert f["tau"].shape == (3, 40) and f["velocity"].shape == (3, 41)
    np.testing.assert_allclose(f["times"], [0.5, 1.0, 2.0])
    np.testing.assert_allclose(f["velocity"][-1, -1], r.y[-1])
    df = r.to_pandas()
    assert list(df.columns[:3]) == ["y", "z", "u"] and len(df) == r.t.size
    p = tmp_path / "r.npz"
    r.save_npz(p)
    r2 = drill.SimulationResult.load_npz(p)
    np.testing.assert_array_equal(r2.y, r.y)
    np.testing.assert_array_equal(r2.energy.stored, r.energy.stored)
    np.testing.assert_array_equal(r2.fields["tau"], r.fields["tau"])
    assert r2.params["cells"] == 40 and r2.params["sections"] == [[0.8, 1.0, 1.0], [0.2, 3.0, 2.0]]
    assert r2.sticking_intervals == r.sticking_intervals
    s = r.summary()
    assert s["steps"] == 200 and s["energy_balance_residual"] < 1e-12 and "wall_s" in s
    assert r.e is None and not r.closed_loop


@pytest.mark.parametrize("kw, match", [
    (dict(T=0.0, dt=1e-3, cells=10), "T"),
    (dict(T=1.0, dt=-1e-3, cells=10), "dt"),
    (dict(T=1.0, dt=2.0, cells=10), "dt"),
    (dict(T=1.0, dt=1e-2, cells=0), "cells"),
    (dict(T=1.0, dt=1e-2, cells=10, torque=lambda t: np.nan), "torque"),
    (dict(T=1.0, dt=1e-2, cells=10, torque="high"), "torque"),
    (dict(T=1.0, dt=1e-2, cells=10, scheme="rk4"), "scheme"),
    (dict(T=1.0, dt=1e-2, cells=10, store_fields=[5.0]), "store_fields"),
    (dict(T=1.0, dt=1e-2, cells=10, stick_tol=-1.0), "stick_tol"),
    (dict(T=1.0, dt=1e-2, cells=10, bogus=1), "unknown"),
])
def test_bad_arguments_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        drill.simulate(paper_case(), **kw)


def test_plotting_draws_the_result_arrays():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from drill.plotting import simulation as plotting
    r = drill.simulate(paper_case(), torque=lambda t: -min(t, 1.0), T=3.0, dt=1e-2, cells=20, store_fields=5)
    fig = plotting.plot_outputs(r)
    np.testing.assert_array_equal(fig.axes[0].lines[0].get_ydata(), r.y)
    np.testing.assert_array_equal(fig.axes[1].lines[0].get_ydata(), r.u)
    fig2 = plotting.plot_energy(r)
    np.testing.assert_array_equal(fig2.axes[0].lines[2].get_ydata(), r.energy.dissipated_friction)
    fig3 = plotting.plot_field(r, "tau")
    assert len(fig3.axes) == 2
    with pytest.raises(ValueError, match="closed-loop"):
        plotting.plot_closed_loop(r)
    with pytest.raises(ValueError, match="which"):
        plotting.plot_field(r, "phi")
    plt.close("all")


def test_strong_and_generalised_solutions_converge():
    """Thm 3.4 (a) smooth compatible data and (b) rough L² data (discontinuous v0 and τ0):
    both converge to the characteristics solution as Δt = Δξ/5 → 0; the rough case at a lower
    observed order (measured ≈ 1 vs ≈ 0.4 in sup_t |y − y_exact|)."""
    if not hasattr(drill, "characteristics"):
        pytest.skip("drill.numerics.characteristics not available")
    tq = lambda t: -min(t, 1.0)
    smooth = DrillString(1, 1, 1, 1, 1, Coulomb(0.5, 0.1), initial_velocity=lambda x: 0.5 * np.sin(np.pi * x / 2) ** 2,
                         initial_bit_velocity=0.5)
    rough = DrillString(1, 1, 1, 1, 1, Coulomb(0.5, 0.1), initial_velocity=lambda x: np.where(x < 0.5, 1.0, 0.0),
                        initial_strain=lambda x: np.where(np.abs(x - 0.3) < 0.1, 1.0, 0.0), initial_bit_velocity=0.0)
    orders = {}
    for name, m in (("smooth", smooth), ("rough", rough)):
        rc = drill.numerics.characteristics.simulate(m, torque=tq, T=4.0, dt=5e-5)
        errs = []
        for cells in (50, 100, 200):
            r = drill.simulate(m, torque=tq, T=4.0, dt=0.2 / cells, cells=cells)
            errs.append(np.max(np.abs(r.y - np.interp(r.t, rc.t, rc.y))))
        errs = np.array(errs)
        orders[name] = np.log2(errs[:-1] / errs[1:])
        print(f"{name}: sup errors {errs}, observed orders {orders[name]}")
        assert np.all(np.diff(errs) < 0)
    assert np.all(orders["smooth"] > 0.85)
    assert np.all((orders["rough"] > 0.2) & (orders["rough"] < 0.8))
