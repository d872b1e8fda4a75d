"""The one run pipeline (drill.numerics.pipeline, issue 26): every entry point takes the same inputs
(drill.numerics.inputs), refuses the same bad input through monotone.numbers, runs the step check
and the budget before allocating (also in the closed loop with the default cells), builds the
plant from the options it declares, and runs the loop with one BLAS thread."""
import math
import warnings

import numpy as np
import pytest

import drill
import drill.characteristics as ch
from drill.cli import main
from drill.control.closed_loop import simulate_closed_loop
from drill.controllers import PI, SoftTorque, ZTorque
from drill.model.friction import Coulomb
from drill.numerics import layered, pipeline
from drill.numerics.inputs import field_indices, history, torque_input
from drill.numerics.plant import SOLVERS, Plant, PlantOptionWarning, register_solver
from drill.numerics.timegrid import TimeGrid
from monotone.numbers import integer, real_number


def string(**kw):
    args = dict(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0, bit_friction=Coulomb(0.5))
    args.update(kw)
    return drill.DrillString(**args)


class Rigid(Plant):
    """The string as one rigid body of inertia M (the option ``inertia``): M y' ∈ −u − F_e(y), z = y,
    by implicit Euler (one resolvent of F_e per step), u = κ z + v implicit in z."""

    name = "rigid"
    options = ("inertia",)
    seen_threads: list = []

    def __init__(self, model, grid, *, impedance=0.0, inertia=1.0):
        super().__init__(model, grid, impedance=impedance)
        self.M = real_number("inertia", inertia, cond="> 0")
        self.res = model.bit_friction.scalar_resolver()
        self.y = float(model.initial_bit_velocity)
        self.e = (0.0, 0.0, 0.0)

    def start(self, v0):
        from threadpoolctl import threadpool_info

        Rigid.seen_threads = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
        self.k = 0
        return self.y, self.y, self.kappa * self.y + v0

    def _step_impl(self, k, v):
        m, y0 = self.M / self.h, self.y
        a = m + self.kappa
        self.y = self.res((m * y0 - v) / a, 1.0 / a)
        u = self.kappa * self.y + v
        f = m * (y0 - self.y) - u                    # the friction value the step selected
        self.e = (0.5 * self.M * self.y ** 2, -self.h * u * self.y, self.h * self.y * f)
        return self.y, self.y, u

    def step_energy(self):
        return (*self.e, 0) if self.k > 0 else (0.5 * self.M * self.y ** 2, 0.0, 0.0, 0)


# -- one home for numbers -------------------------------------------------------------------------
BAD_TORQUES = ["-0.5", True, np.True_, 1 + 2j, np.zeros(11) + 1j, lambda t: "2", lambda t: float("nan"), None]


@pytest.mark.parametrize("i", range(len(BAD_TORQUES) - 1))
def test_every_entry_point_refuses_the_same_torque(i):
    """drill.simulate, drill.characteristics.simulate and drill.numerics.layered.simulate read the
    torque in one place: a string, a bool, a complex number or array, a callable returning a string
    or NaN is a ValueError naming the torque, on each of them."""
    m, tq = string(), BAD_TORQUES[i]
    calls = [lambda: drill.simulate(m, torque=tq, T=0.1, dt=0.01, cells=10),
             lambda: ch.simulate(m, torque=tq, T=0.1, dt=0.01),
             lambda: layered.simulate(m, tq, T=0.1, dt=0.01)]
    msgs = []
    for call in calls:
        with pytest.raises(ValueError, match="torque") as exc:
            call()
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1] == msgs[2]


def test_the_input_forms_agree_on_every_plant():
    """A torque given as samples on the grid is the callable it samples (same results bit for bit);
    store_fields=numpy.True_ is True (every sample), not a time."""
    m = string()
    g = TimeGrid(2.0, 0.01)
    fn = lambda t: -min(t, 1.0)
    samples = np.array([fn(t) for t in g.t])
    for solver, kw in (("fast", dict(cells=20)), ("characteristics", {}), ("layered", {})):
        a = drill.simulate(m, torque=fn, T=2.0, dt=0.01, solver=solver, **kw)
        b = drill.simulate(m, torque=samples, T=2.0, dt=0.01, solver=solver, **kw)
        np.testing.assert_array_equal(a.y, b.y)
        np.testing.assert_array_equal(a.u, b.u)
    assert np.array_equal(field_indices(np.True_, g.t), np.arange(g.n + 1))
    assert field_indices(np.False_, g.t) is None
    r = drill.simulate(m, torque=fn, T=0.1, dt=0.01, cells=10, store_fields=np.True_)
    assert r.fields["tau"].shape == (11, 10)
    with pytest.raises(ValueError, match="torque given as an array must have one sample per time step"):
        torque_input(samples[:-1], g)
    with pytest.raises(ValueError, match=r"y_hist\(-0\.5\) must be a finite number"):
        history(lambda s: "1", 0.0)(-0.5)


