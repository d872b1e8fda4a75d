r"""Example B: a lossless transmission line driven by a boundary voltage and terminated by a
capacitor with an ideal clamping diode (experiments/transmission_line.py, docs/phs_transmission_line.md).

    L I_t = −V_ξ,  C V_t = −I_ξ  on (0, ℓ);   V(0, t) = u(t);
    C_L V_L' ∈ I(ℓ, t) − N_{(−∞, V_c]}(V_L),   V_L = V(ℓ, t).

As a port-Hamiltonian system: x = (q, φ) = (C V, L I) (charge and flux densities),
H = diag(1/C, 1/L), P₁ = [[0, −1], [−1, 0]] (κ = −1): the voltage V is the effort (cells),
the current I the flow (nodes).  ξ = 0: an :class:`Effort` input V(0) = u; ξ = ℓ: a
:class:`Capacitor` C_L whose state is z = −e = κ·(−1)·V(ℓ)·(−1) = V_L, with the diode's normal
cone as its law.  The staggered discretisation is the script's grid entry for entry.

Reference: the exact V_L(t) by characteristics (c = 1/√(LC), Z = √(L/C)): the wave
a = V + Z I arriving at ℓ obeys a(t) = 2u(t − ω) − b(t − 2ω) with the reflected b = 2V_L − a, and
C_L V_L' ∈ (a − V_L)/Z − N(V_L): a scalar sweeping process with delay, solved by implicit Euler
with step ω/M (error O(ω/M)).
"""
from __future__ import annotations

import numpy as np

from monotone.evolution import Trajectory
from monotone.laws import NormalCone

from ..description import Capacitor, Effort, PortHamiltonianSystem
from ..discretise import StaggeredPHS

__all__ = ["transmission_line", "u_input", "characteristics"]


def transmission_line(*, ell: float = 1.0, L: float = 1.0, C: float = 1.0, C_load: float = 0.2,
                      V_clamp: float = 1.2) -> PortHamiltonianSystem:
    """The line (module docstring) as a :class:`PortHamiltonianSystem`; ``V_clamp = inf``: no diode."""
    diode = None if V_clamp == np.inf else NormalCone(-np.inf, V_clamp)
    return PortHamiltonianSystem([[0.0, -1.0], [-1.0, 0.0]], np.diag([1.0 / C, 1.0 / L]), ell,
                                 left=[Effort(input=True)], right=[Capacitor(C_load, diode)], names=["q", "phi"])


def load_voltage(disc: StaggeredPHS, values: np.ndarray) -> np.ndarray:
    """V_L over time from co-energy states (rows)."""
    return np.asarray(values)[:, disc.cap_index[("right", 0)]]


def u_input(t: float) -> float:
    """Source voltage: a sine of amplitude 1 and period 3, switched on by a C¹ ramp over [0, 0.5]."""
    s = min(max(t / 0.5, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s) * np.sin(2.0 * np.pi * t / 3.0)


def characteristics(T: float, M: int, *, ell=1.0, L=1.0, C=1.0, C_load=0.2, V_clamp=1.2, u=u_input) -> Trajectory:
    """V_L(t) of the PDE by characteristics (module docstring), step ω/M."""
    Z, om = np.sqrt(L / C), ell * np.sqrt(L * C)
    d = om / M
    n = int(round(T / d))
    t = d * np.arange(n + 1)
    V, a = np.zeros(n + 1), np.zeros(n + 1)
    tau = Z * C_load
    diode = NormalCone(-np.inf, V_clamp)
    for k in range(1, n + 1):
        j = k - 2 * M
        a[k] = (2.0 * u(t[k] - om) if t[k] >= om else 0.0) + ((a[j] - 2.0 * V[j]) if j >= 0 else 0.0)
        V[k] = diode.resolvent((V[k - 1] + d * a[k] / tau) / (1.0 + d / tau), d / (1.0 + d / tau))
    return Trajectory(t, V[:, None])
