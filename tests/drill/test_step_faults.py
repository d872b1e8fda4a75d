"""Faults in the time loops are reported where they happen (issue 8, stepper side): a non-finite
value at the step where it first appears, with the time and the state component; a failed step
solve (Newton, fixed point, ADMM, clarabel) with the step time, the status and the residual."""
import math

import numpy as np
import pytest

import drill
from drill.model.friction import ArctanFriction, Coulomb, PaperBitFriction, RegularisedCoulomb
from drill.numerics.grid import StaggeredGrid
from drill.numerics.stepper import NonFiniteError, Stepper, StepSolveError
from monotone.errors import SolverFailure


def model(bit=None, fd=None, length=1.0):
    return drill.DrillString(length=length, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                             bit_friction=Coulomb(0.5, viscous=0.1) if bit is None else bit,
                             distributed_friction=fd)


class ArmedCoulomb(Coulomb):
    """Coulomb whose resolvent returns NaN once ``armed`` (set by the torque callable for t > t*)."""

    armed = False

    def _resolvent(self, x, lam):
        out = super()._resolvent(x, lam)
        return np.full_like(np.asarray(out, float), np.nan) if self.armed else out


def armed_torque(law, t_star):
    def u(t):
        law.armed = t > t_star
        return -1.0
    return u


@pytest.mark.parametrize("path", ["simulate", "Stepper.step"])
def test_nan_from_the_bit_law_is_reported_at_its_step_in_the_bit_velocity(path):
    law = ArmedCoulomb(0.5, viscous=0.1)
    m = model(bit=law)
    with pytest.raises(NonFiniteError, match=r"t = 0\.31 .*bit velocity y") as ei:
        if path == "Stepper.step":
            st = Stepper(StaggeredGrid(m, 20))
            s = st.initial_state()
            u = armed_torque(law, 0.305)
            for k in range(1, 101):
                t = round(0.01 * k, 12)
                s = st.step(s, t, u(t))
        else:
            drill.simulate(m, torque=armed_torque(law, 0.305), T=1.0, dt=0.01, cells=20)
    e = ei.value
    assert isinstance(e, SolverFailure)
    assert e.t == pytest.approx(0.31) and e.component == "bit velocity y" and e.index == 20


@pytest.mark.parametrize("fd_kind", ["set-valued", "smooth"])
def test_nan_from_the_distributed_law_names_a_node(fd_kind):
    class ArmedArctan(ArctanFriction):
        armed = False

        def value(self, v):
            out = super().value(v)
            return np.full_like(np.asarray(out, float), np.nan) if self.armed else out

    law = ArmedCoulomb(0.05) if fd_kind == "set-valued" else ArmedArctan(0.3)
    m = model(fd=law)
    with pytest.raises(NonFiniteError, match=r"t = 0\.21") as ei:
        drill.simulate(m, torque=armed_torque(law, 0.205), T=0.5, dt=0.01, cells=30)
    e = ei.value
    assert e.t == pytest.approx(0.21)
    assert e.component in ("velocity v", "bit velocity y") and 0 <= e.index <= 30


def test_nan_in_the_closed_loop_is_reported_with_its_time():
    m0, c, cfg = drill.presets.paper(1.0)

    class CountingBit(PaperBitFriction):
        calls = 0

        def resolvent(self, x, lam):
            CountingBit.calls += 1
            return math.nan if CountingBit.calls > 400 else super().resolvent(x, lam)

    p = m0.parameters()
    m = drill.DrillString(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                          bit_friction=CountingBit(A=1.0, eps=1e-3, h=0.1, Delta=0.1),
                          distributed_friction=ArctanFriction(0.3))
    assert p["length"] == 1.0
    with pytest.warns(UserWarning):
        with pytest.raises(NonFiniteError) as ei:
            drill.simulate(m, controller=c, T=2.0, dt=0.01, cells=20)
    e = ei.value
    assert 0 < e.t < 2.0 and e.component == "bit velocity y"
    assert f"t = {e.t:.6g}" in str(e)
    # the time is a grid time of the loop: a multiple of dt
    assert e.t / 0.01 == pytest.approx(round(e.t / 0.01), abs=1e-9)


def test_newton_cap_raises_with_time_and_residual():
    g = StaggeredGrid(model(fd=Coulomb(0.5)), 40)
    st = Stepper(g, newton_maxiter=1, admm_rounds=0)
    s = st.initial_state()
    with pytest.raises(StepSolveError, match=r"step to t = 0\.2: .*did not converge") as ei:
        st.step(s, 0.2, -3.0)
    e = ei.value
    assert e.t == pytest.approx(0.2) and e.solver == "admm" and e.status == "MaxIterations"
    assert e.residual is not None and e.residual > st.newton_tol
    # the default stepper solves the same step
    assert np.isfinite(Stepper(g).step(s, 0.2, -3.0).y)


def test_newton_cap_in_the_open_loop_names_the_step_time():
    m = model(fd=RegularisedCoulomb(0.5, 1e-3))
    with pytest.raises(StepSolveError, match=r"t = 0\.05") as ei:
        _run_with(Stepper(StaggeredGrid(m, 20), newton_maxiter=1, admm_rounds=0), 0.05, 4)
    assert ei.value.t == pytest.approx(0.05)


def _run_with(st, dt, n):
    from drill.numerics.fastloop import LeanLoop

    loop = LeanLoop(st, dt)
    loop.reset(st.initial_state())
    for k in range(1, n + 1):
        loop.step(k * dt, -1.0)


def test_fixed_point_cap_raises_with_time_and_residual():
    g = StaggeredGrid(model(fd=ArctanFriction(0.3)), 20)
    st = Stepper(g, newton_maxiter=1)
    assert st.friction.picard_ok(st.factor(0.01))
    with pytest.raises(StepSolveError, match="fixed-point iteration") as ei:
        st.step(st.initial_state(), 0.01, -1.0)
    e = ei.value
    assert e.t == pytest.approx(0.01) and e.solver == "picard" and e.residual > 0


def test_clarabel_max_iterations_is_reported_with_status_and_time(monkeypatch):
    import clarabel

    class FakeSolution:
        status = "MaxIterations"
        iterations = 400
        x = None

    class FakeSolver:
        def __init__(self, *a, **k):
            pass

        def update(self, **k):
            pass

        def solve(self):
            return FakeSolution()

    monkeypatch.setattr(clarabel, "DefaultSolver", FakeSolver)
    with pytest.raises(StepSolveError, match=r"t = 0\.1: clarabel did not solve the step QP: status MaxIterations") \
            as ei:
        drill.simulate(model(), torque=-1.0, T=0.5, dt=0.1, cells=10, solver="clarabel")
    e = ei.value
    assert e.t == pytest.approx(0.1) and e.status == "MaxIterations" and e.solver == "clarabel"


def test_nonfinite_report_names_cell_node_and_bit():
    from drill.numerics.stepper import locate_nonfinite as _locate_nonfinite

    tau, v = np.zeros(30), np.zeros(31)
    tau[17] = np.nan
    e = _locate_nonfinite(3.2, 30, tau, v)
    assert "non-finite value (nan) at t = 3.2 in the strain tau at cell 17" in str(e)
    assert (e.t, e.component, e.index) == (3.2, "strain tau", 17)
    tau[17] = 0.0
    v[0] = np.inf
    e = _locate_nonfinite(1.0, 30, tau, v)
    assert (e.component, e.index) == ("velocity v", 0) and "top velocity z" in str(e)
    v[30] = np.nan                              # the bit is reported first
    assert _locate_nonfinite(1.0, 30, tau, v).component == "bit velocity y"
