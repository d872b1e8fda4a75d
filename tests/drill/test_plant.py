"""The one integrator interface (drill.numerics.plant), the one solver registry and the one time grid
(drill.numerics.timegrid): every entry point resolves its solver names and validates its (T, dt) there."""
import numpy as np
import pytest

import drill
from drill.numerics import characteristics as ch
from drill.model.friction import Coulomb
from drill.numerics.grid import StaggeredGrid
from drill.numerics.plant import SOLVERS, PDEPlant, Plant, plant_class, run_open_loop
from drill.numerics.stepper import Stepper
from drill.numerics.timegrid import TimeGrid
from monotone.evolution import Partition


def string(**kw):
    args = dict(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0, bit_friction=Coulomb(0.5, 0.1))
    args.update(kw)
    return drill.DrillString(**args)


def test_time_grid_is_a_partition_with_the_ceil_rule_and_the_delay():
    g = TimeGrid(1.0, 0.3)
    assert isinstance(g, Partition) and g.n == 4 and g.h == pytest.approx(0.25) and g.t[-1] == 1.0
    assert np.all(np.diff(g.t) <= 0.3) and g.delay is None and not g.exact_delay
    d = TimeGrid(2.0, 0.01, omega=1.0, delays="exact")
    assert d.delay.exact and d.delay.steps == 100
    assert not TimeGrid(0.3, 0.03, omega=1.0).exact_delay          # ω/h = 33.3: interpolated
    assert TimeGrid(0.1, 0.3, omega=1.0, dt_above_T="one step").n == 1
    assert TimeGrid.step_count(1.0, 0.25, rule="exact")[2] == 4
    with pytest.raises(ValueError, match="dt must be <= T"):
        TimeGrid(0.1, 0.3)
    with pytest.raises(ValueError, match="dt must be <= ω"):
        TimeGrid(4.0, 2.0, omega=1.0)
    with pytest.raises(ValueError, match="delays='exact' needs a time step that divides ω"):
        TimeGrid(0.3, 0.03, omega=1.0, delays="exact")
    with pytest.raises(ValueError, match=r"steps is too many \(limit 5e7\): dt must be >= T/5e7"):
        TimeGrid(1.0, 1e-9)
    with pytest.raises(ValueError, match="integer multiple"):
        TimeGrid.step_count(1.0, 0.3, rule="exact")
    with pytest.raises(ValueError, match="T must be a number"):
        TimeGrid("ten", 0.1)


def test_every_solver_name_resolves_and_an_unknown_one_lists_them():
    for name in ("fast", "pde", "clarabel", "monotone", "characteristics"):
        cls, _ = plant_class(name)
        assert issubclass(cls, Plant) and name in SOLVERS
    with pytest.raises(ValueError, match=r"solver must be one of 'fast', 'pde', 'clarabel', 'monotone', "
                                         r"'characteristics'.*got 'rk4'"):
        plant_class("rk4")
    with pytest.raises(ValueError, match="solver must be one of"):
        drill.simulate(string(), torque=-1.0, T=0.1, dt=0.01, cells=4, solver="rk4")


def test_open_loop_characteristics_equals_the_characteristics_module():
    """drill.simulate(solver="characteristics") and drill.numerics.characteristics.simulate are one driver
    with one plant: the same samples."""
    m = string()
    a = drill.simulate(m, torque=lambda t: -min(t, 1.0), T=3.0, dt=0.01, cells=4, solver="characteristics")
    b = ch.simulate(m, torque=lambda t: -min(t, 1.0), T=3.0, dt=0.01)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.z, b.z)
    assert np.max(np.abs(a.y)) > 0.1 and np.any(a.y == 0.0)       # slides and sticks
    np.testing.assert_allclose(a.energy.stored, b.energy.stored, rtol=0, atol=1e-15)


def test_a_user_plant_class_is_accepted_and_follows_the_contract():
    """A Plant subclass passed as solver= runs through the same driver (as solve_ivp accepts a
    user OdeSolver); step() checks that the plant was started and that the input is finite."""

    class Recorder(PDEPlant):
        name = "recorder"
        calls = 0

        def _step_impl(self, k, v):
            Recorder.calls += 1
            return super()._step_impl(k, v)

    m = string()
    r = drill.simulate(m, torque=-1.0, T=0.2, dt=0.01, cells=8, solver=Recorder, scheme="theta")
    ref = drill.simulate(m, torque=-1.0, T=0.2, dt=0.01, cells=8, solver="clarabel", scheme="theta")
    # "fast" runs the compiled loop, not _step_impl: a subclass via step() gives the same samples
    np.testing.assert_allclose(r.y, ref.y, rtol=0, atol=1e-7)
    assert Recorder.calls == 0 and r.params["loop"] == "lean"
    p = Recorder(m, TimeGrid(0.2, 0.01), cells=8, step_solver="clarabel")
    with pytest.raises(ValueError, match="start"):
        p.step(1, 0.0)
    p.start(-1.0)
    with pytest.raises(ValueError, match="top input v .* must be finite"):
        p.step(1, float("nan"))
    y, z, u = p.step(1, -1.0)
    assert Recorder.calls == 1 and p.k == 1 and u == -1.0


def test_compiled_stepper_is_the_lean_loop_of_its_own_factorisation():
    st = Stepper(StaggeredGrid(string(distributed_friction=Coulomb(0.05)), 30), scheme="theta")
    loop = st.compile(1e-2, impedance=0.5)
    assert loop.F is st.factor(1e-2, 0.5)
    s = st.initial_state(u0=-1.0, impedance=0.5)
    loop.reset(s)
    for k in range(1, 40):
        s = st.step(s, k * 1e-2, -1.0, impedance=0.5)
        y, z, u = loop.step(k * 1e-2, -1.0)
        assert abs(y - s.y) <= 1e-13 and abs(z - s.z) <= 1e-13
    assert np.max(np.abs(s.v)) > 0.05


def test_run_open_loop_records_energy_balance_of_the_pde_plant():
    m = string()
    plant = PDEPlant(m, TimeGrid(0.5, 0.01), cells=10, step_solver="clarabel")
    run = run_open_loop(plant, lambda t: -1.0)
    e = run.energy
    # implicit Euler dissipates: supplied − friction − Δstored = numerical dissipation >= 0
    assert np.all(e.numerical_dissipation >= -1e-12) and e.supplied[-1] > 0
