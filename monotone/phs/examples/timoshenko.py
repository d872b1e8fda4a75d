r"""Example C: a Timoshenko beam (n = 4: shear and bending waves) clamped at ξ = 0, with a
dry-friction damper on the tip's transverse velocity at ξ = ℓ (docs/phs_timoshenko.md).

    ρA w_tt = (K_s(w_ξ − φ))_ξ,   ρI φ_tt = (EI φ_ξ)_ξ + K_s(w_ξ − φ),   K_s = k_s G A.

Port-Hamiltonian form (Macchelli & Melchiorri 2004): x = (γ, p_w, κ, p_φ) = (w_ξ − φ, ρA w_t,
φ_ξ, ρI φ_t), H = diag(K_s, 1/(ρA), EI, 1/(ρI)), pairs (γ, p_w) and (κ, p_φ) with κ = 1 each
(P₁ = [[0, 1], [1, 0]] twice), P₀[γ, p_φ] = −1 = −P₀[p_φ, γ] (∂ₜγ = ∂ξ w_t − φ_t, ∂ₜp_φ = ∂ξ M + Q).
Efforts: the shear force Q = K_s γ and the bending moment M = EI κ (cells); flows: w_t and φ_t
(nodes).  Clamped: two :class:`Flow` ports f = 0; at the tip a :class:`Relation` (Coulomb μ: the
tip shear force Q(ℓ) ∈ −μ Sgn(w_t(ℓ))) on the transverse pair and a free end (M = 0) on the
rotation pair; without the damper both tip ports are free (Q = M = 0).

Reference: the natural frequencies of the clamped–free beam are the roots ω of the frequency
equation of the mode ODE (w, φ, Q, M)' = A(ω)(w, φ, Q, M) with w' = φ + Q/K_s, φ' = M/EI,
Q' = −ρA ω² w, M' = −Q − ρI ω² φ: w(0) = φ(0) = 0 and Q(ℓ) = M(ℓ) = 0, i.e.
det [e^{A(ω)ℓ}]_{(Q, M), (Q, M)} = 0 — the clamped–free frequency equation in transfer-matrix
form (its closed form: Huang 1961; Han, Benaroya & Wei 1999, J. Sound Vib. 225, eq. (86)),
evaluated with a matrix exponential and solved by bracketing.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from monotone.laws import Coulomb

from ..description import Effort, Flow, PortHamiltonianSystem, Relation
from ..discretise import StaggeredPHS

__all__ = ["timoshenko_beam", "clamped_free_frequencies", "discrete_frequencies", "discrete_mode", "BEAM"]

#: a stocky steel beam, 1 m long, 10 cm high, 5 cm wide (SI units), k_s = 5/6
BEAM = dict(length=1.0, rhoA=7850.0 * 5e-3, rhoI=7850.0 * (0.05 * 0.1 ** 3 / 12), EI=2.1e11 * (0.05 * 0.1 ** 3 / 12),
            Ks=5.0 / 6.0 * 8.1e10 * 5e-3)


def timoshenko_beam(*, length=BEAM["length"], rhoA=BEAM["rhoA"], rhoI=BEAM["rhoI"], EI=BEAM["EI"], Ks=BEAM["Ks"],
                    damper: float | None = None) -> PortHamiltonianSystem:
    """The clamped beam (module docstring) with a Coulomb damper of level ``damper`` (N) at the tip
    (None: the free tip)."""
    P1 = np.zeros((4, 4))
    P1[0, 1] = P1[1, 0] = P1[2, 3] = P1[3, 2] = 1.0
    P0 = np.zeros((4, 4))
    P0[0, 3], P0[3, 0] = -1.0, 1.0
    H = np.diag([Ks, 1.0 / rhoA, EI, 1.0 / rhoI])
    tip = Effort(False) if damper is None else Relation(Coulomb(damper))
    return PortHamiltonianSystem(P1, H, length, P0=P0, left=[Flow(False), Flow(False)], right=[tip, Effort(False)],
                                 names=["gamma", "p_w", "kappa", "p_phi"])


def _freq_det(om: float, length, rhoA, rhoI, EI, Ks) -> float:
    A = np.array([[0.0, 1.0, 1.0 / Ks, 0.0],
                  [0.0, 0.0, 0.0, 1.0 / EI],
                  [-rhoA * om ** 2, 0.0, 0.0, 0.0],
                  [0.0, -rhoI * om ** 2, -1.0, 0.0]])
    T = sla.expm(A * length)
    B = T[2:, 2:]
    # scale-free determinant: normalise the columns (the entries grow like e^{λℓ})
    B = B / np.linalg.norm(B, axis=0, keepdims=True)
    return float(np.linalg.det(B))


def clamped_free_frequencies(count: int, *, length=BEAM["length"], rhoA=BEAM["rhoA"], rhoI=BEAM["rhoI"],
                             EI=BEAM["EI"], Ks=BEAM["Ks"], samples_per_mode: int = 60) -> np.ndarray:
    """The first ``count`` natural angular frequencies (rad/s) of the clamped–free Timoshenko beam:
    sign changes of the frequency determinant (module docstring) on a fine grid, refined by Brent."""
    if int(count) != count or count < 1:
        raise ValueError(f"count must be an integer >= 1, got {count}")
    args = (length, rhoA, rhoI, EI, Ks)
    # Euler–Bernoulli frequencies bound the Timoshenko ones from above: scan up to a margin past the count-th
    lam = (2 * count - 1) * np.pi / 2 + 1.0
    om_max = 1.5 * lam ** 2 * np.sqrt(EI / rhoA) / length ** 2
    grid = np.linspace(1e-6 * om_max, om_max, samples_per_mode * count)
    vals = np.array([_freq_det(w, *args) for w in grid])
    roots = []
    for i in np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0):
        r = brentq(_freq_det, grid[i], grid[i + 1], args=args, xtol=1e-14 * grid[i + 1], rtol=1e-15)
        if abs(_freq_det(r, *args)) < 1e-6:          # a root, not a pole of the normalised determinant
            roots.append(r)
        if len(roots) == count:
            break
    if len(roots) < count:
        raise ValueError(f"found only {len(roots)} frequencies below {om_max:.4g} rad/s; raise samples_per_mode")
    return np.array(roots)


def discrete_frequencies(disc: StaggeredPHS, count: int) -> np.ndarray:
    """The smallest ``count`` angular frequencies of the semi-discrete system (S) without relations:
    the eigenvalues iω of A⁻¹J (J = [[0, G], [−Gᵀ, 0]], A = diag(C, M)), computed as the square
    roots of the eigenvalues of the symmetric C^{-1/2} G M⁻¹ Gᵀ C^{-1/2} (the squared frequencies)."""
    Cm = 1.0 / np.sqrt(disc.A_Q)
    G = disc.G.toarray()
    S = (Cm[:, None] * G) @ ((1.0 / disc.A_P)[:, None] * G.T * Cm[None, :])
    ev = np.sort(np.linalg.eigvalsh(0.5 * (S + S.T)))
    ev = ev[ev > 1e-9 * ev.max()]
    return np.sqrt(ev[:count])


def discrete_mode(disc: StaggeredPHS, index: int = 0):
    """The ``index``-th normal mode of the semi-discrete system (S) without relations: (ω, ŷ(t)),
    ŷ(t) = (ê cos ωt, v̂ sin ωt) an exact solution of A ẏ = J y (C ê ω = −G v̂·(−1)… i.e.
    M v̂ ω = −Gᵀ ê), the reference of the θ-scheme's time convergence."""
    Cm = 1.0 / np.sqrt(disc.A_Q)
    G = disc.G.toarray()
    S = (Cm[:, None] * G) @ ((1.0 / disc.A_P)[:, None] * G.T * Cm[None, :])
    ev, V = np.linalg.eigh(0.5 * (S + S.T))
    i = np.flatnonzero(ev > 1e-9 * ev.max())[index]
    om = float(np.sqrt(ev[i]))
    e_hat = Cm * V[:, i]
    v_hat = -(G.T @ e_hat) / disc.A_P / om
    return om, lambda t: np.concatenate([e_hat * np.cos(om * t), v_hat * np.sin(om * t)])
