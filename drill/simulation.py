"""The one entry point of a drill-string run: generalised solutions (Thm 3.4) of (1.1) in open loop,
or the closed loop (4.3) under a top-drive controller, on every plant of the registry
:data:`drill.numerics.plant.SOLVERS` (the implicit scheme (2.2) on the staggered grid, the exact
characteristics solver, the layered plant, or a user's plant).

    r = drill.simulate(model, torque=lambda t: -min(t, 1.0), T=10.0, dt=1e-3, cells=200)
    r.t, r.y, r.z, r.u, r.energy, r.sticking_intervals
    r = drill.simulate(model, controller=drill.FunnelController(...), T=10.0, dt=1e-3)

The run pipeline itself (inputs -> time grid -> plant -> controller -> loop -> result) is
:mod:`drill.numerics.pipeline`.
"""
from __future__ import annotations

import numpy as np

from drill.model.drill_string import DrillString
from drill.numerics.pipeline import run
from drill.numerics.timegrid import TimeGrid
from drill.result import SimulationResult

__all__ = ["simulate", "time_grid"]


def time_grid(T: float, dt: float) -> np.ndarray:
    """Uniform partition 0 = t_0 < … < t_n = T with n = ceil(T/dt) (step T/n <= dt): the points
    of :class:`drill.numerics.timegrid.TimeGrid` (which does the validation)."""
    return TimeGrid(T, dt).t


def simulate(model: DrillString, torque=None, controller=None, *, T: float, dt: float, cells: int | None = None,
             scheme: str | None = None, theta: float | None = None, solver="fast", store_fields=None,
             stick_tol: float = 1e-12, require_strong: bool = False, y_hist=None, warn: bool = True,
             progress: bool | None = None, **options) -> SimulationResult:
    """Simulate the drill string (1.1) in open loop under ``torque``, or in closed loop under
    ``controller`` (the closed loop (4.3) for the funnel controller): one pipeline for every plant
    and every controller (:mod:`drill.numerics.pipeline`).

    Parameters
    ----------
    model: the :class:`DrillString`.
    torque: the top torque u(t) = G φ_ξ(0, t) of the open loop: a callable of t, a number, an array
        of n + 1 samples on the time grid (n = ceil(T/dt)), or None (zero).
    controller: a :class:`drill.control.protocol.Controller` (:class:`drill.FunnelController`,
        :mod:`drill.control.controllers`: PI, SoftTorque, ZTorque): the closed loop.
    T, dt: final time and (maximal) time step; the step is h = T/n (the funnel controller: h <= ω).
    solver: a name of the registry :data:`drill.numerics.plant.SOLVERS` (or a :class:`drill.numerics.plant.Plant`
        subclass, as ``solve_ivp`` accepts a user ``OdeSolver``): "fast" (= "pde", the O(N) banded path
        of the staggered implicit stepper, default), "clarabel" (the eliminated step as a conic QP),
        "monotone" (the step as the general resolvent of the monotone layer; slow, for cross-checks),
        "characteristics" (exact for the uniform string with F_d = 0, Thm 3.5; with F_d the
        characteristic-grid plant) or "layered" (:class:`drill.numerics.layered.LayeredPlant`: exact
        transport on piecewise-constant strings, F_d first order; the layering follows from dt, the
        length changes in ``result.params["layered_length_change"]``).
    cells, scheme, theta, **options: the plant's options, passed to the plant class
        (:meth:`drill.numerics.plant.Plant.from_options`; an option the plant does not take is
        ignored with a :class:`drill.numerics.plant.PlantOptionWarning`, a name no plant takes is a
        ValueError).  None means "the plant's default".  The PDE plant: ``cells`` (required in open
        loop; the closed loop defaults to ceil(ℓ/0.02), Table 1), ``scheme`` "euler" (implicit Euler,
        the Evans scheme (2.2), default) or "theta" (θ-rule on the skew part and the input, friction
        fully implicit; ``theta`` = ½ conserves energy).  The characteristics plant: ``scheme``
        "midpoint" (default) or "euler" at the bit, ``initial`` data.  The layered plant: ``initial``.
    store_fields: None, True (every step), an integer stride, or an array of times: store τ and
        the nodal velocities at those times in ``result.fields`` (open loop, PDE plant).
    stick_tol: |y| <= stick_tol counts as sticking.
    require_strong: ask for a strong solution (Thm 3.4 (a)): raise a ValueError unless the
        initial data are compatible with u(0) (:meth:`DrillString.check_strong`); open loop only.
    y_hist: the closed loop's history y on [−ω, 0] (number or callable); default the initial bit velocity.
    warn: the controller's warnings (e.g. outside Theorem 4.1's assumptions).
    progress: a ``tqdm`` bar over the time steps on stderr (:mod:`drill.numerics.progress`): None
        (default) only when stderr is a terminal and the loop has run for 2 s (a short run draws
        nothing; never in a pool's worker process); True always; False never.  Every plant's loop
        runs in chunks of about 0.1 s (the compiled ones carry their state between them, so the
        result does not depend on the chunks, bit for bit) and the bar moves after each; Ctrl-C
        raises KeyboardInterrupt at the next chunk boundary with the bar closed.
    char_scheme: the closed loop's former name of the characteristics plant's ``scheme``.

    The step check (:meth:`DrillString.check_step` for the PDE plant) and the memory and work
    budget (:func:`drill.budget.check_run`) run before anything of the run's size is allocated,
    for every plant, open or closed loop.  ``result.params`` has the grid, the plant, the CPU and
    wall times of the setup (``setup_cpu_s``, ``setup_wall_s``) and of the time loop
    (``loop_cpu_s``, ``loop_wall_s``), and ``wall_s`` (both).

    Returns a :class:`SimulationResult`; in open loop with the energy balance: stored ½‖x_k‖²,
    supplied Σ −h σ̄_top z̄, friction Σ h⟨x_k, f_k⟩ and the numerical dissipation (the remainder; for
    implicit Euler Σ ½‖x_k − x_{k−1}‖²); in closed loop with the controller's signals (e, v, I, and
    for the funnel controller w, ψ).  Raises :class:`drill.control.funnel.FunnelViolation` (a
    ``SolverFailure``) when the funnel controller's error reaches the boundary.
    """
    return run(model, torque, controller, T=T, dt=dt, solver=solver, store_fields=store_fields, stick_tol=stick_tol,
               require_strong=require_strong, y_hist=y_hist, warn=warn, cells=cells, scheme=scheme, theta=theta,
               progress=progress, **options)
