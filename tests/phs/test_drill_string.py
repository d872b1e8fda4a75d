"""Example A: the drill string through monotone.phs agrees with drill's own stepper
(drill.numerics.stepper.Stepper, and drill.simulate(solver="pde")) to 1e-12 per step on a uniform
and a sectioned string (with the top drive's inertia, distributed friction varying along the
string and a Coulomb bit that sticks), for implicit Euler and θ = ½."""
import numpy as np
import pytest

import drill
from drill.model.drill_string import DrillString, Section
from drill.numerics.grid import StaggeredGrid
from drill.numerics.stepper import Stepper
from monotone import Coulomb, Partition
from monotone.phs import PHSStepper, StaggeredPHS
from monotone.phs.examples.drill_string import drill_string

BIT = Coulomb(0.4, 0.05)


def uniform():
    return DrillString(1.0, 2.0, 3.0, 0.5, 1.5, BIT), None, None


def sectioned():
    secs = [Section(0.5, 2.0, 3.0), Section(0.3, 4.0, 5.0), Section(0.2, 3.0, 8.0)]
    # varying along the string, four law objects (the banded engine evaluates one call per law object)
    laws = [Coulomb(0.02 * (1.0 + 0.25 * i), 0.05 * (1 + i % 2)) for i in range(4)]
    fd = lambda x: laws[min(int(4 * x), 3)]
    ds = DrillString.from_sections(secs, 0.5, 1.5, BIT, distributed_friction=fd, top_inertia=0.05)
    return ds, fd, np.cumsum([0.0] + [s.length for s in secs])


def as_phs(ds, fd, bps):
    return drill_string(ds.length, ds.density, ds.shear_modulus, ds.bit_inertia, ds.Gamma, ds.bit_friction, fd,
                        top_inertia=ds.top_inertia, breakpoints=bps)


def torque(t):
    return -1.2 * np.sin(2.0 * t) * (t < 4.0)


@pytest.mark.parametrize("make", [uniform, sectioned])
@pytest.mark.parametrize("scheme, theta", [("euler", 1.0), ("theta", 0.5)])
def test_each_step_agrees_with_drills_stepper(make, scheme, theta):
    ds, fd, bps = make()
    N, h = 30, 0.01
    g = StaggeredGrid(ds, N)
    d = StaggeredPHS(as_phs(ds, fd, bps), N)
    # the same grid entry for entry
    assert np.array_equal(d.xi, g.xi_nodes)
    assert np.allclose(d.A_Q, g.dxi / g.G_c, rtol=1e-14, atol=0)
    assert np.allclose(d.A_P, np.concatenate([g.rho_n * g.dual, [g.J / g.Gamma]]), rtol=1e-14, atol=0)
    # both solve the step inclusion to rounding: drill's rows test at 1e-15·(1 + max|b_j|/H_jj) (its
    # floor 1 a velocity: the bit's velocities here are below 1), monotone.phs's units-free one at
    # 1e-14·max(max|b_j|/H_jj, max|y_start|) (drill at 1e-14 left 2.6e-12 between them, the sectioned string)
    st, ps = Stepper(g, scheme=scheme, theta=theta, newton_tol=1e-15), PHSStepper(d, theta, tol=1e-14)
    s = st.initial_state()
    worst, stuck = 0.0, 0
    for k in range(1, 500):
        s_new = st.step(s, k * h, torque(k * h))
        y_old = np.concatenate([g.G_c * s.x[:N], s.v])
        y_new = np.concatenate([g.G_c * s_new.x[:N], s_new.v])
        y, f, _ = ps.step(y_old, torque((k - 1) * h), torque(k * h), h)
        worst = max(worst, np.abs(y - y_new).max() / np.abs(y_new).max())
        stuck += abs(s_new.v[-1]) == 0.0 and abs(y[-1]) == 0.0
        s = s_new
    assert worst <= 1e-12
    assert stuck > 50        # the bit sticks (exactly, in both) for a good part of the run


@pytest.mark.parametrize("make", [uniform, sectioned])
def test_trajectory_agrees_with_drill_simulate(make):
    ds, fd, bps = make()
    N, h, T = 40, 0.01, 6.0
    res = drill.simulate(ds, torque, T=T, dt=h, cells=N, solver="pde")
    d = StaggeredPHS(as_phs(ds, fd, bps), N)
    tr = PHSStepper(d, 1.0, tol=1e-14).simulate(torque, np.zeros(d.dim), res.t)
    y = tr.values[:, -1]           # the bit velocity is the last flow entry
    z = tr.values[:, d.nQ]         # the top velocity
    assert np.abs(y - res.y).max() <= 1e-10 * np.abs(res.y).max()
    assert np.abs(z - res.z).max() <= 1e-10 * np.abs(res.z).max()
    assert tr.balance_residual.max() <= 1e-12