def test_controller_parameters_are_strict_numbers():
    with pytest.raises(ValueError, match="kp must be a finite number, got True"):
        PI(target=1.0, kp=True, ki="0.5")
    with pytest.raises(ValueError, match="ki must be a finite number, got '0.5'"):
        PI(target=1.0, kp=1.0, ki="0.5")
    with pytest.raises(ValueError, match="target must be a finite number, got '5'"):
        PI(target="5", kp=1.0, ki=1.0)
    with pytest.raises(ValueError, match="kp must be finite and >= 0"):
        PI(target=1.0, kp=-1.0, ki=1.0)
    with pytest.raises(ValueError, match="reflection must be a finite number"):
        SoftTorque(1.0, reflection="0.5")
    with pytest.raises(ValueError, match="impedance must be a finite number"):
        ZTorque(1.0, 0.1, impedance="3")
    with pytest.raises(ValueError, match="allow_nonuniform must be true or false, got 'no'"):
        drill.FunnelController(drill.Funnel(8.0, 1.0, 0.1), 1.0, 1.0, allow_nonuniform="no")
    assert PI(1.0, np.float64(2.0), 3).kp == 2.0
    with pytest.raises(ValueError, match="cells must be an integer >= 1, got 3.0"):
        integer("cells", 3.0, cond=">= 1")
    assert integer("cells", np.int64(3), cond=">= 1") == 3


# -- the checks of every run -------------------------------------------------------------------------
def test_closed_loop_with_default_cells_runs_the_step_check_and_the_budget(monkeypatch):
    """With cells=None the closed loop's PDE plant takes ceil(ℓ/0.02) cells; the step check and the
    budget run for them (they were skipped)."""
    stiff = string(shear_modulus=1e12)       # c = 1e6: (c·dt/Δξ)² = 2.5e13 > 1e12 at dt = 0.1, Δξ = 0.02
    with pytest.raises(ValueError, match="numerically singular"):
        simulate_closed_loop(stiff, PI(1.0, 1.0, 1.0), T=1.0, dt=0.1)
    with pytest.raises(ValueError, match="numerically singular"):
        drill.simulate(stiff, controller=PI(1.0, 1.0, 1.0), T=1.0, dt=0.1)
    monkeypatch.setenv("DRILL_MAX_WORK", "1000")      # 50 cells × 100 steps = 5000 cell-steps
    for solver in ("pde", "layered"):
        with pytest.raises(ValueError, match="DRILL_MAX_WORK"):
            simulate_closed_loop(string(), PI(1.0, 1.0, 1.0), T=1.0, dt=0.01, solver=solver)
    monkeypatch.delenv("DRILL_MAX_WORK")
    assert simulate_closed_loop(string(), PI(1.0, 1.0, 1.0), T=1.0, dt=0.01).params["cells"] == 50


@pytest.mark.parametrize("solver, kw", [("fast", dict(cells=10)), ("characteristics", {}), ("layered", {}),
                                        ("characteristics-closed", {})])
def test_the_budget_refuses_before_the_time_grid_is_allocated(solver, kw, monkeypatch):
    """4e7 steps under a 20 MB budget: refused from the sizes alone (a time grid is never built)."""

    class NoGrid(TimeGrid):
        def __init__(self, *a, **k):
            raise AssertionError("the time grid was allocated before the budget check")

    monkeypatch.setattr(pipeline, "TimeGrid", NoGrid)
    monkeypatch.setenv("DRILL_MAX_MEMORY", "20M")
    m = string()
    with pytest.raises(ValueError, match="DRILL_MAX_MEMORY"):
        if solver == "characteristics-closed":
            drill.simulate(m, controller=PI(1.0, 1.0, 1.0), T=40.0, dt=1e-6, solver="characteristics")
        else:
            drill.simulate(m, torque=-1.0, T=40.0, dt=1e-6, solver=solver, **kw)


