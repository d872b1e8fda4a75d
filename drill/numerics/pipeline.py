"""The run pipeline (issue 26): one run of the drill string (1.1), open loop or closed loop (4.3),
assembled in one place for every plant and every controller.

    inputs ──► time grid ──► plant ──► controller ──► loop ──► result
    (inputs)   (TimeGrid)    (Plant.from_options)   (ControlLaw)   (run_open_loop / run_closed_loop)

1. the inputs (:mod:`drill.numerics.inputs`): the torque, the stored fields, the history y_hist,
   each validated through :mod:`monotone.numbers`;
2. the sizes before anything is allocated: the number of steps n = ceil(T/dt)
   (:meth:`TimeGrid.step_count`), the plant's checks and cells (:meth:`Plant.size`: the PDE
   plant's :meth:`DrillString.check_step`), the memory and work budget
   (:func:`drill.budget.check_run`) -- always, for every plant, open or closed loop;
3. the time grid (:class:`TimeGrid`; the closed loop's from its controller, ``law.time_grid``);
4. the plant from its options (:meth:`Plant.from_options`: the options the plant class declares,
   a :class:`PlantOptionWarning` for the others; a name no plant takes is a ValueError);
5. the loop: :func:`drill.numerics.plant.run_open_loop` (v_k = u(t_k)) or :func:`run_closed_loop`
   (the controller protocol of :mod:`drill.control.protocol`), with one BLAS thread (a single run's
   hot loop is sequential; threadpoolctl);
6. the result: a :class:`drill.result.SimulationResult` whose ``params`` are built by
   :func:`_params`, the one place for them.

:func:`drill.simulate` is this pipeline's public face; ``drill.control.closed_loop.simulate_closed_loop``,
``drill.characteristics.simulate`` and ``drill.numerics.layered.simulate`` are aliases of it.
"""
from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from monotone.numbers import boolean, real_number

from drill.budget import check_run
from drill.numerics.inputs import field_mask, history, stored_count, torque_input
from drill.numerics.plant import Plant, known_options, plant_class, run_open_loop
from drill.numerics.timegrid import TimeGrid
from drill.result import SimulationResult, sticking_intervals

__all__ = ["run", "check", "Plan", "run_closed_loop", "plant_for"]

_THREADS = None


def _one_blas_thread():
    """A context with the BLAS libraries limited to one thread (the controller is built once:
    67 µs per run afterwards, against 1.4 ms for a fresh ``threadpool_limits``)."""
    global _THREADS
    if _THREADS is None:
        from threadpoolctl import ThreadpoolController

        _THREADS = ThreadpoolController()
    return _THREADS.limit(limits=1, user_api="blas")


def plant_for(model, solver, *, closed_loop: bool = False) -> tuple[type, dict]:
    """(plant class, fixed options) of ``solver`` for ``model``: the registry's class, or, in
    closed loop, the variant it names for a string with distributed friction
    (``with_distributed_friction``: the characteristics solver's characteristic-grid plant, whose
    exact top response the measured funnel loop needs; in open loop the layered solver is that
    plant)."""
    cls, fixed = plant_class(solver)
    alt = getattr(cls, "with_distributed_friction", None)
    if closed_loop and alt is not None and getattr(model, "distributed_friction", None) is not None:
        cls = plant_class(alt)[0] if isinstance(alt, type) else _import(alt)
    return cls, fixed


def _import(path: str) -> type:
    import importlib

    mod, _, attr = path.partition(":")
    return getattr(importlib.import_module(mod), attr)


def _options(cls: type, fixed: dict, given: dict) -> dict:
    """The plant options of a run: the registry's fixed ones and the user's (None = not given);
    a name that no registered plant (nor ``cls``) takes is a ValueError."""
    opts = dict(fixed)
    opts.update({k: v for k, v in given.items() if v is not None})
    unknown = sorted(set(opts) - known_options() - set(cls.declared_options() or opts))
    if unknown:
        raise ValueError(f"simulate: unknown arguments {unknown} (no plant takes them)")
    return opts


@dataclass
class Plan:
    """What :func:`check` found before anything of a run's size is allocated: the plant class and
    the options it will get, the controller's law (closed loop), the number of steps, the cells the
    budget was evaluated with, the estimated memory (bytes) and work (cell-steps)."""

    plant: type
    options: dict
    law: object
    steps: int
    cells: int
    memory: float
    work: float
    stick_tol: float


