"""The closed loop: the drill string (1.1) under a top-drive controller of the protocol
(:mod:`drill.control.protocol`), one loop :func:`_run` for all; under the funnel controller (FC) it is
the closed loop (4.3) (the FC's per-step update: :class:`drill.control.funnel.FunnelLaw`).

Plant solvers (the :class:`drill.numerics.plant.Plant` contract and the registry :data:`drill.numerics.plant.SOLVERS`):

* ``solver="pde"`` (= ``"fast"``; ``"clarabel"``, ``"monotone"``): the staggered implicit stepper
  (:class:`drill.numerics.stepper.Stepper`, implicit Euler or θ-scheme); the top condition
  Gτ(0, t_k) = κ z_k + v_k is implicit in z_k inside the step.  Oracle mode only (see below).
* ``solver="layered"``: piecewise-constant ρ, G (sections; :class:`drill.numerics.layered.LayeredPlant`):
  exact transport on the Goupillaud layering (cells of travel time dt per section, lengths
  rounded to whole cells: ``result.params["layered_length_change"]``), exact scattering at the
  joints, F_d by one resolvent per node (first order); no ``cells``.
* ``solver="characteristics"``: constant ρ, G.  With F_d = 0 the exact Riemann-invariant solver
  :class:`drill.numerics.characteristics.CharacteristicsLoop` (Thm 3.5, (3.12); w− = v − cφ_ξ travels
  down, w+ = v + cφ_ξ up, J y' ∈ −(ΓG/c)(y − w−(ℓ,t)) − F_e(y) at the bit, midpoint or implicit
  Euler).  With F_d ≠ 0 the invariants are shifted exactly on the characteristic grid
  ξ_j = j c Δt and the damping is applied implicitly at the nodes (first order in Δt): the
  one-section layered plant, :class:`drill.numerics.layered.CharacteristicGridPlant`.  The top
  loop z = w+(0,t) − (c/G)u, u = κz + v is solved exactly, so for κ = G/c the top is exactly
  non-reflecting.

Time grid and delays
--------------------
t_k = k h, h = T/n with n = ceil(T/dt) (h = dt when dt divides T).  Values at t_k − ω and
t_k − 2ω are exact index shifts when h divides ω (checked to 1e-9 relative); otherwise they are
linear interpolations of the stored grid values (an O(h²) interpolation error; choose dt = ω/m
to avoid it).  h ≤ ω is required (the delayed values must be in the past).

History (t ≤ 0): v = v̂ on [−2ω, 0), I = 0, y = y_hist (default: the initial bit velocity);
the incoming invariants for t < ω come from the initial data (w±₀ = v₀ ± cτ₀), and the
measured controller's history of z − (c/G)u on [−2ω, 0) is the invariant w−₀ of the data.

Each step: the controller update at t_k (oracle: from the true y(t_k − ω); measured: from z_k
and its own past inputs, the algebraic loop z_k(v_k) being solved jointly with e_k), then the
plant step with the top input v_k.  The result adds e, w = y(t−ω) − y_ref(t−ω) + I(t) (true y),
ψ(t−ω), v, I; ``result.diagnostics`` holds y(t−ω), y_ref(t) and, in measured mode, the
reconstruction ŷ(t−ω), its defect Δ = y(t−ω) − ŷ and the §4 data R(t), μ of F_t(e) = R(t).

Measured mode is restricted to the characteristics solver: on the PDE grid the discrete top is
not exactly transparent and the gain k > 2‖ψ‖∞/q amplifies its spurious reflection (an
instability of the discrete algebraic loop observed for every grid and θ tried).
"""
from __future__ import annotations

import math
import time
from typing import Callable, Optional

import numpy as np

from drill.budget import check_run
from drill.numerics.characteristics import CharacteristicsPlant
from drill.numerics.layered import CharacteristicGridPlant, LayeredPlant
from drill.control.funnel import delay_time_grid
from drill.model.drill_string import finite_number
from drill.numerics.plant import PDEPlant, Plant, plant_class
from drill.result import SimulationResult

__all__ = ["simulate_closed_loop", "time_grid", "funnel_check", "FunnelCheck", "CharacteristicGridPlant"]


time_grid = delay_time_grid  # the closed loop's grid (n, h, exact_delay); defined with the delay checks


def _as_hist(y_hist, default: float) -> Callable[[float], float]:
    if y_hist is None:
        return lambda s: default
    if callable(y_hist):
        return lambda s: float(y_hist(s))
    c = finite_number("y_hist", y_hist, "None, a number or a callable of t <= 0")
    return lambda s: c


