r"""Example D: an acoustic pipe (linearised water hammer) with a valve at the outlet
(docs/phs_water_hammer.md).

    ρ v_t = −p_ξ,   K⁻¹ p_t = −v_ξ   on (0, ℓ)   (c = √(K/ρ), impedance Z = ρc);

as a port-Hamiltonian system x = (p/K, ρv), H = diag(K, 1/ρ), P₁ = [[0, −1], [−1, 0]] (κ = −1): the
pressure p is the effort (cells), the velocity v the flow (nodes).  Inlet ξ = 0: a reservoir,
p(0, t) = p_in(t) (an :class:`Effort` input, or 0).  Outlet ξ = ℓ, two cases:

(i) a valve closed by a prescribed velocity v(ℓ, t) = u(t) (a :class:`Flow` input) from v₀ to 0
    within t_c < 2ℓ/c: the Joukowsky rise ρ c v₀ of the pressure at the valve.  Exact, by the
    Riemann invariants p ± Zv from the steady flow v ≡ v₀, p ≡ 0:
        p(ℓ, t) = Z (u(t − 2ω) − u(t)) − p(ℓ, t − 2ω),   ω = ℓ/c   (u = v₀, p = 0 before t = 0);
(ii) a check valve to the ambient pressure 0: v(ℓ) ≥ 0 and p(ℓ) ∈ N_[0,∞)(v(ℓ)) (open: p = 0;
    closed: v = 0, p ≤ 0 — the valve holds a suction), a :class:`Relation` with the normal cone
    NormalCone(0, inf).  Exact: the invariant R = p + Zv arriving at the outlet obeys
        R(t) = 2 p_in(t − ω) + |R(t − 2ω)|   (R = Z v₀ before t = ω),
    the valve is closed exactly where R(t) <= 0, with v(ℓ) = max(R, 0)/Z, p(ℓ) = min(R, 0).
"""
from __future__ import annotations

import numpy as np

from monotone.laws import NormalCone

from ..description import Effort, Flow, PortHamiltonianSystem, Relation

__all__ = ["pipe", "WATER", "closure", "joukowsky_exact", "check_valve_exact", "smoothstep", "pump_trip"]

#: water in a 1 km steel-free (rigid) pipe, SI units: c = 1483 m/s, Z = ρc = 1.483e6 Pa s/m
WATER = dict(length=1000.0, rho=1000.0, K=2.2e9)


def pipe(*, length=WATER["length"], rho=WATER["rho"], K=WATER["K"], outlet: str = "valve",
         inlet_input: bool = False) -> PortHamiltonianSystem:
    """The pipe (module docstring); ``outlet`` "valve" (a Flow input: the prescribed closure) or
    "check" (the check valve NormalCone(0, inf)); ``inlet_input``: p(0) = p_in(t) an input (else 0)."""
    if outlet not in ("valve", "check"):
        raise ValueError(f"outlet must be 'valve' or 'check', got {outlet!r}")
    right = Flow(True) if outlet == "valve" else Relation(NormalCone(0.0, np.inf))
    return PortHamiltonianSystem([[0.0, -1.0], [-1.0, 0.0]], np.diag([K, 1.0 / rho]), length,
                                 left=[Effort(inlet_input)], right=[right], names=["p/K", "rho v"])


def smoothstep(s):
    """The quintic C² step 0 → 1 on [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)


def closure(v0: float, tc: float):
    """The valve's velocity u(t) = v₀ (1 − smoothstep(t/t_c)): closed at t_c."""
    return lambda t: v0 * (1.0 - smoothstep(np.asarray(t, float) / tc))


def joukowsky_exact(t, u, *, length=WATER["length"], rho=WATER["rho"], K=WATER["K"]) -> np.ndarray:
    """p(ℓ, t) of case (i) (module docstring) at the times ``t``; ``u`` the closure (u(s) = u(0) for s < 0)."""
    c = np.sqrt(K / rho)
    Z, om2 = rho * c, 2.0 * length / c
    u0 = float(u(0.0))

    def P(s):
        if s < 0:
            return 0.0
        return Z * ((float(u(s - om2)) if s >= om2 else u0) - float(u(s))) - P(s - om2)

    return np.array([P(float(s)) for s in np.atleast_1d(t)])


def check_valve_exact(t, p_in, v0: float, *, length=WATER["length"], rho=WATER["rho"], K=WATER["K"]):
    """(v(ℓ, t), p(ℓ, t), R(t)) of case (ii) at the times ``t`` (module docstring)."""
    c = np.sqrt(K / rho)
    Z, om = rho * c, length / c

    def R(s):
        if s < om:
            return Z * v0
        return 2.0 * float(p_in(s - om)) + abs(R(s - 2.0 * om))

    r = np.array([R(float(s)) for s in np.atleast_1d(t)])
    return np.maximum(r, 0.0) / Z, np.minimum(r, 0.0), r


def pump_trip(depth: float, start: float, duration: float):
    """An inlet pressure dip p_in(t) = −depth · b((t − start)/duration), b(s) = S(2s) S(2 − 2s) a C² bump
    (S the quintic smoothstep): a pump that trips and restarts."""
    def p_in(t):
        s = (np.asarray(t, float) - start) / duration
        return -depth * smoothstep(2.0 * s) * smoothstep(2.0 - 2.0 * s)
    return p_in
