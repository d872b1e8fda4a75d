"""The one interface of everything that advances the drill string by a step, and the one
registry of solver names (modelled on SciPy's ``OdeSolver`` / ``solve_ivp``).

A **plant** integrates the drill string (1.1) on a :class:`drill.numerics.timegrid.TimeGrid`, one step
t_{k−1} → t_k at a time, under the top condition

    σ_top(t_k) = G φ_ξ(0, t_k) = κ z_k + v_k        (z_k = φ_t(0, t_k), the top velocity)

with a constant top impedance κ >= 0 given at construction (κ = 0: the open loop, v = the torque
u; κ > 0: the funnel loop (4.3), whose non-reflecting feedback κ = G/c is implicit in z_k).

Contract (:class:`Plant`)
-------------------------
* ``Plant(model, grid, *, impedance=0.0, **options)``: builds the discretisation; every option is
  a keyword argument of the class (no option dicts); bad input -> ValueError.
* :meth:`Plant.start` ``(v0) -> (y0, z0, u0)``: the state at t_0 = 0 with the input v0.
* :meth:`Plant.step` ``(k, v) -> (y_k, z_k, u_k)``: public; checks that the plant was started
  and that v is finite, calls :meth:`Plant._step_impl` (what a method implements, and only
  that: advance from t_{k−1} to ``grid.t[k]`` with the input v, return the bit velocity, the top
  velocity and the applied top traction u_k = κ z_k + v) and counts the step (``plant.k``).
* :meth:`Plant.top_response` ``(k) -> (z0, s)`` (optional): the exact affine map z_k = z0 + s v_k
  known *before* v_k is chosen (the measured funnel loop needs it); default: NotImplementedError.
* :meth:`Plant.run` ``(u_fn, rec)``: steps 1..n of the open loop with v_k = u_fn(t_k), writing
  into a :class:`Record`, in the chunks of :meth:`Record.chunks` (the progress bar moves after
  each); the default loops :meth:`step` and reads :meth:`step_energy`; a plant with a compiled
  loop overrides it with the same effect.
* :meth:`Plant.energy_balance` ``(rec)`` and :meth:`Plant.params` for the result.

Options
-------
Each plant class declares the keyword options its constructor takes (:attr:`Plant.options`, a
tuple of names; a class that does not declare them is read from its constructor's signature).
The run pipeline (:func:`drill.simulate`) builds every plant by :meth:`Plant.from_options`: the
declared options are passed, the others dropped with a :class:`PlantOptionWarning` (as SciPy's
solvers warn about extraneous options), so the pipeline needs no ladder over plant types and a
user's plant (:func:`register_solver`, or a class passed as ``solver=``) receives its options.
:meth:`Plant.size` is the plant's part of the checks before allocation: the number of cells the
memory and work budget (:func:`drill.budget.check_run`) is evaluated with, and the plant's own
step checks (the PDE plant: :meth:`DrillString.check_step`).

Registry
--------
:data:`SOLVERS` maps every solver name of every entry point (``drill.simulate``, the closed loop,
the CLI) to a plant class and its fixed options: "fast" (= "pde"), "clarabel", "monotone" (the
staggered PDE stepper, :class:`PDEPlant`, with that step solver), "characteristics"
(:class:`drill.numerics.characteristics.CharacteristicsPlant`; with distributed friction, in the closed
loop, the characteristic-grid plant :class:`drill.numerics.layered.CharacteristicGridPlant`, the
one-section layered plant) and "layered" (:class:`drill.numerics.layered.LayeredPlant`, exact
transport on piecewise-constant strings).  :func:`plant_class` resolves a name (or accepts a
:class:`Plant` subclass, as ``solve_ivp`` accepts a user ``OdeSolver``); an unknown name is a
ValueError listing the names.
"""
from __future__ import annotations

import inspect
import math
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from monotone.numbers import integer, real_number

from drill.errors import user_stacklevel
from drill.numerics.state import check_finite_record
from drill.numerics.timegrid import TimeGrid

__all__ = ["Plant", "PDEPlant", "PlantOptionWarning", "Record", "OpenLoopRun", "run_open_loop", "SOLVERS",
           "register_solver", "plant_class", "solver_names", "known_options", "travel_time"]


class PlantOptionWarning(UserWarning):
    """An option was given to a plant that does not take it; the option was ignored."""


