"""Staggered, structure-preserving discretisation of the drill string (3.2)/(3.4).

Grid (docs/architecture.md): N cells, nodes 0 = ξ_0 < … < ξ_N = ℓ (cell interfaces aligned
with section boundaries of a :meth:`DrillString.from_sections` string; cells are allotted to
sections in proportion to their length, at least one each).  The cells, dual cells and their
quadratures are the general staggered geometry of :mod:`monotone.evolution.staggered`, which
:class:`monotone.phs.StaggeredPHS` uses too; this module adds the drill string's blocks.

* strain τ_c at cell midpoints, c = 0..N−1, with the cell modulus G_c = Δξ_c / ∫_cell G⁻¹
  (harmonic mean: exact compliance of the cell);
* momentum L_j at nodes j = 0..N−1 with dual-cell lengths Δ_0 = Δξ_0/2,
  Δ_j = (Δξ_{j−1} + Δξ_j)/2 and nodal density ρ_j = ∫_dual ρ / Δ_j (lumped mass);
* bit momentum L_b, velocity v_N = L_b/J_h.  The bit node also carries the string's last half
  dual cell, of mass m_h = ∫_{ℓ−Δξ_{N−1}/2}^{ℓ} ρ: J_h = J + Γ m_h (``lump_bit_mass=True``,
  default).  Then ½ (J_h Γ)⁻¹ L_b² = ½ Γ⁻¹ J v_N² + ½ m_h v_N² is the bit energy plus the
  string energy of that half cell, a second-order quadrature of (3.3); with
  ``lump_bit_mass=False`` (J_h = J, the half cell dropped) the scheme is only first order in
  space at the bit (measured: sup|y − y_exact| 3.3e-3 vs 8.7e-4 for θ = ½, Δt = 5e-3, 200 cells).

Energy inner product (discrete (3.3)):
    ⟨x, x'⟩ = Σ_c G_c τ_c τ'_c Δξ_c + Σ_j ρ_j⁻¹ L_j L'_j Δ_j + (J_h Γ)⁻¹ L_b L'_b.

Semi-discrete system ẋ ∈ −D x − B(x) + b σ_top with σ_top = G τ(0) = u:
    (D x)_{τ_c} = −(v_{c+1} − v_c)/Δξ_c,
    (D x)_{L_j} = −(σ_j − σ_{j−1})/Δ_j     (σ_c = G_c τ_c, σ_{−1} := 0),
    (D x)_{L_b} = Γ σ_{N−1},
    b = −e_{L_0}/Δ_0,   B(x) = (0, F_d(ξ_j, L_j/ρ_j), F_e(L_b/J)).
D is exactly skew-adjoint in ⟨·,·⟩ (summation by parts), and
    d/dt ½‖x‖² = −σ_top z − Σ Δ_j v_j F_d − Γ⁻¹ y F_e(y),   z = v_0, y = v_N.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from monotone.evolution.staggered import aligned_nodes, cell_integrals, dual_cell_integrals, dual_lengths
from monotone.numbers import integer
from monotone.operators import ProductSpace, Space, dot  # noqa: F401  (dot: the drill loops' inner product)

from drill.model.drill_string import DrillString

__all__ = ["StaggeredGrid", "dot"]

class StaggeredGrid:
    """The staggered discretisation of a :class:`DrillString` with ``cells`` cells.

    Attributes: ``xi_nodes`` (N+1), ``xi_cells`` (N), ``dxi`` (Δξ_c), ``dual`` (Δ_j, j < N),
    ``G_c``, ``rho_n`` (ρ_j, j < N), ``J`` (= J_h, the effective bit inertia), ``J_bit`` (J), ``X`` (the energy space, a ProductSpace τ | L | L_b),
    ``D`` (scipy sparse CSR, skew-adjoint in X), ``b`` (input vector), and the friction laws
    per node ``fd_laws`` (list of N laws or None) and ``bit_friction``.
    """

    def __init__(self, model: DrillString, cells: int, lump_bit_mass: bool = True):
        if not isinstance(model, DrillString):
            raise ValueError(f"model must be a DrillString, got {type(model).__name__}")
        N = integer("cells", cells, cond=">= 1")
        self.model = model
        self.N = N
        self.xi_nodes = aligned_nodes(model.breakpoints, N, "section boundaries")
        self.dxi = np.diff(self.xi_nodes)
        if np.any(self.dxi <= 0):
            raise ValueError("cells: too few cells to resolve the sections")
        self.xi_cells = 0.5 * (self.xi_nodes[1:] + self.xi_nodes[:-1])
        a, b = self.xi_nodes[:-1], self.xi_nodes[1:]
        self.G_c = self.dxi / cell_integrals(lambda x: 1.0 / model.shear_modulus(x), a, b)
        # dual cells: right half of cell j (j<N) + left half of cell j-1 (j>=1); node N's is the
        # bit's half cell
        mass = dual_cell_integrals(model.density, self.xi_nodes)
        self.dual = dual_lengths(self.xi_nodes)[:-1]
        self.rho_n = mass[:-1] / self.dual
        self.rho_n[0] += model.top_inertia / self.dual[0]      # a top-drive rotor J_t lumped into node 0
        self.Gamma = model.Gamma
        self.J_bit = model.bit_inertia
        self.bit_half_cell_mass = float(mass[-1])
        self.lump_bit_mass = bool(lump_bit_mass)
        self.J = self.J_bit + (self.Gamma * self.bit_half_cell_mass if self.lump_bit_mass else 0.0)
        self.X = ProductSpace(Space(self.G_c * self.dxi, name="tau"), Space(self.dual / self.rho_n, name="L"),
                              Space(np.array([1.0 / (self.J * self.Gamma)]), name="L_b"), name="X_h")
        self.D = self._build_D()
        self.b = np.zeros(self.dim)
        self.b[N] = -1.0 / self.dual[0]
        self.bit_friction = model.bit_friction
        if model.distributed_friction is None:
            self.fd_laws = None
        else:
            self.fd_laws = model.distributed_friction_laws(self.xi_nodes[:-1])
            if all(l is None for l in self.fd_laws):
                self.fd_laws = None

    # -- construction ---------------------------------------------------------------------------
    def _build_D(self) -> sp.csr_matrix:
        N = self.N
        c = np.arange(N)
        inv_rho = 1.0 / self.rho_n
        # τ_c' = (v_{c+1} - v_c)/Δξ_c  ->  (Dx)_τc = -(v_{c+1} - v_c)/Δξ_c  (v_N = L_b/J)
        right = np.concatenate([-inv_rho[1:] / self.dxi[:-1], [-1.0 / (self.J * self.dxi[-1])]])
        rows = [c, c, N + c, N + c[1:], [2 * N]]
        cols = [N + c, N + c + 1, c, c[1:] - 1, [N - 1]]      # column N + N = 2N is L_b
        vals = [inv_rho / self.dxi, right,
                -self.G_c / self.dual,                          # (Dx)_Lj = -(σ_j - σ_{j-1})/Δ_j
                self.G_c[:-1] / self.dual[1:],
                [self.Gamma * self.G_c[N - 1]]]
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(2 * N + 1, 2 * N + 1))

    # -- sizes and blocks ------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """The dimension 2N + 1 of the discrete state (τ, L, L_b)."""
        return 2 * self.N + 1

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """(τ, L, L_b) blocks of a state vector."""
        x = np.asarray(x, float)
        return x[:self.N], x[self.N:2 * self.N], float(x[2 * self.N])

    def join(self, tau, L, Lb) -> np.ndarray:
        """The state vector with blocks τ (N strains), L (the nodal momenta L_0..L_(N−1)) and L_b (the bit's)."""
        return np.concatenate([np.asarray(tau, float), np.asarray(L, float), [float(Lb)]])

    # -- conversions -----------------------------------------------------------------------------
    def velocities(self, x: np.ndarray) -> np.ndarray:
        """Nodal velocities v_0..v_N (v_N = bit velocity y) of a state."""
        x = np.asarray(x, float)
        return np.concatenate([x[self.N:2 * self.N] / self.rho_n, [x[2 * self.N] / self.J]])

    def strains(self, x: np.ndarray) -> np.ndarray:
        """The strains τ_1..τ_N (cell values) of a state."""
        return np.asarray(x, float)[:self.N].copy()

    def state(self, velocities: np.ndarray, strains: np.ndarray) -> np.ndarray:
        """The state x = (τ, L, L_b) with the given nodal velocities (N+1) and strains (N)."""
        v = np.asarray(velocities, float)
        tau = np.asarray(strains, float)
        if v.shape != (self.N + 1,) or tau.shape != (self.N,):
            raise ValueError(f"velocities must have shape ({self.N + 1},) and strains ({self.N},)")
        return np.concatenate([tau, self.rho_n * v[:-1], [self.J * v[-1]]])

    def initial_state(self) -> np.ndarray:
        """Discrete initial data: cell averages of τ0 (G-weighted: σ averages), nodal v0, y(0)."""
        m = self.model
        a, b = self.xi_nodes[:-1], self.xi_nodes[1:]
        sig = cell_integrals(lambda x: m.shear_modulus(x) * m.initial_strain(x), a, b) / self.dxi
        tau = sig / self.G_c
        v = np.concatenate([m.initial_velocity(self.xi_nodes[:-1]), [m.initial_bit_velocity]])
        return self.state(v, tau)

    def energy(self, x: np.ndarray) -> float:
        """½‖x‖²_X, the discrete stored energy."""
        return 0.5 * self.X.inner(x, x)

    # -- friction ---------------------------------------------------------------------------------
    def friction_torques(self, v: np.ndarray) -> tuple[np.ndarray | None, float]:
        """Minimal sections (F_d(ξ_j, v_j))_j and F_e(v_N) (for output; the stepper returns the
        torques actually selected by the implicit step)."""
        fd = None
        if self.fd_laws is not None:
            fd = np.array([0.0 if l is None else float(l.minimal_section(vj)) for l, vj in zip(self.fd_laws, v[:-1])])
        return fd, float(self.bit_friction.minimal_section(float(v[-1])))

    def B_image_bounds(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Componentwise bounds of the box B(x) = {0} × Π F_d(ξ_j, L_j/ρ_j) × F_e(L_b/J)."""
        v = self.velocities(x)
        lo, hi = np.zeros(self.dim), np.zeros(self.dim)
        if self.fd_laws is not None:
            for j, l in enumerate(self.fd_laws):
                if l is not None:
                    a, b_ = l.bounds(float(v[j]))
                    lo[self.N + j], hi[self.N + j] = a, b_
        a, b_ = self.bit_friction.bounds(float(v[-1]))
        lo[-1], hi[-1] = a, b_
        return lo, hi

    # -- operator views ------------------------------------------------------------------------------
    def lifting(self) -> np.ndarray:
        """The paper's p = (G⁻¹ on cells, 0, 0): its boundary trace (Gτ)(0) is 1."""
        p = np.zeros(self.dim)
        p[:self.N] = 1.0 / self.G_c
        return p

    def D_operator(self):
        """D as a ``monotone.Linear`` on X (skew-adjoint: W D antisymmetric)."""
        from monotone import Linear
        return Linear(self.X, self.D, name="D_h")

    def B_operator(self):
        """B = Zero × Nemytskii(F_d(ξ_j, ·), scale 1/ρ_j) × F_e(·/J_h) on X, the discrete
        product structure of the proof of Thm 3.4 (ii)."""
        from monotone import Nemytskii, Product, Zero
        X_tau, X_L, X_b = self.X.factors
        laws = [Zero() if (self.fd_laws is None or l is None) else l for l in
                (self.fd_laws if self.fd_laws is not None else [None] * self.N)]
        return Product(Zero(X_tau), Nemytskii(X_L, laws, scale=1.0 / self.rho_n, name="F_d"),
                       Nemytskii(X_b, [self.bit_friction], scale=np.array([1.0 / self.J]), name="F_e"), name="B_h")

    def as_boundary_system(self):
        """The semi-discrete drill string as a ``monotone.BoundaryControlSystem`` (§2.2):
        dom(D_f) = X_h × R, 𝔄(x, s) = D x + E s + B(x) with E = −b and the lifting p =
        (G_c⁻¹, 0, 0) (D_f p = (0, …, 0, Γ), as in the continuum)."""
        from monotone.evolution import BoundaryControlSystem
        return BoundaryControlSystem(self.X, self.D_operator(), -self.b, self.B_operator(), lifts=self.lifting())
