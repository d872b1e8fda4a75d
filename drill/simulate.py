"""Open-loop simulation of the drill string: generalised solutions (Thm 3.4) computed by the
implicit scheme (2.2) on the staggered grid (:mod:`drill.numerics.grid`, :mod:`drill.numerics.stepper`).

    r = drill.simulate(model, torque=lambda t: -min(t, 1.0), T=10.0, dt=1e-3, cells=200)
    r.t, r.y, r.z, r.u, r.energy, r.sticking_intervals

With ``controller=...`` the call is dispatched to :func:`drill.control.closed_loop.simulate_closed_loop`
(the closed loop (4.3)).
"""
from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from monotone.numbers import boolean, real_number

from drill.model.drill_string import DrillString, finite_number
from drill.result import SimulationResult, sticking_intervals
from drill.numerics.layered import LayeredPlant
from drill.numerics.plant import PDEPlant, plant_class, run_open_loop
from drill.numerics.timegrid import TimeGrid
from drill.budget import check_run

__all__ = ["simulate", "time_grid"]


def time_grid(T: float, dt: float) -> np.ndarray:
    """Uniform partition 0 = t_0 < … < t_n = T with n = ceil(T/dt) (step T/n <= dt): the points
    of :class:`drill.numerics.timegrid.TimeGrid` (which does the validation)."""
    return TimeGrid(T, dt).t


def _torque_fn(torque) -> Callable[[float], float]:
    if torque is None:
        return lambda t: 0.0
    if callable(torque):
        def checked(t: float) -> float:
            # a non-number (string, array, None) or NaN from the user's callable is named here,
            # not by float() deep in the step
            v = torque(t)
            if type(v) is float and math.isfinite(v):  # fast path: the step loop calls this every step
                return v
            return finite_number(f"torque({t:g})", v, "a finite number (torque must return one)")
        return checked
    c = finite_number("torque", torque, "None, a number or a callable of t")
    return lambda t: c


def _field_indices(store_fields, t: np.ndarray) -> np.ndarray | None:
    n = t.size
    if store_fields is None or store_fields is False:
        return None
    if store_fields is True:
        return np.arange(n)
    if isinstance(store_fields, (int, np.integer)):
        if store_fields < 1:
            raise ValueError(f"store_fields as an integer stride must be >= 1, got {store_fields}")
        idx = np.arange(0, n, int(store_fields))
        return idx if idx[-1] == n - 1 else np.append(idx, n - 1)
    ts = np.atleast_1d(np.asarray(store_fields, float))
    if not np.all(np.isfinite(ts)) or np.any(ts < t[0] - 1e-12) or np.any(ts > t[-1] + 1e-12):
        raise ValueError(f"store_fields times must lie in [0, T]=[0, {t[-1]:g}]")
    return np.unique(np.clip(np.searchsorted(t, ts - 0.5 * (t[1] - t[0])), 0, n - 1))


