"""The funnel controller's implicit update (drill.control.funnel.BoundFunnel.implicit_update, (FC) with
implicit Euler for I and the barrier's resolvent for e) in the closed loop: a root that is not found stops
the run with a SolverFailure naming the time, and the run up to it is returned on the exception; the
delayed lookups planned once for the grid are the lookups of _Delayed.at, bit for bit."""
from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


@settings(max_examples=300, deadline=None)
@given(h=st.floats(1e-4, 0.5), ratio=st.floats(1.0, 40.0), m=st.integers(1, 3), n=st.integers(1, 400),
       exact=st.booleans())
def test_planned_delayed_lookups_are_the_lookups(h, ratio, m, n, exact):
    """_Delayed.plan/lag/lags (the closed loop's y(t_k − ω), v(t_k − 2ω), fixed for the grid once) give the
    values of _Delayed.at at every sample, bit for bit: history before 0, grid values when the delay is a
    whole number of steps, linear interpolation otherwise (h <= ω, so never the future)."""
    omega = (round(ratio) if exact else ratio) * h
    t = h * np.arange(n + 1)
    d = funnel._Delayed(n, h, lambda s: 3.0 + s)
    d.a[:] = np.sin(7.0 * t) + t
    d.plan(t - m * omega)
    for k in range(1, n + 1):
        assert d.lag(k) == d.at(t[k] - m * omega, k)
    ref = np.array([d.at(tk - m * omega, n + 1) for tk in t])
    np.testing.assert_array_equal(d.lags(), ref)


def test_a_planned_lookup_into_the_future_is_refused():
    t = 0.1 * np.arange(11)
    d = funnel._Delayed(10, 0.1, lambda s: 0.0)
    with pytest.raises(RuntimeError, match="future"):
        d.plan(t - 0.05)                         # a delay below the step: t_k − ω lies after t_{k−1}
