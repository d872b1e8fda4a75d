"""Time marching of the discrete drill string for the studies: the implicit one-step map
:class:`drill.numerics.stepper.Stepper` (each step one resolvent, scheme (2.2)) on the staggered grid
:class:`drill.numerics.grid.StaggeredGrid`, driven directly so that a study can (i) record the full
discrete state x = (τ, L, L_b) at chosen times (energy-norm errors, norm (3.3)) and (ii) close
the top boundary with a rotary-table drive (:class:`RotaryDrive`, stick-slip).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from monotone.numbers import real_number

from drill.budget import check_run
from drill.numerics.inputs import torque_input
from drill.numerics.timegrid import TimeGrid

__all__ = ["RotaryDrive", "March", "march"]


@dataclass(frozen=True)
class RotaryDrive:
    """A rotary table turning at speed Ω that drives the top through a torsional spring k_s and
    damper c_s, with a motor torque limit u_max (stall):

        M(t) = sat_{u_max}( k_s (Ω t − φ(0,t)) + c_s (Ω − z(t)) ),     u = G φ_ξ(0,t) = −M(t)

    (negative torque spins the bit positively, paper (1.1)).  In the step t_{k−1} → t_k the
    spring angle is φ(0,t_k) = φ(0,t_{k−1}) + h z_k, so the unsaturated torque is affine in z_k:
    u_k = −k_s(Ω t_k − φ_{k−1}) − c_s Ω + (k_s h + c_s) z_k, an *implicit* top impedance
    k_s h + c_s ≥ 0 (a dissipative, monotone top condition).  When the trial step's torque
    exceeds u_max the step is redone with u_k = ∓u_max.
    """

    Omega: float
    k_s: float = 1.0
    c_s: float = 0.2
    u_max: float = 1.0

    def __post_init__(self):
        for name, cond in (("Omega", ""), ("k_s", ">= 0"), ("c_s", ">= 0"), ("u_max", "> 0")):
            object.__setattr__(self, name, real_number(f"RotaryDrive.{name}", getattr(self, name), cond=cond))


@dataclass
class March:
    """Output of :func:`march`: time series, sampled states, the grid, cost."""

    t: np.ndarray
    y: np.ndarray
    z: np.ndarray
    u: np.ndarray
    sample_t: np.ndarray
    samples: np.ndarray          # (len(sample_t), dim) discrete states x = (τ, L, L_b)
    grid: Any
    wall_s: float
    iterations: int


def march(model, T: float, dt: float, cells: int, *, torque: Callable | None = None,
          drive: RotaryDrive | None = None, scheme: str = "euler", theta: float = 0.5,
          solver: str = "fast", sample_every: float | None = None) -> March:
    """Integrate the discrete drill string (staggered grid, implicit θ-scheme; θ = 1 is the
    paper's implicit Euler (2.2)) on [0, T] with step dt (T/dt must be an integer) under a top
    torque ``torque(t)`` or a :class:`RotaryDrive`.  States are recorded at multiples of
    ``sample_every`` (which must be a multiple of dt)."""
    from drill.numerics.grid import StaggeredGrid
    from drill.numerics.stepper import Stepper

    if (torque is None) == (drive is None):
        raise ValueError("march needs exactly one of torque= or drive=")
    if drive is not None and not isinstance(drive, RotaryDrive):
        raise ValueError(f"drive must be a RotaryDrive, got {type(drive).__name__}")
    n = _steps(T, dt, "dt")
    every = n if sample_every is None else _steps(sample_every, dt, "dt (sample_every / dt)")
    if n % every:
        raise ValueError(f"sample_every must divide T: T/sample_every = {T / sample_every:.12g}")
    model.check_step(T / n, cells)   # the checks of every run (drill.numerics.pipeline), before allocation:
    check_run(cells, n, n // every + 1)   # the step is not singular; memory (the samples) and work
    u_fn = None if torque is None else torque_input(torque)
    g = StaggeredGrid(model, cells)
    st = Stepper(g, scheme=scheme, theta=theta, solver=solver)
    h = T / n
    y = np.empty(n + 1)
    z = np.empty(n + 1)
    u = np.empty(n + 1)
    samples = np.empty((n // every + 1, g.dim))
    if drive is None:
        s = st.initial_state(u0=u_fn(0.0))
    else:
        s = st.initial_state(u0=-_sat(drive.c_s * drive.Omega, drive.u_max))
    y[0], z[0], u[0] = s.y, s.z, s.traction
    samples[0] = s.x
    phi_top = 0.0
    its = 0
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        tk = k * h
        if drive is None:
            s = st.step(s, tk, u_fn(tk))
        else:
            imp = drive.k_s * h + drive.c_s
            trial = st.step(s, tk, -drive.k_s * (drive.Omega * tk - phi_top) - drive.c_s * drive.Omega,
                            impedance=imp)
            if abs(trial.traction) > drive.u_max:
                trial = st.step(s, tk, math.copysign(drive.u_max, trial.traction))
            s = trial
            phi_top += h * s.z
        its += s.iterations
        y[k], z[k], u[k] = s.y, s.z, s.traction
        if k % every == 0:
            samples[k // every] = s.x
    wall = time.perf_counter() - t0
    return March(t=h * np.arange(n + 1), y=y, z=z, u=u, sample_t=h * every * np.arange(n // every + 1),
                 samples=samples, grid=g, wall_s=wall, iterations=its)


def _sat(x: float, m: float) -> float:
    return max(-m, min(m, x))


def _steps(T: float, dt: float, what: str) -> int:
    """T/dt, validated by :meth:`drill.numerics.timegrid.TimeGrid.step_count` (T an integer multiple of dt)."""
    return TimeGrid.step_count(T, dt, rule="exact", what=what)[2]
