"""The closed loop: the drill string (1.1) under a top-drive controller of the protocol
(:mod:`drill.control.protocol`), one loop for all (:func:`drill.numerics.pipeline.run_closed_loop`,
run by the one run pipeline :mod:`drill.numerics.pipeline` behind ``drill.simulate``); under the funnel controller (FC) it is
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
from typing import Callable

import numpy as np

from drill.control.funnel import delay_time_grid
from drill.numerics.layered import CharacteristicGridPlant
from drill.numerics.pipeline import run, run_closed_loop
from drill.result import SimulationResult

__all__ = ["simulate_closed_loop", "run_closed_loop", "port_hamiltonian_loop", "time_grid", "funnel_check", "FunnelCheck",
           "CharacteristicGridPlant"]


time_grid = delay_time_grid  # the closed loop's grid (n, h, exact_delay); defined with the delay checks


def simulate_closed_loop(model, controller, T: float, dt: float, cells: int | None = None,
                         scheme: str | None = None, solver="pde", theta: float | None = None, y_hist=None,
                         store_fields=None, stick_tol: float = 1e-12, warn: bool = True,
                         char_scheme: str | None = None) -> SimulationResult:
    """The closed loop of ``model`` under a top-drive controller on [0, T] (module docstring):
    ``drill.simulate(model, controller=controller, ...)``, the one run pipeline
    (:mod:`drill.numerics.pipeline`), with the closed loop's defaults: ``solver="pde"``, ``cells``
    ceil(ℓ/0.02) (Table 1, dξ = 0.02), ``char_scheme`` the bit scheme of the characteristics plant
    ("midpoint" or "euler").

    Raises :class:`FunnelViolation` (a ``SolverFailure``) with the time and the reason if the error
    reaches the funnel boundary (|e_k| within 1e−12 of 1) or, in measured mode, if the true
    corrected error w leaves ±ψ; a ``SolverFailure`` if the bit velocity becomes non-finite.
    """
    if controller is None:
        raise ValueError("controller must be a drill.FunnelController or a drill.control.protocol.Controller "
                         "(drill.control.controllers: PI, SoftTorque, ZTorque), got NoneType")
    return run(model, None, controller, T=T, dt=dt, solver=solver, store_fields=store_fields, stick_tol=stick_tol,
               y_hist=y_hist, warn=warn, char_scheme=char_scheme, cells=cells, scheme=scheme, theta=theta)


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
        """True when the funnel inequality held: both ratios are < 1."""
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


def port_hamiltonian_loop(system, controller, T: float, dt: float, *, cells: int = 100, input: int = 0,
                output=("right", 0, "flow"), theta: float = 1.0):
    """Run a PI-family controller of :mod:`drill.control.controllers` (its gains kp, ki; the law
    −u = kp(r − z) + ki∫(r − z), implicit through the plant's impedance κ = kp + h ki) on one input
    of a port-Hamiltonian system: the loop of :func:`simulate_closed_loop`
    with a :class:`drill.numerics.phs_plant.PHSPlant`.  Returns the :class:`drill.result.SimulationResult` (y the chosen
    output, z the collocated output, u the applied input, e = r − z the tracking error).

    The funnel controller is refused: its gains and the funnel inequality of Thm 4.1 rest on the
    drill string's structure (a uniform wave equation with the input torque at ξ = 0 and the bit
    inertia at ξ = ℓ, ModelConstants); run it on a drill string with
    ``drill.simulate_closed_loop(model, controller, solver=PHSPlant)``."""
    from drill.control.controllers import PI, LinearLaw
    from drill.numerics.phs_plant import PHSPlant

    if type(controller) is not PI:
        raise ValueError(f"closed_loop runs drill.control.controllers.PI on a general port-Hamiltonian system; "
                         f"{type(controller).__name__} needs the drill string's constants (its tuning rules / "
                         f"Thm 4.1 read a DrillString): use drill.simulate_closed_loop(model, controller, "
                         f"solver=PHSPlant) on a drill string")

    class _Law(LinearLaw):
        def __init__(self, ctrl):             # LinearLaw without the drill string's impedance (summary only)
            self.ctrl, self.kp, self.ki = ctrl, float(ctrl.kp), float(ctrl.ki)
            self.model, self.Z = None, math.nan

        compiled_pi = False                   # PHSPlant has no compiled loop; keep the law's own steps

        def summary(self) -> dict:
            return {"controller": "PI", "kp": self.kp, "ki": self.ki, "kappa": self.kappa}

    law = _Law(controller)
    grid = law.time_grid(T, dt)
    kappa = law.prepare(grid)
    plant = PHSPlant(None, grid, impedance=kappa, system=system, cells=cells, input=input, output=output,
                     theta=theta)
    res = run_closed_loop(law, plant, lambda t: 0.0)
    res.params.update(plant.params())
    return res