def check(model, torque=None, controller=None, *, T, dt, solver="fast", store_fields=None, stick_tol=1e-12,
          require_strong=False, y_hist=None, warn=True, char_scheme=None, **options) -> Plan:
    """Steps 1 and 2 of a run (module docstring) without running it: every argument validated, the
    plant resolved with its options, the step check and the budget; a ValueError for what
    :func:`run` would refuse before its loop.  A study checks all its cases with it before any runs."""
    from drill.model.drill_string import DrillString

    require_strong = boolean("require_strong", require_strong)
    warn = boolean("warn", warn)
    stick_tol = real_number("stick_tol", stick_tol, kind="a number", cond=">= 0")
    if not isinstance(model, DrillString):
        raise ValueError(f"model must be a DrillString, got {type(model).__name__}")
    closed = controller is not None
    if closed:
        if not callable(getattr(controller, "law", None)):
            raise ValueError(f"controller must be a drill.FunnelController or a drill.control.protocol.Controller "
                             f"(drill.control.controllers: PI, SoftTorque, ZTorque), got {type(controller).__name__}")
        if require_strong:
            raise ValueError("require_strong applies to the open loop only (controller must be None)")
        if torque is not None:
            raise ValueError("give either torque (open loop) or controller (closed loop), not both")
        if store_fields is not None:
            raise ValueError("store_fields is not supported by the closed loop (use the open-loop drill.simulate)")
    elif y_hist is not None:
        raise ValueError("y_hist (the history of the delayed output) applies to the closed loop only")
    cls, fixed = plant_for(model, solver, closed_loop=closed)
    if char_scheme is not None and cls.name == "characteristics" and "scheme" in (cls.declared_options() or ()):
        options["scheme"] = char_scheme   # the closed loop's former name of the characteristics plant's scheme
    opts = _options(cls, fixed, options)
    if closed and getattr(controller, "mode", None) == "measured" and cls.top_response is Plant.top_response:
        raise ValueError("measured mode needs solver='characteristics': on the PDE grid the discrete top boundary "
                         "is not exactly non-reflecting, and the gain k > 2‖ψ‖∞/q that measured mode requires "
                         "amplifies its spurious reflection into an instability of the algebraic loop z_k(v_k) "
                         "(observed for every grid tried); the characteristics solver is exactly transparent and "
                         "handles F_d on the characteristic grid")
    if require_strong:
        model.check_strong(torque)
    law = controller.law(model, T=T, warn=warn) if closed else None

    # -- sizes, checks and the budget before anything of the run's size is allocated -------------
    T_, _, n = TimeGrid.step_count(T, dt, dt_above_T="one step" if closed else "error")
    cells = cls.size(model, T_ / n, cls.take_options(opts, warn=False), closed_loop=closed)
    memory, work = check_run(cells, n, stored_count(store_fields, n), step_bytes=cls.bytes_per_step,
                             extra_step_bytes=getattr(law, "bytes_per_step", 0.0) if closed else 0.0)
    if closed:
        history(y_hist, model.initial_bit_velocity)
    elif callable(torque) or np.ndim(torque) == 0 or isinstance(torque, (str, bytes)):
        torque_input(torque)          # the samples of an array are checked on the grid (their number)
    return Plan(cls, opts, law, steps=n, cells=cells, memory=memory, work=work, stick_tol=stick_tol)


def run(model, torque=None, controller=None, *, T, dt, solver="fast", store_fields=None, stick_tol=1e-12,
        require_strong=False, y_hist=None, warn=True, char_scheme=None, progress: bool | None = None,
        **options) -> SimulationResult:
    """One run (module docstring); the parameters are :func:`drill.simulate`'s."""
    from drill.numerics.progress import loop_bar, progress_flag

    progress = progress_flag(progress)
    plan = check(model, torque, controller, T=T, dt=dt, solver=solver, store_fields=store_fields,
                 stick_tol=stick_tol, require_strong=require_strong, y_hist=y_hist, warn=warn,
                 char_scheme=char_scheme, **options)
    cls, opts, law, stick_tol = plan.plant, plan.options, plan.law, plan.stick_tol
    closed = law is not None

    # -- time grid, plant, loop --------------------------------------------------------------
    grid = law.time_grid(T, dt) if closed else TimeGrid(T, dt)
    kappa = law.prepare(grid) if closed else 0.0
    u_fn = None if closed else torque_input(torque, grid)
    mask = None if closed else field_mask(store_fields, grid)
    with _one_blas_thread():
        wall0, cpu0 = time.perf_counter(), time.process_time()
        plant = cls.from_options(model, grid, impedance=kappa, **opts)
        wall1, cpu1 = time.perf_counter(), time.process_time()
        bar = loop_bar(progress, grid.n, f"simulate ({cls.name}{', closed loop' if closed else ''})")
        with bar if bar is not None else contextlib.nullcontext():   # closed on any exit, Ctrl-C too
            if closed:
                res = run_closed_loop(law, plant, history(y_hist, model.initial_bit_velocity), bar=bar)
            else:
                ol = run_open_loop(plant, u_fn, mask, bar=bar)
        if closed:
            wall2, cpu2 = time.perf_counter(), time.process_time()
            timing = dict(setup_wall_s=wall1 - wall0, setup_cpu_s=cpu1 - cpu0, loop_wall_s=wall2 - wall1,
                          loop_cpu_s=cpu2 - cpu1)
        else:
            timing = dict(setup_wall_s=wall1 - wall0 + ol.setup_wall_s, setup_cpu_s=cpu1 - cpu0 + ol.setup_cpu_s,
                          loop_wall_s=ol.loop_wall_s, loop_cpu_s=ol.loop_cpu_s)
    if not closed:
        rec = ol.record
        fields = None
        if mask is not None:
            g = plant.staggered
            fields = {"xi_nodes": g.xi_nodes.copy(), "xi_cells": g.xi_cells.copy(), "times": grid.t[mask].copy(),
                      "tau": np.array(rec.taus), "velocity": np.array(rec.vels)}
        res = SimulationResult(t=grid.t, y=rec.y, z=rec.z, u=rec.u, fields=fields, energy=ol.energy)
        timing.update(newton_iterations=ol.iterations,
                      strong_compatible=bool(model.compatibility(rec.u[0])["strong"]))
    res.stick_tol = stick_tol
    res.sticking_intervals = sticking_intervals(res.t, res.y, stick_tol)
    res.params = _params(res.params, model, grid, plant, solver, dt, timing, law)
    return res