def simulate(model: DrillString, torque=None, controller=None, *, T: float, dt: float, cells: int | None = None,
             scheme: str = "euler", theta: float = 0.5, solver: str = "fast", store_fields=None,
             stick_tol: float = 1e-12, require_strong: bool = False, **kwargs) -> SimulationResult:
    """Simulate the drill string (1.1) in open loop (or, with ``controller``, in closed loop).

    Parameters
    ----------
    model: the :class:`DrillString`.
    torque: top torque u(t) = G φ_ξ(0, t): a callable of t, a constant, or None (zero).
    controller: a funnel controller; dispatches to ``drill.control.closed_loop.simulate_closed_loop``.
    T, dt, cells: final time, (maximal) time step, number of grid cells (the PDE plants).
    scheme: "euler" (implicit Euler, the paper's Evans scheme (2.2)) or "theta" (θ-rule on the
        skew part and the input, friction fully implicit; θ = ½ conserves energy).
    solver: a name of the registry :data:`drill.numerics.plant.SOLVERS` (or a :class:`drill.numerics.plant.Plant`
        subclass): "fast" (= "pde", O(N) banded path, default), "clarabel" (the eliminated step
        as a conic QP, clarabel API + active-set polish), "monotone" (the step as the general
        resolvent of the monotone layer; slow, for cross-checks) or "characteristics" (exact,
        uniform string with F_d = 0; ``cells`` and ``scheme`` do not apply) or "layered"
        (:class:`drill.numerics.layered.LayeredPlant`: exact transport on piecewise-constant strings,
        F_d first order; ``cells`` must be None, the layering follows from dt; the length changes in
        ``result.params["layered_length_change"]``).
    store_fields: None, True (every step), an integer stride, or an array of times: store τ and
        the nodal velocities at those times in ``result.fields``.
    stick_tol: |y| <= stick_tol counts as sticking.
    require_strong: ask for a strong solution (Thm 3.4 (a)): raise a ValueError unless the
        initial data are compatible with u(0) (:meth:`DrillString.check_strong`); open loop only.

    The run is :func:`drill.numerics.plant.run_open_loop` of the plant (one loop, one bookkeeping);
    ``solver="fast"`` runs the compiled loop :meth:`drill.numerics.stepper.Stepper.compile` (the stepper's
    scheme with everything precomputed; equal to :meth:`Stepper.step` to rounding).  ``result.params`` has the
    CPU and wall times of the setup (grid, stepper, factorisation: ``setup_cpu_s``,
    ``setup_wall_s``) and of the time loop (``loop_cpu_s``, ``loop_wall_s``), and ``wall_s`` (both).

    Returns a :class:`SimulationResult` with the energy balance: stored ½‖x_k‖², supplied
    Σ −h σ̄_top z̄, friction Σ h⟨x_k, f_k⟩ and the numerical dissipation (the remainder; for
    implicit Euler Σ ½‖x_k − x_{k−1}‖²).
    """
    require_strong = boolean("require_strong", require_strong)
    stick_tol = real_number("stick_tol", stick_tol, kind="a number", finite=False)
    theta = real_number("theta", theta, kind="a number", finite=False)
    if controller is not None:
        if require_strong:
            raise ValueError("require_strong applies to the open loop only (controller must be None)")
        from drill.control.closed_loop import simulate_closed_loop  # type: ignore[import-not-found]

        return simulate_closed_loop(model, controller, T=T, dt=dt, cells=cells, scheme=scheme, theta=theta,
                                    solver=solver, store_fields=store_fields, stick_tol=stick_tol, **kwargs)
    if kwargs:
        raise ValueError(f"simulate: unknown arguments {sorted(kwargs)}")
    if not isinstance(model, DrillString):
        raise ValueError(f"model must be a DrillString, got {type(model).__name__}")
    if require_strong:
        model.check_strong(torque)
    if not np.isfinite(stick_tol) or stick_tol < 0:
        raise ValueError(f"stick_tol must be finite and >= 0, got {stick_tol}")
    grid = TimeGrid(T, dt)
    t = grid.t
    h = grid.h
    cls, fixed = plant_class(solver)
    if issubclass(cls, PDEPlant):
        if cells is None:
            raise ValueError(f"cells (the number of grid cells) must be given for solver={solver!r} (the staggered "
                             "PDE grid); only solver='layered' derives its grid from dt")
        model.check_step(h, cells)  # the step matrix is not numerically singular
        opts = dict(fixed, cells=cells, scheme=scheme, theta=theta)
    elif issubclass(cls, LayeredPlant):
        opts = dict(fixed, cells=cells, scheme=scheme)     # refused unless None / "euler": the layering follows from dt
    else:
        opts = dict(fixed)
    u_fn = _torque_fn(torque)
    fidx = _field_indices(store_fields, t)
    if issubclass(cls, PDEPlant):  # memory and work before anything of size cells is allocated
        check_run(cells, grid.n, 0 if fidx is None else len(fidx))
    mask = None
    if fidx is not None:
        mask = np.zeros(t.size, bool)
        mask[fidx] = True
    wall0, cpu0 = time.perf_counter(), time.process_time()
    plant = cls(model, grid, **opts)
    build_cpu, build_wall = time.process_time() - cpu0, time.perf_counter() - wall0
    run = run_open_loop(plant, u_fn, mask)
    rec = run.record
    fields = None
    if fidx is not None:
        g = plant.staggered
        fields = {"xi_nodes": g.xi_nodes.copy(), "xi_cells": g.xi_cells.copy(), "times": t[fidx].copy(),
                  "tau": np.array(rec.taus), "velocity": np.array(rec.vels)}
    params = dict(model.parameters())
    params.update({"T": float(T), "dt": float(t[1] - t[0]), "dt_requested": float(dt),
                   "scheme": scheme, "solver": solver if isinstance(solver, str) else cls.__name__,
                   "plant": type(plant).__name__,
                   "steps": grid.n, "setup_cpu_s": build_cpu + run.setup_cpu_s, "loop_cpu_s": run.loop_cpu_s,
                   "setup_wall_s": build_wall + run.setup_wall_s, "loop_wall_s": run.loop_wall_s,
                   "newton_iterations": run.iterations, "strong_compatible": bool(model.compatibility(rec.u[0])["strong"])})
    params.update(plant.params())
    params["cells"] = int(cells) if cells is not None else plant.cells
    params["wall_s"] = build_wall + run.setup_wall_s + run.loop_wall_s
    return SimulationResult(t=t, y=rec.y, z=rec.z, u=rec.u, fields=fields, energy=run.energy,
                            sticking_intervals=sticking_intervals(t, rec.y, stick_tol), stick_tol=float(stick_tol),
                            params=params)
