"""The implicit step beside a non-monotone bit with set-valued friction along the string (issue 25
item 3): the banded inclusion's active-set step (monotone.solvers.banded.activeset: the bit solved
by its scalar resolvent inside one elimination, the stick/slip pattern of the last step as the
guess) against the semismooth Newton path of the same stepper, the iteration counts per step as a
run records them, and the layered plant's message for a non-finite input of the bit's resolvent."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import drill
from drill.model.drill_string import DrillString
from drill.model.friction import Coulomb, LinearDrop, Stribeck
from drill.numerics.grid import StaggeredGrid
from drill.numerics.stepper import Stepper


def string(bit, fd, L=1.0, rho=1.0, G=1.0, J=1.0, Gamma=1.0):
    return DrillString(L, rho, G, J, Gamma, bit, distributed_friction=fd,
                       initial_velocity=lambda x: np.cos(6 * np.pi * x / L), initial_bit_velocity=1.0)


CASES = {
    "Stribeck bit, Coulomb": (string(Stribeck(0.6, 0.35, 0.3, 0.02), Coulomb(0.3, 0.005)), 1.0),
    "LinearDrop bit, Coulomb along the string": (string(LinearDrop(0.6, 0.35, 0.3, 0.02),
                                                        lambda x: Coulomb(0.2 + 0.2 * x, 0.005 * x)), 1.0),
    "Coulomb bit, Coulomb": (string(Coulomb(0.5, 0.1), Coulomb(0.2)), 1.0),
    # other units: a 1000 m string, torques of order 1e3 (the same dimensionless problem, rescaled)
    "physical units": (string(Stribeck(600.0, 350.0, 0.3, 20.0), lambda x: Coulomb(300.0 * (1 + x / 2000.0), 5.0),
                              L=1000.0, rho=2.0, G=2e6, J=50.0, Gamma=1.0), 1e3),
}


@pytest.mark.parametrize("name", list(CASES))
def test_active_set_step_equals_the_newton_path(name):
    """From the same state at every step, the two paths of Stepper.step agree to 1e-12 (relative to
    the velocity scale), the Newton path at a tight tolerance (at its default 1e-12 it is the
    less accurate one: measured 4e-12 apart from itself at 1e-15, the active-set step 0)."""
    m, torque = CASES[name]
    g = StaggeredGrid(m, 300)
    a, b = Stepper(g), Stepper(g, newton_tol=1e-15)
    b.friction.active_set = False
    s = a.initial_state(u0=0.0)
    h = 1e-3
    vs = 1.0
    for k in range(1, 301):
        u = -torque * min(k * h / 0.2, 1.0)
        sa, sb = a.step(s, s.t + h, u), b.step(s, s.t + h, u)
        vs = max(vs, float(np.max(np.abs(sb.v))))
        np.testing.assert_allclose(sa.v, sb.v, rtol=0, atol=1e-12 * vs)
        # the friction selected (bit torque, node forces: f ∈ F(v)), from which the energies come
        fs = torque * (1.0 + abs(sb.fe))
        assert abs(sa.fe - sb.fe) <= 1e-11 * fs
        np.testing.assert_allclose(sa.fd, sb.fd, rtol=0, atol=1e-11 * fs)
        s = sa
    assert a.newton_counts["fallback_steps"] == 0


def test_iteration_counts_per_step_are_the_solvers():
    """The lean loop's per-step counts (a run's params: median and max per step) are the banded
    solver's work: its eliminations plus the exact solves of its local passes, summed over the run."""
    m, _ = CASES["Stribeck bit, Coulomb"]
    st = Stepper(StaggeredGrid(m, 2000))
    loop = st.compile(1e-3)
    loop.reset(st.initial_state(u0=0.0))
    for k in range(1, 401):
        loop.step(k * 1e-3, -min(k * 1e-3, 1.0))
    its = np.array(loop.step_iterations)
    c = st.newton_counts
    assert its.size == 400 and its.sum() == c["global"] + c["window"] and np.all(its >= 1)
    stats = loop.iteration_stats()
    assert stats["newton_iterations"] == its.sum()
    assert stats["newton_iterations_median"] == np.median(its) and stats["newton_iterations_max"] == its.max()
    r = drill.simulate(m, torque=lambda t: -min(t, 1.0), T=0.2, dt=1e-3, cells=500)
    assert r.params["newton_iterations_max"] >= r.params["newton_iterations_median"] >= 1
    assert r.params["newton_iterations"] >= r.t.size - 1


def test_layered_plant_names_a_non_finite_input_of_the_bit_resolvent():
    """A NaN reaching a LinearDrop bit in the compiled layered loop was reported as "the Stribeck
    resolvent did not converge"; it is a NonFiniteError naming the bit law's resolvent input."""
    from drill.numerics import layered_kernels as lk
    from drill.numerics.layered import LayeredPlant, LayeredString

    secs = [drill.Section(1.0, 1.0, 1.0), drill.Section(0.5 * math.sqrt(2.0), 2.0, 4.0)]
    m = drill.DrillString.from_sections(secs, bit_inertia=0.5, Gamma=1.0, bit_friction=LinearDrop(0.5, 0.3, 0.2, 0.05),
                                        distributed_friction=Coulomb(0.05, 0.02))
    a = LayeredString(m, 0.01)
    a.step(0.0)
    a.M[-2] = math.nan                      # the wave arriving at the bit next step
    n = 5
    out = tuple(np.zeros(n + 1) for _ in range(6))
    status, k = a.run_compiled(n, 0.0, np.zeros(n + 1), out)
    assert status == lk.STATUS_BIT_INPUT and k == 1
    plant = object.__new__(LayeredPlant)
    plant.model = m
    exc = plant._kernel_failure(status, k, 0.01)
    assert isinstance(exc, drill.errors.NonFiniteError)
    msg = str(exc)
    assert "not finite" in msg and "LinearDrop" in msg and "bit" in msg and "did not converge" not in msg


@pytest.mark.parametrize("case", ["stribeck", "si"])
def test_local_passes_by_active_set_equal_the_chain_passes(case, monkeypatch):
    """The local passes solved by the active-set step on the window (activeset.local_solve) and the
    windows of the start pattern (PRE_WINDOWS) against the chain method alone after the first
    elimination (the path before them): the same velocities to 1e-12 over 300 steps of the bench's
    Stribeck string and of Well B in SI units at 1500 cells (both solve each window problem exactly),
    every step certified; the SI run uses local passes (their count > 0)."""
    import monotone.solvers.banded.activeset as AS
    from drill.bench.banded_figures import _LoopRun

    def run():
        r = _LoopRun(True, 1500, 300, 1e-3, record=True, case=case)
        r.advance(300)
        return np.array(r.vs), r.st.newton_counts

    v_new, cnt = run()
    monkeypatch.setattr(AS, "LOCAL_ELIMINATIONS", 0)
    monkeypatch.setattr(AS, "PRE_WINDOWS", False)
    v_old, _ = run()
    assert cnt["fallback_steps"] == 0
    if case == "si":
        assert cnt["rounds"] > 0
    np.testing.assert_allclose(v_new, v_old, rtol=0, atol=1e-12 * np.max(np.abs(v_old)))
