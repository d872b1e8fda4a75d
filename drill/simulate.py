"""Open-loop simulation of the drill string: generalised solutions (Thm 3.4) computed by the
implicit scheme (2.2) on the staggered grid (:mod:`drill.grid`, :mod:`drill.stepper`).

    r = drill.simulate(model, torque=lambda t: -min(t, 1.0), T=10.0, dt=1e-3, cells=200)
    r.t, r.y, r.z, r.u, r.energy, r.sticking_intervals

With ``controller=...`` the call is dispatched to :func:`drill.closed_loop.simulate_closed_loop`
(the closed loop (4.3)).
"""
from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from .grid import StaggeredGrid
from .model import DrillString, finite_number
from .result import EnergyBalance, SimulationResult, sticking_intervals
from .stepper import Stepper

__all__ = ["simulate", "time_grid"]


def time_grid(T: float, dt: float) -> np.ndarray:
    """Uniform partition 0 = t_0 < … < t_n = T with n = ceil(T/dt) (step T/n <= dt)."""
    try:
        T, dt = float(T), float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"T and dt must be numbers, got T={T!r}, dt={dt!r}") from None
    if not np.isfinite(T) or T <= 0:
        raise ValueError(f"T must be finite and > 0, got {T}")
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt must be finite and > 0, got {dt}")
    if dt > T:
        raise ValueError(f"dt must be <= T, got dt={dt}, T={T}")
    if not T / dt <= 50_000_000:
        raise ValueError(f"T/dt = {T / dt:.3g} steps is too many (limit 5e7): dt must be >= T/5e7, got dt={dt}")
    n = int(np.ceil(T / dt - 1e-9))
    return np.linspace(0.0, T, n + 1)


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


