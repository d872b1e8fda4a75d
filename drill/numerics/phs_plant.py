"""A discretised port-Hamiltonian system (:mod:`monotone.phs`) as a :class:`drill.numerics.plant.Plant`,
so that the controllers of :mod:`drill.control` drive one of its boundary inputs (issue 27).

The plant contract (:mod:`drill.numerics.plant`): ``step(k, v) -> (y_k, z_k, u_k)`` with the
applied input u_k = κ z_k + v_k implicit in z_k.  Here

* u is the chosen control input of the system (``input``: its index in ``system.inputs``, an
  Effort or Flow port with input=True), the others held at 0;
* z = −gᵀx is that input's collocated output with the drill string's sign (the supplied power is
  −u z; for an Effort input at ξ = 0 of a pair with κ_pair = 1 it is the flow there — the top
  velocity of the drill string);
* y is the chosen boundary output (``output = (end, pair, "flow" | "effort")``; default the flow
  at the right end of pair 0 — the bit velocity of the drill string).

``model``: a :class:`drill.model.drill_string.DrillString` (then the system is built from it by
:func:`monotone.phs.examples.drill_string.drill_string`: ``drill.simulate_closed_loop(model,
controller, ..., solver=PHSPlant)`` runs every controller of drill.control, the funnel
controller included, on the string through the declarative layer) or None with ``system`` given.
For other systems :func:`drill.control.closed_loop.port_hamiltonian_loop` runs the PI family's law (its gains; the funnel controller
of Thm 4.1 is refused there with the reason: its constants come from the drill string's structure).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from drill.numerics.plant import Plant
from drill.numerics.timegrid import TimeGrid
from monotone.phs import PHSStepper, PortHamiltonianSystem, StaggeredPHS
from monotone.phs.description import Effort, Flow

__all__ = ["PHSPlant", "system_of"]


def system_of(model) -> PortHamiltonianSystem:
    """The drill string ``model`` as a :class:`PortHamiltonianSystem` (example A)."""
    from monotone.phs.examples.drill_string import drill_string

    return drill_string(model.length, model.density, model.shear_modulus, model.bit_inertia, model.Gamma,
                        model.bit_friction, model.distributed_friction, top_inertia=model.top_inertia,
                        breakpoints=model.breakpoints)


class PHSPlant(Plant):
    """A :class:`StaggeredPHS` stepped by :class:`PHSStepper` behind the plant contract (module docstring).

    Parameters: ``model`` (a DrillString or None), ``grid`` (TimeGrid), ``impedance`` κ >= 0,
    ``system`` (a PortHamiltonianSystem or a StaggeredPHS; default from the model), ``cells``
    (default: ceil(ℓ/0.02) for a drill string, else 100), ``input`` (index of the controlled input),
    ``output`` ((end, pair, "flow"/"effort")), ``theta`` (1: implicit Euler), ``tol``."""

    name = "phs"

    def __init__(self, model, grid: TimeGrid, *, impedance: float = 0.0, system=None, cells: int | None = None,
                 input: int = 0, output=("right", 0, "flow"), theta: float = 1.0, scheme: str | None = None,
                 tol: float = 1e-12):
        super().__init__(model, grid, impedance=impedance)
        if system is None:
            if model is None:
                raise ValueError("PHSPlant needs a system (PortHamiltonianSystem or StaggeredPHS) or a DrillString model")
            system = system_of(model)
        if isinstance(system, PortHamiltonianSystem):
            if cells is None:
                cells = max(2, int(math.ceil(system.length / 0.02 - 1e-9))) if model is not None else 100
            disc = StaggeredPHS(system, cells)
        elif isinstance(system, StaggeredPHS):
            disc = system
        else:
            raise ValueError(f"system must be a PortHamiltonianSystem or a StaggeredPHS, got {type(system).__name__}")
        if scheme is not None:               # drill's names: "euler" (θ = 1) or "theta" (θ as given)
            if scheme not in ("euler", "theta"):
                raise ValueError(f"scheme must be 'euler' or 'theta', got {scheme!r}")
            theta = 1.0 if scheme == "euler" else theta
        self.disc = disc
        self.cells = disc.N
        m = disc.m
        if not (isinstance(input, (int, np.integer)) and 0 <= input < m):
            raise ValueError(f"input must be an index 0..{m - 1} of the system's inputs {disc.inputs}, got {input!r}")
        self.input = int(input)
        end, pair, kind = output
        if end not in ("left", "right") or not (0 <= int(pair) < disc.k) or kind not in ("flow", "effort"):
            raise ValueError(f"output must be (end 'left'/'right', pair 0..{disc.k - 1}, 'flow'/'effort'), got {output!r}")
        if kind == "effort":
            port = (disc.system.left if end == "left" else disc.system.right)[int(pair)]
            if not (type(port).__name__ == "Capacitor"):
                raise ValueError("output 'effort' is implemented for Capacitor ports (a lumped effort state); "
                                 "use a flow output")
        self.output = (end, int(pair), kind)
        kap = np.zeros(m)
        kap[self.input] = self.kappa
        self.st = PHSStepper(disc, theta, tol=tol, impedance=kap)
        self.theta = self.st.theta
        self._t = grid.t
        self._energy = (0.0, 0.0, 0.0, 0)
        self._A = np.concatenate([disc.A_Q, disc.A_P])
        self._g = np.vstack([disc.g_Q, disc.g_P])

    def _y_of(self, y: np.ndarray) -> float:
        end, pair, kind = self.output
        d = self.disc
        if kind == "effort":
            return float(y[d.cap_index[(end, pair)]])
        j = 0 if end == "left" else d.N
        i = d.p_index[j, pair]
        if i < 0:
            raise ValueError("the output flow is prescribed by a Flow port")
        return float(y[d.nQ + i])

    def initial_state(self) -> np.ndarray:
        """The drill string's initial data (strain, velocities, bit velocity) or the zero state."""
        d, model = self.disc, self.model
        if model is None or not hasattr(model, "initial_strain"):
            return np.zeros(d.dim)
        from drill.numerics.grid import StaggeredGrid

        g = StaggeredGrid(model, d.N)                 # the drill grid's discrete initial data, entry for entry
        x = g.initial_state()
        return np.concatenate([g.G_c * x[:d.N], g.velocities(x)])

    def start(self, v0: float) -> tuple[float, float, float]:
        self.y = self.initial_state()
        z0 = float(self.st.collocated(self.y)[self.input])
        self.u = np.zeros(self.disc.m)
        self.u[self.input] = self.kappa * z0 + float(v0)
        self.k = 0
        self._energy = (0.5 * float(np.dot(self._A * self.y, self.y)), 0.0, 0.0, 0)
        return self._y_of(self.y), z0, float(self.u[self.input])

    def _step_impl(self, k: int, v: float) -> tuple[float, float, float]:
        h = float(self._t[k] - self._t[k - 1])
        vv = np.zeros(self.disc.m)
        vv[self.input] = v
        y_old, u_old = self.y, self.u
        y, f, its, u = self.st.step_feedback(y_old, u_old, vv, h)
        th = self.theta
        xb = th * y + (1.0 - th) * y_old
        ub = th * u + (1.0 - th) * u_old
        supplied = h * float(np.dot(ub, self._g.T @ xb))
        dissipated = h * float(np.dot(self.disc.W * f, xb[self.st.iy]))
        self._energy = (0.5 * float(np.dot(self._A * y, y)), supplied, dissipated, its)
        self.y, self.u = y, u
        z = float(self.st.collocated(y)[self.input])
        return self._y_of(y), z, float(u[self.input])

    def step_energy(self) -> tuple[float, float, float, int]:
        return self._energy

    def params(self) -> dict:
        return {"cells": self.cells, "theta": self.theta, "layer": "monotone.phs", "kept": self.disc.kept}