def travel_time(model) -> float:
    """The travel time ∫₀^ℓ sqrt(ρ/G) dξ of a wave along ``model`` (ω = ℓ/c for a uniform string;
    the sum over the sections for a sectioned one; the trapezoidal rule on 1025 points else)."""
    secs = getattr(model, "sections", None)
    if secs:
        return float(sum(s.length * math.sqrt(s.density / s.shear_modulus) for s in secs))
    xi = np.linspace(0.0, model.length, 1025)
    slow = np.sqrt(np.asarray(model.density(xi), float) / np.asarray(model.shear_modulus(xi), float))
    return float(np.sum(0.5 * (slow[1:] + slow[:-1]) * np.diff(xi)))


@dataclass
class Record:
    """The arrays an open-loop run fills at every sample k = 0..n: y, z, u (the applied top
    traction), the stored energy ½‖x_k‖², the energy supplied and dissipated in the step ending
    at t_k, and the fields (τ_k, v_k) at the samples where ``mask`` is True; ``bar``: the run's
    progress bar (:mod:`drill.numerics.progress`), moved by :meth:`chunks`."""

    t: list
    y: np.ndarray
    z: np.ndarray
    u: np.ndarray
    stored: np.ndarray
    supplied: np.ndarray
    dissipated: np.ndarray
    mask: np.ndarray | None = None
    taus: list = field(default_factory=list)
    vels: list = field(default_factory=list)
    bar: object = None

    @classmethod
    def allocate(cls, grid: TimeGrid, mask: np.ndarray | None = None) -> "Record":
        n = grid.n + 1
        return cls(grid.t.tolist(), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.zeros(n), np.zeros(n),
                   mask)

    def chunks(self):
        """The chunks (a, b) of the steps 1..n a plant's :meth:`Plant.run` takes in turn (steps a..b−1),
        each followed by the bar's update (:func:`drill.numerics.progress.steps`)."""
        from drill.numerics.progress import steps

        return steps(1, len(self.t), self.bar)

    @property
    def fields(self):
        """(mask, taus, vels) for the compiled loops, or None."""
        return None if self.mask is None else (self.mask, self.taus, self.vels)


