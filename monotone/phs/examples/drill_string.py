r"""Example A: the drill string (1.1)/(3.2) through the declarative layer.

x = (τ, L) (strain, angular momentum density), H = diag(G(ξ), ρ(ξ)⁻¹), P₁ = [[0, 1], [1, 0]]:
∂ₜτ = ∂ξ(L/ρ), ∂ₜL = ∂ξ(Gτ) − F_d(ξ, L/ρ).  Ports: ξ = 0 the top torque σ = Gτ(0) = u (an
:class:`Effort` input, with the top drive's inertia as its lumped mass), ξ = ℓ the bit
J v̇ = −Γσ(ℓ) − F_e(v), i.e. the power-in effort e = σ(ℓ) ∈ −(J/Γ) ḟ − Γ⁻¹F_e(f): a
:class:`Relation` with factor 1/Γ and mass J/Γ.  The staggered discretisation then is the drill
string's staggered grid (3.4) entry for entry: the cell compliance ∫G⁻¹, the lumped
node masses ∫ρ, the bit node's mass J/Γ + the half cell's, F_d at the nodes except the bit's.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from monotone.laws import ScalarLaw

from ..description import Effort, PortHamiltonianSystem, Relation

__all__ = ["drill_string"]


def _profile(f):
    if callable(f):
        return lambda x: np.broadcast_to(np.asarray(f(x), float), np.shape(x))
    return lambda x: np.full(np.shape(x), float(f))


def drill_string(length: float, density, shear_modulus, bit_inertia: float, Gamma: float, bit_friction: ScalarLaw,
                 distributed_friction: ScalarLaw | Callable | None = None, *, top_inertia: float = 0.0,
                 breakpoints: Sequence[float] | None = None) -> PortHamiltonianSystem:
    """The drill string (1.1) as a :class:`PortHamiltonianSystem` (module docstring).

    ``density``, ``shear_modulus``: floats or vectorised callables of ξ; ``breakpoints``: the
    section boundaries (cells are aligned with them); ``distributed_friction``: F_d, a law or
    a callable ξ ↦ law; ``top_inertia``: the top drive's J_t (a lumped mass at ξ = 0)."""
    rho, G = _profile(density), _profile(shear_modulus)

    def H(xi):
        xi = np.asarray(xi, float)
        out = np.zeros(xi.shape + (2, 2))
        out[..., 0, 0] = G(xi)
        out[..., 1, 1] = 1.0 / rho(xi)
        return out

    sections = None if breakpoints is None else [b for b in breakpoints if 0.0 < b < length]
    dist = None if distributed_friction is None else {1: distributed_friction}
    return PortHamiltonianSystem([[0.0, 1.0], [1.0, 0.0]], H, length,
                                 left=[Effort(input=True, mass=top_inertia)],
                                 right=[Relation(bit_friction, factor=1.0 / Gamma, mass=bit_inertia / Gamma)],
                                 distributed=dist, names=["tau", "L"], sections=sections)
