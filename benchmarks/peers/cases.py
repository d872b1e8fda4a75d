"""The benchmark cases shared by the peers and the benchmark scripts (numpy only).

``OpenLoopCase`` is the open-loop drill string of DESIGN.md, "Measured peers": paper (1.1) with
constant ρ, G, no distributed friction, a Coulomb bit F_e(v) = μ Sgn(v) + viscous·v and the top
torque u(t) = −min(t, 1) (sign convention of (1.1): G φ_ξ(0,t) = u, so the bit spins positively).

``FunnelCase`` is the paper's §5 / Table 1 closed loop for ℓ = 1 (or 10).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["OpenLoopCase", "FunnelCase"]


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return value


class _UniformString:
    """Wave speed and travel time of a uniform string with ``length``, ``density``, ``shear_modulus``."""

    @property
    def c(self) -> float:
        """Wave speed c = √(G/ρ)."""
        return float(np.sqrt(self.shear_modulus / self.density))

    @property
    def omega(self) -> float:
        """Travel time ω = ℓ/c."""
        return self.length / self.c


@dataclass(frozen=True)
class OpenLoopCase(_UniformString):
    """Open-loop benchmark: (1.1) with ρ, G constant, F_d = 0, F_e = μ Sgn + viscous·I."""

    length: float = 1.0
    density: float = 1.0
    shear_modulus: float = 1.0
    bit_inertia: float = 1.0
    Gamma: float = 1.0
    mu: float = 0.5
    viscous: float = 0.1
    T: float = 10.0
    ramp_time: float = 1.0
    amplitude: float = -1.0

    def __post_init__(self):
        for name in ("length", "density", "shear_modulus", "bit_inertia", "Gamma", "T", "ramp_time"):
            _positive(name, getattr(self, name))
        if self.mu < 0 or self.viscous < 0:
            raise ValueError(f"mu and viscous must be >= 0, got mu={self.mu}, viscous={self.viscous}")

    def torque(self, t):
        """u(t) = amplitude · min(t/ramp_time, 1) (default −min(t, 1))."""
        return self.amplitude * np.minimum(np.asarray(t, float) / self.ramp_time, 1.0)


@dataclass(frozen=True)
class FunnelCase(_UniformString):
    """Paper §5, Table 1: the funnel controller (FC) on (1.1) with the paper's friction laws.

    Bit law (in the sign convention of (1.1), increasing):
    F_e(v) = A v/√(v²+ε²) (1 + h e^{−√(v²+ε²)/Δ}); distributed F_d(v) = d·arctan(v).
    """

    length: float = 1.0
    density: float = 1.0
    shear_modulus: float = 1.0
    bit_inertia: float = 1.0
    Gamma: float = 1.0
    A: float = 1.0
    eps: float = 1e-3
    h: float = 0.1
    Delta: float = 0.1
    d: float = 0.3
    k: float = 1.0
    alpha: float = 1.0
    beta: float = 1.0
    v_hat: float = 1.0
    y_ref: float = 5.0
    psi_a: float = 8.0
    psi_b: float = 1.0
    psi_c: float = 0.1
    T_shaping: float = 0.5
    T: float = 10.0

    def __post_init__(self):
        for name in ("length", "density", "shear_modulus", "bit_inertia", "Gamma", "eps", "Delta",
                     "k", "alpha", "beta", "psi_c", "T_shaping", "T"):
            _positive(name, getattr(self, name))

    def psi(self, t):
        """Funnel boundary ψ(t) = a e^{−b t} + c (paper: 8 e^{−t} + 0.1)."""
        return self.psi_a * np.exp(-self.psi_b * np.asarray(t, float)) + self.psi_c

    def bit_friction(self, v):
        s = np.sqrt(v * v + self.eps ** 2)
        return self.A * v / s * (1.0 + self.h * np.exp(-s / self.Delta))

    def distributed_friction(self, v):
        return self.d * np.arctan(v)

    def p(self, t):
        """The paper's bump p(t) = exp(−1/(τ(1−τ))), τ = t/T_shaping on (0, T_shaping), else 0.

        Note: as printed in §5 this p has p(0) = 0, not p(0) = 1 as (FC) requires; the peer
        reproduces the paper's simulation, so it uses the printed formula.
        """
        tau = float(t) / self.T_shaping
        if 0.0 < tau < 1.0:
            return float(np.exp(-1.0 / (tau * (1.0 - tau))))
        return 0.0