class Plant:
    """A one-step integrator of the drill string on a :class:`TimeGrid` (module docstring).

    Subclasses implement ``__init__`` (calling ``Plant.__init__``), :meth:`start` and
    :meth:`_step_impl`; optionally :meth:`top_response`, :meth:`step_energy`, :meth:`fields`,
    :meth:`run`, :meth:`energy_balance`, :meth:`params`.  ``cells`` is the number of grid cells
    (None for a grid-free method)."""

    #: the registry name of the plant (set by subclasses)
    name = "plant"
    cells: int | None = None
    #: the keyword options of the constructor besides ``impedance`` (module docstring, "Options");
    #: None: read from the constructor's signature (all options when it takes ``**options``)
    options: tuple[str, ...] | None = None
    #: bytes recorded per time step (the memory budget, :func:`drill.budget.check_run`)
    bytes_per_step: float | None = None

    def __init__(self, model, grid: TimeGrid, *, impedance: float = 0.0):
        if not isinstance(grid, TimeGrid):
            raise ValueError(f"grid must be a drill.numerics.timegrid.TimeGrid, got {type(grid).__name__}")
        kappa = real_number("impedance", impedance, cond=">= 0")   # a dissipative top feedback
        self.model, self.grid, self.kappa = model, grid, kappa
        self.h = grid.h
        self.k = -1                       # index of the last sample computed (-1: not started)

    # -- construction from options (the run pipeline) ----------------------------------------
    @classmethod
    def declared_options(cls) -> tuple[str, ...] | None:
        """The option names this class takes: its own :attr:`options`, else the keyword
        parameters of its constructor (None: it takes any, ``**options``)."""
        if cls.__dict__.get("options") is not None:
            return tuple(cls.__dict__["options"])
        params = inspect.signature(cls.__init__).parameters.values()
        if any(p.kind is p.VAR_KEYWORD for p in params):
            return None
        return tuple(p.name for p in params if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
                     and p.name not in ("self", "model", "grid", "impedance"))

    @classmethod
    def take_options(cls, options: dict, *, warn: bool = True) -> dict:
        """The entries of ``options`` this class declares; the others are dropped, with a
        :class:`PlantOptionWarning` naming them (``warn``)."""
        decl = cls.declared_options()
        if decl is None:
            return dict(options)
        rest = sorted(k for k in options if k not in decl)
        if rest and warn:
            warnings.warn(f"the {cls.__name__} plant takes no option {', '.join(rest)} (ignored; its options: "
                          f"{', '.join(decl) or 'none'})", PlantOptionWarning, stacklevel=user_stacklevel())
        return {k: v for k, v in options.items() if k in decl}

    @classmethod
    def from_options(cls, model, grid: TimeGrid, *, impedance: float = 0.0, **options) -> "Plant":
        """The plant built from ``options``: those it declares (:meth:`take_options`)."""
        return cls(model, grid, impedance=impedance, **cls.take_options(options))

    @classmethod
    def size(cls, model, h: float, options: dict, *, closed_loop: bool = False) -> int:
        """The checks of a run with step ``h`` before anything is allocated; returns the number
        of cells its memory and work are budgeted with.  Default: the option ``cells`` if given,
        else one cell per step of travel time (∫ sqrt(ρ/G)/h, the grid-free methods keep that many
        samples of the travelling waves)."""
        cells = options.get("cells")
        if cells is not None:
            return integer("cells", cells, cond=">= 1")
        return max(1, int(math.ceil(travel_time(model) / h)))

    # -- the contract ------------------------------------------------------------------------
    def start(self, v0: float) -> tuple[float, float, float]:
        """The state at t_0 = 0 with the top input v0: returns (y0, z0, u0)."""
        raise NotImplementedError

    def _step_impl(self, k: int, v: float) -> tuple[float, float, float]:
        """Advance from t_{k−1} to ``grid.t[k]`` with the top input v; return (y_k, z_k, u_k)."""
        raise NotImplementedError

    def step(self, k: int, v: float) -> tuple[float, float, float]:
        """The step to sample k with the top input v (the bookkeeping of every plant, once)."""
        if self.k < 0:
            raise ValueError(f"{type(self).__name__}: start(v0) must be called before step")
        if not (isinstance(v, float) and math.isfinite(v)):   # the fast path: a finite float (np.float64 too)
            v = real_number(f"the top input v at t = {self.grid.t[k]:.6g}", v)
        out = self._step_impl(k, v)
        self.k = k
        return out

    def top_response(self, k: int) -> tuple[float, float]:
        """(z0, s) with z_k = z0 + s v_k exactly, before v_k is chosen (measured funnel loop)."""
        raise NotImplementedError(f"{type(self).__name__} has no exact top response z_k(v_k)")

    def step_energy(self) -> tuple[float, float, float, int]:
        """(stored ½‖x_k‖², supplied, dissipated, iterations) of the last step (or of the start)."""
        raise NotImplementedError(f"{type(self).__name__} does not report the energy per step")

    def fields(self) -> tuple[np.ndarray, np.ndarray]:
        """(τ_k, v_k) on the plant's grid at the current sample."""
        raise ValueError(f"store_fields is not supported by the {self.name} solver")

    # -- the open loop -----------------------------------------------------------------------
    def run(self, u_fn: Callable[[float], float], rec: Record) -> int:
        """Steps k = 1..n with v_k = u_fn(t_k), filling ``rec``; returns the Newton iterations."""
        isfinite = math.isfinite
        t = rec.t
        its = 0
        for a, b in rec.chunks():
            for k in range(a, b):
                tk = t[k]
                uk = float(u_fn(tk))
                if not isfinite(uk):
                    raise ValueError(f"torque({tk:g}) = {uk} is not finite")
                rec.y[k], rec.z[k], rec.u[k] = self.step(k, uk)
                rec.stored[k], rec.supplied[k], rec.dissipated[k], it = self.step_energy()
                its += it
                if rec.mask is not None and rec.mask[k]:
                    tau, vel = self.fields()
                    rec.taus.append(tau)
                    rec.vels.append(vel)
        return its

    def energy_balance(self, rec: Record):
        """The :class:`drill.result.EnergyBalance` of an open-loop run: stored, supplied and
        friction work summed over the steps, the numerical dissipation the remainder."""
        from drill.result import EnergyBalance

        supplied, fric = np.cumsum(rec.supplied), np.cumsum(rec.dissipated)   # sequential sums
        numerical = supplied - fric - (rec.stored - rec.stored[0])
        return EnergyBalance(stored=rec.stored, supplied=supplied, dissipated_friction=fric,
                             numerical_dissipation=numerical)

    def params(self) -> dict:
        """Plant-specific entries of ``result.params``."""
        return {}


