"""The funnel controller's implicit update (drill.control.funnel.BoundFunnel.implicit_update, (FC) with
implicit Euler for I and the barrier's resolvent for e) in the closed loop: a root that is not found stops
the run with a SolverFailure naming the time, and the run up to it is returned on the exception."""
from __future__ import annotations

import functools

import pytest

import drill
from drill import presets
from drill.control import funnel
from monotone.errors import ConvergenceError
from monotone.laws import barrier_equation


def test_a_root_not_found_is_a_solver_failure_naming_the_time(monkeypatch):
    pm, fc, cfg = presets.paper(1.0)
    monkeypatch.setattr(funnel, "solve_error_equation", functools.partial(barrier_equation, maxiter=1))
    with pytest.warns(UserWarning), pytest.raises(ConvergenceError, match=r"funnel update at t = 0.01: "
                                                  r"barrier_equation: .* did not converge in 1 iterations") as ei:
        drill.simulate(pm, controller=fc, T=1.0, dt=cfg["dt"], solver="layered")
    assert isinstance(ei.value, drill.errors.SolverFailure)
    assert ei.value.result.t.size == 1                     # the run up to the failure: the start
