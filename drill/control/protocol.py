"""The controller protocol of the closed loop: what every top-drive controller implements so that
one loop (:func:`drill.control.closed_loop.simulate_closed_loop`) runs it on every plant of the
:class:`drill.numerics.plant.Plant` contract (the PDE plant, the characteristics plant, the
characteristic-grid plant).

Sign convention (paper (1.1), docs/architecture.md): the top traction is u = G φ_ξ(0, t); the
power supplied at the top is −u z, so the motor torque that spins the string positively is −u.

A :class:`Controller` is the design (its parameters in the model's units); :meth:`Controller.bind`
resolves it for one model and returns a :class:`ControlLaw`, the per-step state machine:

* ``law.time_grid(T, dt)``: the closed loop's :class:`~drill.numerics.timegrid.TimeGrid`;
* ``law.prepare(grid)``: the top impedance κ >= 0 the plant is built with (``law.kappa``): the
  plant applies u_k = κ z_k + v_k *implicitly in z_k*, so a linear controller u = κ_c z + v_c is
  implicit exactly by κ = κ_c (and z_k = z0 + s v_k, :meth:`Plant.top_response`, is available on
  the characteristics plants for controllers that need the affine map before choosing v_k);
* ``law.start(plant, y_hist) -> v0`` and ``law.observe(0, y0, z0, u0)``;
* each step k = 1..n: ``v_k = law.input(k, t_k, plant)`` from what the controller may measure
  (its own past observations), ``plant.step(k, v_k)``, then ``law.observe(k, y_k, z_k, u_k)``;
  the loop passes the bit speed y_k only to controllers with ``needs_bit_speed = True`` (None
  otherwise); ``law.monitor(k, y_k)`` sees the true bit speed for checks only (never control);
* ``law.result(t, y, z, u)``: the :class:`~drill.result.SimulationResult` with the controller's
  signals; ``law.partial(k_done, t, y, z, u)`` the result up to a failure; ``law.summary()``.
"""
from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from drill.numerics.timegrid import TimeGrid

__all__ = ["Controller", "ControlLaw"]


class ControlLaw:
    """A controller bound to one model (module docstring): the state of the controller and its
    update per step.  Subclasses implement :meth:`prepare`, :meth:`start`, :meth:`input`,
    :meth:`observe` and :meth:`result`."""

    #: the top impedance κ >= 0 the plant applies implicitly (u_k = κ z_k + v_k)
    kappa: float = 0.0
    needs_bit_speed: bool = False
    #: bytes the law keeps per time step beyond the plant's record (the run's budget adds them,
    #: :func:`drill.budget.check_run` through the pipeline's plan)
    bytes_per_step: float = 0.0

    def time_grid(self, T: float, dt: float) -> TimeGrid:
        """The closed loop's time grid t_k = k h, h = T/ceil(T/dt)."""
        return TimeGrid(T, dt, dt_above_T="one step")

    def prepare(self, grid: TimeGrid) -> float:
        """Fix the step-dependent constants on ``grid``; return (and set) :attr:`kappa`."""
        raise NotImplementedError

    def start(self, plant, y_hist: Callable[[float], float]) -> float:
        """Reset the state for a run on ``plant``; return the first input v_0."""
        raise NotImplementedError

    def input(self, k: int, t: float, plant) -> float:
        """The input v_k of the step to t_k (the applied torque is u_k = κ z_k + v_k)."""
        raise NotImplementedError

    def observe(self, k: int, y: Optional[float], z: float, u: float) -> None:
        """Record the measurements after the step to t_k (y is None unless ``needs_bit_speed``)."""
        raise NotImplementedError

    def monitor(self, k: int, t: float, y: float) -> None:
        """A check on the true bit speed (no influence on the control); default none."""

    def diverged(self, t: float) -> Exception:
        """The failure to raise when the bit or top velocity became non-finite at ``t``."""
        from drill.errors import SolverFailure

        return SolverFailure(f"closed loop diverged at t = {t:.6g} (non-finite bit or top velocity)")

    def result(self, t: np.ndarray, y: np.ndarray, z: np.ndarray, u: np.ndarray):
        """The SimulationResult of the closed loop from the recorded t, y, z, u and the controller's own
        signals (every subclass implements it)."""
        raise NotImplementedError

    def partial(self, m: int, t: np.ndarray, y: np.ndarray, z: np.ndarray, u: np.ndarray):
        """The result on the first ``m`` samples (after a failure)."""
        return self.result(t[:m], y[:m], z[:m], u[:m])

    def summary(self) -> dict:
        """The controller's key numbers for summaries (gains, targets; empty by default)."""
        return {}


class Controller:
    """A top-drive controller of the closed loop (module docstring).  ``needs_bit_speed``: True
    for a controller that measures the bit speed (the funnel controller in oracle mode); the
    industrial controllers measure the top only."""

    needs_bit_speed: bool = False
    name: str = "controller"

    def law(self, model, T: float = 10.0, warn: bool = True) -> ControlLaw:
        """The :class:`ControlLaw` of this controller on ``model`` (a fresh state per run)."""
        raise NotImplementedError