# ----------------------------------------------------------------------------------------------
class PDEPlant(Plant):
    """The staggered implicit stepper (:class:`drill.numerics.stepper.Stepper`, scheme (2.2) / θ-scheme)
    with the implicit top condition σ_top,k = κ z_k + v_k (the stepper's ``impedance`` = κ, input
    v_k).  ``step_solver="fast"`` runs the compiled loop :meth:`Stepper.compile`; "clarabel" and
    "monotone" the pure :meth:`Stepper.step` with that solver.  ``cells`` defaults to
    ceil(ℓ/0.02) (Table 1, Δξ = 0.02)."""

    name = "pde"
    options = ("cells", "scheme", "theta", "step_solver")

    @classmethod
    def size(cls, model, h: float, options: dict, *, closed_loop: bool = False) -> int:
        """The cells of the staggered grid (the open loop asks for them; the closed loop defaults
        to ceil(ℓ/0.02)), checked with the step: the implicit step is not numerically singular
        (:meth:`DrillString.check_step`)."""
        cells = options.get("cells")
        if cells is None and not closed_loop:
            raise ValueError("cells (the number of grid cells) must be given for the staggered PDE grid "
                             "(solver 'fast', 'pde', 'clarabel' or 'monotone'); only solver='layered' and "
                             "'characteristics' derive their grid from dt")
        if cells is None:
            cells = max(2, int(math.ceil(model.length / 0.02 - 1e-9)))
        model.check_step(h, cells)
        return int(cells)

    def __init__(self, model, grid: TimeGrid, *, impedance: float = 0.0, cells: int | None = None,
                 scheme: str = "euler", theta: float = 0.5, step_solver: str = "fast"):
        from drill.numerics.grid import StaggeredGrid
        from drill.numerics.stepper import Stepper

        super().__init__(model, grid, impedance=impedance)
        theta = real_number("theta", theta, kind="a number", finite=False)   # the stepper checks the range
        if cells is None:
            cells = max(2, int(math.ceil(model.length / 0.02 - 1e-9)))
        self.staggered = StaggeredGrid(model, cells)
        self.cells = self.staggered.N
        self.st = Stepper(self.staggered, scheme=scheme, theta=theta, solver=step_solver)
        self.state = None
        self._lean = None
        self._t = grid.t.tolist()

    def start(self, v0: float) -> tuple[float, float, float]:
        self.state = self.st.initial_state(t0=0.0, u0=v0, impedance=self.kappa)
        if self.st.solver == "fast":
            self._lean = self.st.compile(self.h, self.kappa)
            self._lean.reset(self.state)
        self.k = 0
        return self.state.y, self.state.z, self.state.traction

    def _step_impl(self, k: int, v: float) -> tuple[float, float, float]:
        if self._lean is not None:
            return self._lean.step(self._t[k], v)
        self.state = self.st.step(self.state, self._t[k], v, impedance=self.kappa)
        return self.state.y, self.state.z, self.state.traction

    def step_energy(self) -> tuple[float, float, float, int]:
        if self._lean is not None and self.k > 0:
            L = self._lean
            return L.stored, L.supplied, L.dissipated, L.iterations
        s = self.state
        x = s.x
        return 0.5 * float(np.dot(self.staggered.X.weights, x * x)), s.supplied, s.dissipated, s.iterations

    def fields(self) -> tuple[np.ndarray, np.ndarray]:
        if self._lean is not None and self.k > 0:
            return self._lean.strains(), self._lean.velocities()
        return self.state.x[:self.cells].copy(), self.state.v.copy()

    def run(self, u_fn: Callable[[float], float], rec: Record) -> int:
        """The compiled loop (:meth:`drill.numerics.fastloop.LeanLoop.run`) for ``step_solver="fast"``,
        chunk by chunk (:meth:`Record.chunks`): the lean loop keeps its state between calls, each
        call gets the times t_{a−1}..t_{b−1} and views of the arrays from index a − 1."""
        if self._lean is None:
            return super().run(u_fn, rec)
        its = 0
        run, t, mask = self._lean.run, rec.t, rec.mask
        for a, b in rec.chunks():
            i = a - 1
            its += run(t[i:b], u_fn, rec.y[i:b], rec.z[i:b], rec.u[i:b], rec.stored[i:b], rec.supplied[i:b],
                       rec.dissipated[i:b], None if mask is None else (mask[i:b], rec.taus, rec.vels))
            self.k = b - 1
        return its

    def params(self) -> dict:
        out = {"cells": self.cells, "scheme": self.st.scheme, "theta": self.st.theta,
               "loop": "lean" if self._lean is not None else "stepper"}
        if self._lean is not None:          # Newton iterations per step: median, max, total
            out.update(self._lean.iteration_stats())
        if self.st.friction is not None:    # which solver took the steps with distributed friction
            c = self.st.friction.newton_counts
            out.update({f"fd_{k}": int(c[k]) for k in ("picard_steps", "newton_steps", "newton_handover_steps",
                                                        "banded_steps", "newton_solves", "newton_factorisations")})
        return out