# -- plants from their options ------------------------------------------------------------------------
def test_a_registered_plant_receives_its_options(monkeypatch):
    """A user's plant declares its options and gets them through drill.simulate: the rigid string
    under a constant torque −u0 > μ slides with y(t) = (u0 − μ) t / M exactly (implicit Euler is
    exact on a linear motion), and M is the option given; its energy balance closes."""
    monkeypatch.setitem(SOLVERS, "rigid", (Rigid, {}))
    m = string()
    for M in (2.0, 4.0):
        r = drill.simulate(m, torque=-1.5, T=1.0, dt=0.01, solver="rigid", inertia=M)
        np.testing.assert_allclose(r.y, (1.5 - 0.5) * r.t / M, rtol=0, atol=1e-13)
        assert r.params["plant"] == "Rigid" and r.params["solver"] == "rigid" and r.params["cells"] is None
        assert np.max(np.abs(r.energy.residual())) < 1e-13 and np.all(r.energy.numerical_dissipation >= 0)
    stuck = drill.simulate(m, torque=-0.4, T=1.0, dt=0.01, solver=Rigid, inertia=1.0)   # |u| < μ: sticks
    assert np.all(stuck.y == 0.0)
    with pytest.raises(ValueError, match="inertia must be finite and > 0"):
        drill.simulate(m, torque=-1.5, T=1.0, dt=0.01, solver="rigid", inertia=-1.0)
    with pytest.warns(PlantOptionWarning, match="the Rigid plant takes no option cells"):
        drill.simulate(m, torque=-1.5, T=0.1, dt=0.01, solver="rigid", cells=10)
    register_solver("rigid2", Rigid, inertia=3.0)              # fixed options of the registry entry
    try:
        r = drill.simulate(m, torque=-1.5, T=1.0, dt=0.01, solver="rigid2")
        np.testing.assert_allclose(r.y, r.t / 3.0, rtol=0, atol=1e-13)
    finally:
        SOLVERS.pop("rigid2")


def test_options_a_plant_does_not_take_warn_and_unknown_names_are_refused():
    m = string()
    with pytest.warns(PlantOptionWarning, match="CharacteristicsPlant plant takes no option cells"):
        drill.simulate(m, torque=-1.0, T=0.5, dt=0.01, cells=10, solver="characteristics")
    with pytest.raises(ValueError, match=r"unknown arguments \['cels'\]"):
        drill.simulate(m, torque=-1.0, T=0.5, dt=0.01, cels=10)
    with pytest.raises(ValueError, match="cells must be None for the layered solver"):
        drill.simulate(m, torque=-1.0, T=0.5, dt=0.01, cells=10, solver="layered")
    with warnings.catch_warnings():
        warnings.simplefilter("error")                        # the declared options: no warning
        drill.simulate(m, torque=-1.0, T=0.5, dt=0.01, solver="characteristics", scheme="euler")
        drill.simulate(m, torque=-1.0, T=0.5, dt=0.01, cells=10, scheme="theta", theta=0.6)