def simulate_closed_loop(model, controller, T: float, dt: float, cells: Optional[int] = None,
                         scheme: str = "euler", solver: str = "pde", theta: float = 0.5, y_hist=None,
                         store_fields=None, stick_tol: float = 1e-12, warn: bool = True,
                         char_scheme: str = "midpoint") -> SimulationResult:
    """Simulate the closed loop of ``model`` (a :class:`~drill.model.drill_string.DrillString`) under a
    top-drive controller on [0, T]: the funnel controller (FC) (the closed loop (4.3)) or any
    :class:`drill.control.protocol.Controller` (:mod:`drill.control.controllers`: PI, SoftTorque,
    ZTorque), one loop for all (:func:`_run`, the protocol of :mod:`drill.control.protocol`).

    Parameters
    ----------
    model: the drill string (the FC: uniform, Assumption 4.1 (ii)).
    controller: a :class:`drill.control.protocol.Controller` (a :class:`FunnelController` is bound to
        ``model`` here, see :meth:`FunnelController.bind`).
    T, dt: horizon and (maximal) step size (the FC: dt ≤ ω).
    cells: number of cells of the PDE grid; default ceil(ℓ/0.02) (Table 1, dξ = 0.02).
    scheme: time scheme of the PDE plant: "euler" (implicit Euler, (2.2)) or "theta"
        (θ-rule, ``theta``; less numerical dissipation, used for measured mode).  The controller's
        I equation is always implicit Euler.
    solver: a name of the registry :data:`drill.numerics.plant.SOLVERS` (or a :class:`drill.numerics.plant.Plant`
        subclass): "pde" (= "fast", the O(N) stepper), "clarabel" / "monotone" (the stepper's
        conic / general-resolvent path) or "characteristics" (exact for F_d = 0; ``char_scheme``
        "midpoint" or "euler" at the bit; with F_d != 0 the :class:`CharacteristicGridPlant`, the
        one-section layered plant) or "layered" (sectioned strings, exact transport; ``cells`` None).
        Every plant follows the :class:`drill.numerics.plant.Plant` contract (start, step(k, v_k),
        top_response for measured mode) with the top impedance κ of the controller.
    y_hist: the history y on [−ω, 0] (number or callable); default the initial bit velocity.
    store_fields: not supported in closed loop (must be None).
    stick_tol: |y| ≤ stick_tol counts as sticking (``result.sticking_intervals``).

    Raises :class:`FunnelViolation` (a ``SolverFailure``) with the time and the reason if the error
    reaches the funnel boundary (|e_k| within 1e−12 of 1) or, in measured mode, if the true
    corrected error w leaves ±ψ; a ``SolverFailure`` if the bit velocity becomes non-finite.
    """
    from drill.control.protocol import Controller
    from drill.result import sticking_intervals

    if not isinstance(controller, Controller):
        raise ValueError(f"controller must be a drill.FunnelController or a drill.control.protocol.Controller "
                         f"(drill.control.controllers: PI, SoftTorque, ZTorque), got {type(controller).__name__}")
    if scheme not in ("euler", "theta"):
        raise ValueError(f"scheme must be 'euler' (implicit Euler, scheme (2.2)) or 'theta', got {scheme!r}")
    cls, fixed = plant_class(solver)
    char = issubclass(cls, CharacteristicsPlant)
    if scheme == "theta" and char:
        raise ValueError("scheme='theta' applies to the PDE plant only; the characteristics solver uses "
                         "char_scheme='midpoint'|'euler'")
    if store_fields is not None:
        raise ValueError("store_fields is not supported by the closed loop (use the open-loop drill.simulate)")
    if not (np.isfinite(stick_tol) and stick_tol >= 0):
        raise ValueError(f"stick_tol must be finite and >= 0, got {stick_tol}")
    if char and model.distributed_friction is not None:
        cls = CharacteristicGridPlant
    if getattr(controller, "mode", None) == "measured" and cls.top_response is Plant.top_response:
        raise ValueError("measured mode needs solver='characteristics': on the PDE grid the discrete top boundary "
                         "is not exactly non-reflecting, and the gain k > 2‖ψ‖∞/q that measured mode requires "
                         "amplifies its spurious reflection into an instability of the algebraic loop z_k(v_k) "
                         "(observed for every grid tried); the characteristics solver is exactly transparent and "
                         "handles F_d on the characteristic grid")
    law = controller.law(model, T=T, warn=warn)
    # the time grid (the FC: checked to resolve ω; delays="exact": ω/dt an integer)
    grid = law.time_grid(T, dt)
    n, h = grid.n, grid.h
    kappa = law.prepare(grid)
    if issubclass(cls, PDEPlant):
        if cells is not None:
            model.check_step(dt, cells)  # the PDE plant's implicit step is not numerically singular
            check_run(cells, n)  # memory and work before allocating (issue 14)
        opts = dict(fixed, cells=cells, scheme=scheme, theta=theta)
    elif cls is CharacteristicsPlant:
        opts = dict(fixed, scheme=char_scheme)
    elif issubclass(cls, LayeredPlant) and not char:
        opts = dict(fixed, cells=cells, scheme=scheme)     # refused unless None / "euler": the layering follows from dt
    else:
        opts = dict(fixed)
    setup_wall0, setup_cpu0 = time.perf_counter(), time.process_time()
    plant = cls(model, grid, impedance=kappa, **opts)
    t0, cpu0 = time.perf_counter(), time.process_time()
    res = _run(law, plant, _as_hist(y_hist, float(model.initial_bit_velocity)))
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    res.stick_tol = float(stick_tol)
    res.sticking_intervals = sticking_intervals(res.t, res.y, stick_tol)
    res.params.update(plant.params())
    res.params.update({"T": float(T), "dt": h, "dt_requested": float(dt), "steps": n, "cells": plant.cells,
                       "scheme": char_scheme if char else scheme,
                       "solver": solver if isinstance(solver, str) else cls.__name__,
                       "exact_delay": grid.exact_delay, "plant": type(plant).__name__,
                       "delay_handling": "index shift" if grid.exact_delay else "linear interpolation",
                       "wall_s": wall, "loop_wall_s": wall, "loop_cpu_s": cpu,
                       "setup_wall_s": t0 - setup_wall0, "setup_cpu_s": cpu0 - setup_cpu0,
                       "controller": law.summary(), "model": model.parameters()})
    return res