# ----------------------------------------------------------------------------------------------
# the registry of solver names
# ----------------------------------------------------------------------------------------------
#: name -> (plant class, fixed options); every entry point resolves its ``solver=`` here
#: (a class, or "module:Class" imported on first use: the plants of other modules build on this one)
SOLVERS: dict[str, tuple[type | str, dict]] = {
    "fast": (PDEPlant, {"step_solver": "fast"}),
    "pde": (PDEPlant, {"step_solver": "fast"}),
    "clarabel": (PDEPlant, {"step_solver": "clarabel"}),
    "monotone": (PDEPlant, {"step_solver": "monotone"}),
    "characteristics": ("drill.numerics.characteristics:CharacteristicsPlant", {}),
    "layered": ("drill.numerics.layered:LayeredPlant", {}),
}


def register_solver(name: str, cls: type, **options) -> None:
    """Add (or replace) a solver name: ``cls`` a :class:`Plant` subclass, ``options`` fixed
    keyword arguments of its constructor (the run's options, e.g. ``cells``, are passed too:
    those ``cls`` declares, :meth:`Plant.take_options`)."""
    if not (isinstance(cls, type) and issubclass(cls, Plant)):
        raise ValueError(f"a solver must be a drill.numerics.plant.Plant subclass, got {cls!r}")
    if not isinstance(name, str) or not name:
        raise ValueError(f"a solver name must be a non-empty string, got {name!r}")
    SOLVERS[name] = (cls, dict(options))


def known_options() -> set[str]:
    """Every option name some registered plant declares (a name no plant takes is a typo)."""
    names: set[str] = set()
    for solver in SOLVERS:
        decl = plant_class(solver)[0].declared_options()
        names.update(decl or ())
    return names


def solver_names() -> tuple[str, ...]:
    """Every registered solver name."""
    return tuple(SOLVERS)


def plant_class(solver) -> tuple[type, dict]:
    """(plant class, fixed options) of a solver name, or of a :class:`Plant` subclass given
    directly; an unknown name is a ValueError listing the names."""
    if isinstance(solver, type) and issubclass(solver, Plant):
        return solver, {}
    if isinstance(solver, str) and solver in SOLVERS:
        cls, opts = SOLVERS[solver]
        if isinstance(cls, str):
            import importlib

            mod, _, attr = cls.partition(":")
            cls = getattr(importlib.import_module(mod), attr)
        return cls, dict(opts)
    names = ", ".join(repr(s) for s in SOLVERS)
    raise ValueError(f"solver must be one of {names} (or a drill.numerics.plant.Plant subclass), got {solver!r}")


# ----------------------------------------------------------------------------------------------
# the open-loop driver: one loop, one bookkeeping, for every plant
# ----------------------------------------------------------------------------------------------
@dataclass
class OpenLoopRun:
    """What :func:`run_open_loop` returns: the :class:`Record`, the energy balance, the Newton
    iterations, and the CPU / wall times of the start (``setup_*``) and of the loop (``loop_*``)."""

    record: Record
    energy: object
    iterations: int
    setup_cpu_s: float
    setup_wall_s: float
    loop_cpu_s: float
    loop_wall_s: float


def run_open_loop(plant: Plant, u_fn: Callable[[float], float], mask: np.ndarray | None = None,
                  bar=None) -> OpenLoopRun:
    """Drive ``plant`` in open loop on its grid: v_k = u_fn(t_k) (``u_fn(0)`` starts it), the
    fields (τ_k, v_k) recorded where ``mask`` is True, the progress ``bar`` (or None) moved after
    each chunk of steps; returns an :class:`OpenLoopRun`."""
    import time

    wall0, cpu0 = time.perf_counter(), time.process_time()
    rec = Record.allocate(plant.grid, mask)
    rec.bar = bar
    u0 = float(u_fn(0.0))
    if not math.isfinite(u0):
        raise ValueError(f"torque(0) must be finite, got {u0}")
    rec.y[0], rec.z[0], rec.u[0] = plant.start(u0)
    try:
        rec.stored[0] = plant.step_energy()[0]
    except NotImplementedError:
        rec.stored[0] = math.nan               # a plant that reports its energy at the end
    if mask is not None and mask[0]:
        tau, vel = plant.fields()
        rec.taus.append(tau)
        rec.vels.append(vel)
    wall1, cpu1 = time.perf_counter(), time.process_time()
    its = plant.run(u_fn, rec)
    energy = plant.energy_balance(rec)
    check_finite_record(rec.t, {"bit velocity y": rec.y, "top velocity z": rec.z, "torque u": rec.u}, energy)
    wall2, cpu2 = time.perf_counter(), time.process_time()
    return OpenLoopRun(rec, energy, its, cpu1 - cpu0, wall1 - wall0, cpu2 - cpu1, wall2 - wall1)