def test_one_blas_thread_inside_a_run_and_restored_after():
    from threadpoolctl import threadpool_info

    before = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    drill.simulate(string(), torque=-1.5, T=0.1, dt=0.01, solver=Rigid)
    assert Rigid.seen_threads and set(Rigid.seen_threads) == {1}
    assert [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"] == before


# -- the aliases are the pipeline ---------------------------------------------------------------------
def test_the_other_simulate_functions_are_aliases_of_drill_simulate():
    m = string(distributed_friction=None)
    fn = lambda t: -min(t, 1.0)
    a, b = ch.simulate(m, torque=fn, T=3.0, dt=0.01), drill.simulate(m, torque=fn, T=3.0, dt=0.01, solver="characteristics")
    np.testing.assert_array_equal(a.y, b.y)
    assert set(a.params) == set(b.params) and a.params["located_events"] == b.params["located_events"]
    c, d = layered.simulate(m, fn, T=3.0, dt=0.01), drill.simulate(m, torque=fn, T=3.0, dt=0.01, solver="layered")
    np.testing.assert_array_equal(c.y, d.y)
    assert c.params["cells"] == d.params["layered_cells"] and d.params["cells"] == sum(c.params["cells"])
    ctrl = PI(1.0, 1.0, 1.0)
    e = simulate_closed_loop(m, ctrl, T=3.0, dt=0.01, cells=20)
    f = drill.simulate(m, controller=ctrl, T=3.0, dt=0.01, cells=20, solver="pde")
    np.testing.assert_array_equal(e.y, f.y)
    assert set(e.params) == set(f.params) and e.params["controller"] == f.params["controller"]


# -- the sweep's --set paths --------------------------------------------------------------------------
@pytest.mark.parametrize("config, key, words", [
    ("open_loop_coulomb.toml", "model.sections[3].density=1,2", "is not a list of the config"),
    ("open_loop_coulomb.toml", "model.sections[x].length=1", "must be a non-negative integer, got 'x'"),
    ("convergence_variable_coefficients.toml", "model.sections[7].density=1,2", "index 7 is beyond the list"),
])
def test_sweep_set_on_a_list_the_config_lacks_is_bad_input(config, key, words, tmp_path, capsys):
    import pathlib

    cfg = pathlib.Path(__file__).resolve().parents[2] / "experiments" / "configs" / config
    rc = main(["sweep", str(cfg), "--set", key, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and words in err and "Traceback" not in err and not (tmp_path / "o").exists()


def test_a_dt_dividing_the_delay_on_a_horizon_it_does_not_divide_warns():
    """dt = ω/10 with T = 1.05: the step T/n = 0.0954... no longer divides ω, so the delayed values
    are interpolated; that is said, and the grid reports it (exact_delay False)."""
    with pytest.warns(UserWarning, match="divides ω = 1, but T = 1.05 is not a multiple of it"):
        g = TimeGrid(1.05, 0.1, omega=1.0, dt_above_T="one step")
    assert not g.exact_delay and g.h < 0.1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert TimeGrid(1.0, 0.1, omega=1.0).exact_delay           # T a multiple of dt: exact, silent
        assert not TimeGrid(0.9, 0.3, omega=1.0).exact_delay       # dt does not divide ω: nothing lost


@pytest.mark.parametrize("key, env, words", [
    ("numerics.dt=1e-3,1e-9", None, "steps is too many"),
    ("numerics.dt=1e-3,1e-5", "1M", "DRILL_MAX_MEMORY"),
    ("numerics.solver=fast,rigid-unknown", None, "numerics.solver = 'rigid-unknown' is not one of"),
])
def test_sweep_cases_are_checked_by_the_pipeline_before_any_runs(key, env, words, tmp_path, capsys, monkeypatch):
    """Every case of a sweep goes through drill.numerics.pipeline.check (sizes, step check, budget,
    the plant and its options) before the first case runs: a bad case is bad input (exit 2), no
    sweep.csv is started."""
    import pathlib

    if env:
        monkeypatch.setenv("DRILL_MAX_MEMORY", env)
    cfg = pathlib.Path(__file__).resolve().parents[2] / "experiments" / "configs" / "open_loop_coulomb.toml"
    rc = main(["sweep", str(cfg), "--set", key, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and words in err and "Traceback" not in err and not (tmp_path / "o").exists()
    plan = pipeline.check(string(), torque=-1.0, T=1.0, dt=1e-3, cells=20)
    assert plan.steps == 1000 and plan.cells == 20 and plan.work == 20 * 1000 and plan.plant.__name__ == "PDEPlant"


def test_a_config_for_a_plant_without_cells_runs_without_cells(tmp_path, capsys):
    """numerics.cells is required by the staggered PDE grid only (read from the plant registry):
    solver = "layered" runs from TOML (the layered run equals drill.simulate's); without a solver
    the missing cells are bad input."""
    body = ("[model]\nlength = 1.0\ndensity = 1.0\nshear_modulus = 1.0\nbit_inertia = 1.0\nGamma = 1.0\n"
            "[model.bit_friction]\nlaw = \"coulomb\"\nlevel = 0.5\n[torque]\nform = \"constant\"\nvalue = -1.0\n"
            "[numerics]\nT = 2.0\ndt = 0.01\n")
    lay, pde = tmp_path / "layered.toml", tmp_path / "pde.toml"
    lay.write_text(body + "solver = \"layered\"\n")
    pde.write_text(body)
    assert main(["simulate", str(lay), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    with np.load(tmp_path / "o" / "result.npz") as f:
        y = f["y"]
    np.testing.assert_array_equal(y, drill.simulate(string(), torque=-1.0, T=2.0, dt=0.01, solver="layered").y)
    capsys.readouterr()
    assert main(["simulate", str(pde), "--out", str(tmp_path / "p"), "--no-plots"]) == 2
    assert "missing key numerics.cells" in capsys.readouterr().err


def test_a_section_whose_polar_moment_overflows_is_bad_input():
    """outer_diameter = 1e100: I_p = π D⁴/32 overflows a float; a ValueError naming it, not an
    OverflowError from the config reader (issue 28)."""
    from drill.studies.config import parse_config

    d = {"model": {"bit_inertia": 1.0, "Gamma": 1.0, "bit_friction": {"law": "coulomb", "level": 0.5},
                   "sections": [{"length": 1.0, "outer_diameter": 1e100}]},
         "torque": {"form": "constant", "value": -1.0}, "numerics": {"T": 1.0, "dt": 0.01, "cells": 10}}
    with pytest.raises(ValueError, match="outer_diameter = 1e\\+100 is too large"):
        parse_config(d).build_model()
    p = Rigid(string(), TimeGrid(0.1, 0.01))
    p.start(0.0)
    with pytest.raises(ValueError, match="the top input v at t = 0.01 must be a finite number, got '1'"):
        p.step(1, "1")