# ----------------------------------------------------------------------------------------------
def _run(law, plant: Plant, y_hist: Callable) -> SimulationResult:
    """The one closed loop of every controller (the protocol of :mod:`drill.control.protocol`):
    v_k = ``law.input`` at t_k, ``plant.step(k, v_k)`` (the :class:`drill.numerics.plant.Plant`
    contract, u_k = κ z_k + v_k implicit in z_k), ``law.observe`` of the measurements (the bit
    speed only for ``needs_bit_speed``), ``law.monitor`` of the true bit speed."""
    from drill.errors import SolverFailure

    run_law = getattr(type(plant), "run_law", None)      # a plant's compiled closed loop (the layered plant)
    if run_law is not None:
        res = run_law(plant, law, y_hist)
        if res is not None:
            return res
    grid = plant.grid
    n, t = grid.n, grid.t
    y, z, u = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)
    bit = law.needs_bit_speed
    v0 = law.start(plant, y_hist)
    y[0], z[0], u[0] = plant.start(v0)
    law.observe(0, y[0] if bit else None, z[0], u[0])
    law.monitor(0, t[0], y[0])
    k_done = 0
    try:
        for k in range(1, n + 1):
            tk = t[k]
            vk = law.input(k, tk, plant)
            yk, zk, uk = plant.step(k, vk)
            y[k], z[k], u[k] = yk, zk, uk
            law.observe(k, yk if bit else None, zk, uk)
            k_done = k
            if not (math.isfinite(yk) and math.isfinite(zk)):
                raise law.diverged(tk)
            law.monitor(k, tk, yk)
    except SolverFailure as exc:
        exc.result = law.partial(k_done + 1, t, y, z, u)
        exc.time = float(t[min(k_done + 1, n)])
        raise
    return law.result(t, y, z, u)


# ----------------------------------------------------------------------------------------------
from dataclasses import dataclass as _dataclass


@_dataclass
class FunnelCheck:
    """Funnel inequality of Theorem 4.1 (iii) evaluated on a closed-loop result.

    ``ratio_e`` = max |w(t)|/ψ(t−ω) with w = y(t−ω) − y_ref(t−ω) + I(t) as recorded;
    ``ratio_independent`` = max |y(t) − y_ref(t) + I(t+ω)|/ψ(t) over grid times with t + ω ≤ T,
    computed from the simulated y and I alone (not from e); ``held`` iff both are < 1.
    """

    ratio_e: float
    ratio_independent: float
    max_abs_e: float
    max_abs_v: float

    @property
    def held(self) -> bool:
        return bool(self.ratio_e < 1.0 and self.ratio_independent < 1.0)


def funnel_check(result: SimulationResult, psi: Callable, omega: float) -> FunnelCheck:
    """Check |w| < ψ on ``result`` (see :class:`FunnelCheck`); ``psi`` is the funnel function,
    ``omega`` the delay ℓ/c.  The independent form reads I(t+ω) by index shift (or linear
    interpolation when the step does not divide ω)."""
    t = result.t
    yref = result.diagnostics["yref"] if hasattr(result, "diagnostics") else None
    if yref is None:
        raise ValueError("funnel_check needs a closed-loop result of simulate_closed_loop")
    ratio_e = float(np.max(np.abs(result.w) / result.psi))
    mask = t + omega <= t[-1] + 1e-9 * (t[1] - t[0])
    tj = t[mask]
    I_shift = np.interp(tj + omega, t, result.I)
    w_ind = result.y[mask] - yref[mask] + I_shift
    ratio_i = float(np.max(np.abs(w_ind) / np.asarray(psi(tj), float))) if tj.size else 0.0
    return FunnelCheck(ratio_e, ratio_i, float(np.max(np.abs(result.e))), float(np.max(np.abs(result.v))))