def simulate(model: DrillString, torque=None, controller=None, *, T: float, dt: float, cells: int,
             scheme: str = "euler", theta: float = 0.5, solver: str = "fast", store_fields=None,
             stick_tol: float = 1e-12, require_strong: bool = False, **kwargs) -> SimulationResult:
    """Simulate the drill string (1.1) in open loop (or, with ``controller``, in closed loop).

    Parameters
    ----------
    model: the :class:`DrillString`.
    torque: top torque u(t) = G φ_ξ(0, t): a callable of t, a constant, or None (zero).
    controller: a funnel controller; dispatches to ``drill.closed_loop.simulate_closed_loop``.
    T, dt, cells: final time, (maximal) time step, number of grid cells.
    scheme: "euler" (implicit Euler, the paper's Evans scheme (2.2)) or "theta" (θ-rule on the
        skew part and the input, friction fully implicit; θ = ½ conserves energy).
    solver: "fast" (O(N) banded path, default), "clarabel" (the eliminated step as a conic QP,
        clarabel API + active-set polish) or "monotone" (the step as the general resolvent of
        the monotone layer; slow, for cross-checks).
    store_fields: None, True (every step), an integer stride, or an array of times: store τ and
        the nodal velocities at those times in ``result.fields``.
    stick_tol: |y| <= stick_tol counts as sticking.
    require_strong: ask for a strong solution (Thm 3.4 (a)): raise a ValueError unless the
        initial data are compatible with u(0) (:meth:`DrillString.check_strong`); open loop only.

    ``solver="fast"`` runs the lean loop of :mod:`drill.fastloop` (the stepper's scheme with
    everything precomputed; equal to :meth:`Stepper.step` to rounding).  ``result.params`` has the
    CPU and wall times of the setup (grid, stepper, factorisation: ``setup_cpu_s``,
    ``setup_wall_s``) and of the time loop (``loop_cpu_s``, ``loop_wall_s``), and ``wall_s`` (both).

    Returns a :class:`SimulationResult` with the energy balance: stored ½‖x_k‖², supplied
    Σ −h σ̄_top z̄, friction Σ h⟨x_k, f_k⟩ and the numerical dissipation (the remainder; for
    implicit Euler Σ ½‖x_k − x_{k−1}‖²).
    """
    if controller is not None:
        if require_strong:
            raise ValueError("require_strong applies to the open loop only (controller must be None)")
        from .closed_loop import simulate_closed_loop  # type: ignore[import-not-found]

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
    t = time_grid(T, dt)
    model.check_step(float(t[1] - t[0]), cells)  # the step matrix is not numerically singular
    u_fn = _torque_fn(torque)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    grid = StaggeredGrid(model, cells)
    st = Stepper(grid, scheme=scheme, theta=theta, solver=solver)
    n = t.size
    fidx = _field_indices(store_fields, t)
    y, z, u = np.empty(n), np.empty(n), np.empty(n)
    stored, supplied, fric = np.empty(n), np.zeros(n), np.zeros(n)
    u0 = float(u_fn(0.0))
    if not np.isfinite(u0):
        raise ValueError(f"torque(0) must be finite, got {u0}")
    s = st.initial_state(t0=0.0, u0=u0)
    weights = grid.X.weights
    y[0], z[0], u[0] = s.v[-1], s.v[0], s.traction
    stored[0] = 0.5 * float(np.dot(weights, s.x * s.x))
    if fidx is not None:
        fset = np.zeros(n, bool)
        fset[fidx] = True
        taus, vels = [], []
        if fset[0]:
            taus.append(s.x[:grid.N].copy())
            vels.append(s.v.copy())
    its = 0
    sup_acc = fr_acc = 0.0
    lean = None
    if solver == "fast":
        # the lean loop (drill.fastloop): the stepper's scheme for the constant step, precomputed
        from .fastloop import LeanLoop

        lean = LeanLoop(st, float(t[1] - t[0]))
        lean.reset(s)
    wall1, cpu1 = time.perf_counter(), time.process_time()
    isfinite = math.isfinite
    t_list = t.tolist()
    if lean is not None:
        sup_step, dis_step = np.zeros(n), np.zeros(n)
        its = lean.run(t_list, u_fn, y, z, u, stored, sup_step, dis_step,
                       None if fidx is None else (fset, taus, vels))
        np.cumsum(sup_step, out=supplied)            # sequential sums: the stepper path's accumulation
        np.cumsum(dis_step, out=fric)
    else:
        for k in range(1, n):
            tk = t_list[k]
            uk = float(u_fn(tk))
            if not isfinite(uk):
                raise ValueError(f"torque({tk:g}) = {uk} is not finite")
            s = st.step(s, tk, uk)
            y[k], z[k], u[k] = s.v[-1], s.v[0], s.traction
            stored[k] = 0.5 * float(np.dot(weights, s.x * s.x))
            sup_acc += s.supplied
            fr_acc += s.dissipated
            supplied[k], fric[k] = sup_acc, fr_acc
            its += s.iterations
            if fidx is not None and fset[k]:
                taus.append(s.x[:grid.N].copy())
                vels.append(s.v.copy())
    wall2, cpu2 = time.perf_counter(), time.process_time()
    wall = wall2 - wall0
    numerical = supplied - fric - (stored - stored[0])
    energy = EnergyBalance(stored=stored, supplied=supplied, dissipated_friction=fric,
                           numerical_dissipation=numerical)
    fields = None
    if fidx is not None:
        fields = {"xi_nodes": grid.xi_nodes.copy(), "xi_cells": grid.xi_cells.copy(), "times": t[fidx].copy(),
                  "tau": np.array(taus), "velocity": np.array(vels)}
    params = dict(model.parameters())
    params.update({"T": float(T), "dt": float(t[1] - t[0]), "dt_requested": float(dt), "cells": int(cells),
                   "scheme": scheme, "theta": st.theta, "solver": solver, "wall_s": wall, "steps": n - 1,
                   "setup_cpu_s": cpu1 - cpu0, "loop_cpu_s": cpu2 - cpu1, "setup_wall_s": wall1 - wall0,
                   "loop_wall_s": wall2 - wall1, "loop": "lean" if lean is not None else "stepper",
                   "newton_iterations": its, "strong_compatible": bool(model.compatibility(u0)["strong"])})
    return SimulationResult(t=t, y=y, z=z, u=u, fields=fields, energy=energy,
                            sticking_intervals=sticking_intervals(t, y, stick_tol), stick_tol=float(stick_tol),
                            params=params)