def _params(base: dict | None, model, grid: TimeGrid, plant: Plant, solver, dt, timing: dict, law) -> dict:
    """``result.params`` of every run, built here only: the model's parameters (flat in open loop,
    under ``"model"`` in closed loop, beside ``"controller"``), the grid (T, dt = h, dt_requested,
    steps), the solver and plant, the timings (setup and loop, CPU and wall; ``wall_s`` both), the
    plant's own entries (:meth:`Plant.params`: scheme, cells, layering, ...) and, in closed loop,
    how the delay is resolved."""
    p = dict(base or {})
    if law is None:
        p.update(model.parameters())
    else:
        p.update(model=model.parameters(), controller=law.summary(), exact_delay=grid.exact_delay,
                 delay_handling="index shift" if grid.exact_delay else "linear interpolation")
    p.update(T=float(grid.T), dt=float(grid.h), dt_requested=float(real_number("dt", dt)), steps=grid.n,
             solver=solver if isinstance(solver, str) else type(plant).__name__, plant=type(plant).__name__)
    p.update(timing)
    p["wall_s"] = timing["setup_wall_s"] + timing["loop_wall_s"]
    p.update(plant.params())
    p["cells"] = plant.cells
    return p


# ----------------------------------------------------------------------------------------------
def run_closed_loop(law, plant: Plant, y_hist: Callable[[float], float], bar=None) -> SimulationResult:
    """The one closed loop of every controller (the protocol of :mod:`drill.control.protocol`):
    v_k = ``law.input`` at t_k, ``plant.step(k, v_k)`` (the :class:`drill.numerics.plant.Plant`
    contract, u_k = κ z_k + v_k implicit in z_k), ``law.observe`` of the measurements (the bit
    speed only for ``needs_bit_speed``), ``law.monitor`` of the true bit speed.  The steps run
    in the chunks of :func:`drill.numerics.progress.steps`, the progress ``bar`` (or None) moved
    after each.  A :class:`drill.errors.SolverFailure` carries the result up to the failure
    (``exc.result``)."""
    from drill.errors import SolverFailure
    from drill.numerics.progress import steps

    run_law = getattr(type(plant), "run_law", None)      # a plant's compiled closed loop (the layered plant)
    if run_law is not None:
        res = run_law(plant, law, y_hist, bar=bar)
        if res is not None:
            return res
    grid = plant.grid
    n, t = grid.n, grid.t
    y, z, u = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)
    bit = law.needs_bit_speed
    isfinite = math.isfinite
    v0 = law.start(plant, y_hist)
    y[0], z[0], u[0] = plant.start(v0)
    law.observe(0, y[0] if bit else None, z[0], u[0])
    law.monitor(0, t[0], y[0])
    k_done = 0
    try:
        for a, b in steps(1, n + 1, bar):
            for k in range(a, b):
                tk = t[k]
                vk = law.input(k, tk, plant)
                yk, zk, uk = plant.step(k, vk)
                y[k], z[k], u[k] = yk, zk, uk
                law.observe(k, yk if bit else None, zk, uk)
                k_done = k
                if not (isfinite(yk) and isfinite(zk)):
                    raise law.diverged(tk)
                law.monitor(k, tk, yk)
    except SolverFailure as exc:
        exc.result = law.partial(k_done + 1, t, y, z, u)
        exc.time = float(t[min(k_done + 1, n)])
        raise
    return law.result(t, y, z, u)
