"""One implicit time step of the discrete drill string = one resolvent (scheme (2.2)).

The semi-discrete system of :mod:`drill.numerics.grid` is ẋ ∈ −D x − B(x) + b σ_top, with the top
traction σ_top = G τ(0, t).  The step t_{k−1} → t_k = t_{k−1} + h (θ-scheme; θ = 1 is
implicit Euler, the paper's Evans scheme):

    x_k − x_{k−1} = −h D x̄ − h f_k + h b σ̄_top,     f_k ∈ B(x_k)  (friction fully implicit),
    x̄ = θ x_k + (1 − θ) x_{k−1},   σ̄_top = θ σ_top,k + (1 − θ) σ_top,k−1,
    σ_top,k = impedance · z_k + u_k                  (implicit in the new top velocity z_k = v_0).

So the *top input is treated by the same θ-rule as the skew part* (trapezoidal for θ = ½),
using the traction stored in the old state; the impedance term (u = impedance·z + …, the
non-reflecting top feedback of the funnel loop, impedance = G/c) is implicit in z_k.

Eliminating the strain (τ_k = τ_{k−1} + h Δξ⁻¹ K v̄, (Kv)_c = v_{c+1} − v_c) gives an
inclusion in the nodal velocities v = (v_0, …, v_{N−1}, v_N = y):

    H v + h ∂Φ(v) ∋ r,   H = M + (θh)² Kᵀ W_c K + θ h · impedance · e_0 e_0ᵀ,
    M = diag(ρ_j Δ_j, J_h/Γ),  W_c = diag(G_c/Δξ_c),   (tridiagonal SPD; J_h: grid.J)
    r = M v⁻ − h Kᵀ(σ⁻ + θ(1−θ) h W_c K v⁻) − h((1−θ) σ_top,k−1 + θ u_k) e_0,

∂Φ = (Δ_j F_d(ξ_j, ·))_j at the nodes and F_e/Γ at the bit.  This is the resolvent of the
maximal monotone operator v ↦ H⁻¹ ∂Φ(v) in the H-inner product.

Solvers
-------
``solver="fast"`` (default, O(N) per step):
  * F_d = 0: H is factorised once per (h, impedance) (LDLᵀ, LAPACK dpttrf/dpttrs, reused); with
    a = H⁻¹ r and g = H⁻¹ e_N precomputed, v = a − s g and the bit velocity is the scalar
    resolvent v_N = (I + (h g_N/Γ) F_e)⁻¹ a_N (Schur complement; closed form for Coulomb).
  * smooth F_d with a known Lipschitz constant L and q = max hL/ρ/(1 − λγ) <= 0.05 (γ the bit
    law's monotonicity defect, λ = h g_N/Γ; e.g. Table 1's 0.3·arctan at Δt = 1e-3: q ≈ 3e-4):
    fixed-point iteration on the factorised F_d-free step (a contraction with factor q; ~3
    solves per step).
  * other smooth F_d (no Lipschitz bound, or q > 0.05): a damped Newton method on
    H + hΔ·diag(F_d'(v)) with the bit kept exact (:meth:`drill.numerics.dfriction.DistributedFrictionSolver.solve_newton`).
  * other F_d: ``monotone``'s O(N) banded solver :class:`monotone.solvers.banded.BandedInclusion` on
    H v + h W F(v) ∋ r (W = (Δ_j, 1/Γ), F = (F_d(ξ_j, ·), F_e)): semismooth Newton on the
    forward-backward envelope with a certified line search and local passes around the residual
    clusters (globally convergent, exact to rounding for piecewise-linear laws), stopped at the
    velocity tolerance ``newton_tol`` and capped at ``newton_maxiter`` iterations.  Only at that
    cap: ADMM with restarts of the banded solver, counted in ``newton_counts["fallback_steps"]``;
    a ``StepSolveError`` with the reason if that fails too (``admm_rounds`` restarts).
``solver="monotone"``: the same step, not eliminated, as the resolvent of θD + θκK + B on the
  energy space through ``monotone``'s general resolvent path (clarabel + active set); slow,
  an independent cross-check of the elimination.
``solver="clarabel"``: the same step as the convex program
  min ½ vᵀHv − rᵀv + h Σ Φ_i(v_i) (conic potentials: Coulomb |v|, viscous v², regularised
  Coulomb √(v²+ε²)), i.e. ``monotone``'s conic resolvent :class:`monotone.solvers.ConicResolvent`
  on the eliminated (velocity) space with its active-set polish (one problem per (h,
  impedance); only the linear term is updated per step).  Laws without a conic potential raise
  ``ValueError``.

Non-monotone laws: the step condition
----------------------------------------
A law with ``monotone = False`` has a defect γ >= 0 (F + γI maximal monotone): γ_e at the bit,
γ_j = γ(ξ_j) at node j for distributed friction.  Write φ_i for the potentials (φ_i + ½γ_i v²
convex) and w = (Δ_0, …, Δ_{N−1}, 1/Γ).  The step is the optimality condition of

    min_v  ½ vᵀH v − rᵀv + h Σ_i w_i φ_i(v_i)  =  ½ vᵀH̃ v − rᵀv + h Σ_i w_i φ̃_i(v_i),
    H̃ = H − h diag(w γ),   φ̃_i = φ_i + ½ γ_i v²  (convex)                              (γ-shift)

so it is uniquely solvable for every r -- the step operator is single-valued, the step a resolvent
of a maximal monotone operator in the H̃-inner product -- when H̃ is positive definite, the
eliminated problem then being strongly convex (modulus λ_min(H̃)).  Two conditions give that:

  (N) at every node j < N:  h Δ_j γ_j < H_jj − Σ_{k≠j} |H_jk| = ρ_j Δ_j (+ θhκ at j = 0),
      i.e. dt·γ(ξ_j) < ρ(ξ_j), the law's defect over one step below the node's mass per unit
      length (the rows of the stiffness part (θh)²KᵀW_cK sum to zero, so the Gershgorin margin of
      row j of H is its mass term).  Then the node block H̃_ww is strictly diagonally dominant
      with positive diagonal, hence positive definite.
  (B) at the bit: the last pivot of the LDLᵀ factorisation of H̃, i.e. the Schur complement
      1/g̃_N − hγ_e/Γ with g̃ = (H − h diag(wγ, 0))⁻¹ e_N, is > 0.  Given (N), H̃ ≻ 0 iff (B).
      Without distributed non-monotone laws g̃ = g = H⁻¹e_N and (B) is 1 − h g_N γ_e/Γ > 0,
      the condition under which the scalar bit inclusion v_N + (h g_N/Γ) F_e(v_N) ∋ a_N is uniquely
      solvable; since 1/g_N ≈ J_h/Γ + h √(Gρ) (the bit mass plus the string's impedance over one
      step), it is the characteristic-form condition J/h + Γ G/c > γ_e.

Both are checked when the step data are built (:class:`StepFactor`); a ``ValueError`` names dt,
the node (or the bit) and the largest admissible dt: for (N) min_j ρ_jΔ_j/(Δ_jγ_j − θκ[j = 0])
exactly, for (B) the largest dt found by bisection at which (N) and (B) hold.  (N) is sufficient,
not necessary, for H̃_ww ≻ 0; it is the per-node form, independent of the grid's stiffness.
The banded solver works on the γ-shifted problem (monotone.solvers.banded, (R)), which is convex.

Faults: a NaN/inf in the new state raises :class:`NonFiniteError` (a ``SolverFailure``) with the
step time ``t``, the ``component`` ("bit velocity y", "strain tau", "velocity v") and the cell or
node ``index`` (one reduction per step; the full scan only when it is not finite).  A step solve
that fails (banded/fixed point/ADMM caps, clarabel status other than Solved) raises
:class:`StepSolveError` with ``t``, ``solver``, ``status`` and the last ``residual``.

The time loops of :func:`drill.simulate` and the closed loop run :meth:`Stepper.compile`
(:class:`drill.numerics.fastloop.LeanLoop`), the same scheme with everything precomputed (equal to
:meth:`Stepper.step` to rounding).  The distributed-friction solvers live in :mod:`drill.numerics.dfriction`.

API (pure functions: the input state is never mutated, so trial steps are free)::

    st = Stepper(grid, scheme="euler" | "theta", theta=0.5, solver="fast" | "clarabel")
    s0 = st.initial_state(x0=None, t0=0.0, u0=0.0, impedance=0.0)   # -> StepState
    s1 = st.step(s0, t_new, u_new, impedance=0.0)                    # -> StepState
    s1.y, s1.z, s1.traction, s1.x, s1.v, s1.supplied, s1.dissipated, s1.fe, s1.fd

``traction`` is σ_top,k = impedance·z_k + u_k (the torque actually applied at the top).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import cho_solve_banded, cholesky_banded
from scipy.linalg.lapack import dpttrf, dpttrs

from drill.errors import NonFiniteError, StepSolveError
from monotone.laws import ScalarLaw, batch_laws
from drill.model.friction import law_gamma
from drill.numerics.dfriction import DistributedFrictionSolver
from drill.numerics.grid import StaggeredGrid, dot
from drill.numerics.fastloop import LeanLoop
from drill.numerics.state import StepState, at_time, locate_nonfinite

__all__ = ["StepState", "Stepper", "StepFactor", "NonFiniteError", "StepSolveError",
           "locate_nonfinite", "at_time"]


def _node_gammas(grid: StaggeredGrid) -> np.ndarray | None:
    """γ_j = γ(ξ_j) of the distributed laws at the nodes (None if every one is monotone)."""
    if grid.fd_laws is None:
        return None
    gam = np.array([0.0 if l is None else law_gamma(l) for l in grid.fd_laws])
    return gam if np.any(gam > 0) else None


def _bit_margin(st: "Stepper", h: float, kappa: float, gam_d: np.ndarray | None) -> float:
    """Condition (B) of the module docstring at step size h, relative: 1 − hγ_e/(Γ p_N) with p_N the
    last LDLᵀ pivot of H − h diag(Δγ_d, 0) (> 0: admissible; −inf if a pivot is not positive)."""
    g = st.grid
    he = st.theta * h
    diag, off = st.elimination.bands(he, he * kappa)
    if gam_d is not None:
        diag[:-1] -= h * g.dual * gam_d
    d, _, info = dpttrf(diag, off)
    if info != 0 and info != g.N + 1:
        return -math.inf                      # (N) fails at this h: a node pivot is not positive
    piv = float(d[-1]) if info == 0 else 0.0
    if not piv > 0:
        return -math.inf
    return 1.0 - h * law_gamma(g.bit_friction) / (g.Gamma * piv)      # 1 − h g̃_N γ_e/Γ, g̃_N = 1/pivot


def _check_step_condition(st: "Stepper", h: float, kappa: float, mass: np.ndarray, diag: np.ndarray,
                          off: np.ndarray, gN: float) -> None:
    """Conditions (N) and (B) of the module docstring ("Non-monotone laws: the step condition"):
    the γ-shifted step matrix H̃ = H − h diag(wγ) positive definite, so that the step is uniquely
    solvable; a ValueError naming dt, the node and the largest admissible dt otherwise."""
    g = st.grid
    gam_e = law_gamma(g.bit_friction)
    gam_d = _node_gammas(g)
    if gam_d is None and not gam_e > 0:
        return
    if gam_d is not None:
        # (N): h Δ_j γ_j < ρ_j Δ_j (+ θhκ at node 0), the Gershgorin margin of row j of H
        margin = mass[:-1].copy()
        margin[0] += st.theta * h * kappa
        bad = np.flatnonzero(h * g.dual * gam_d >= margin)
        if bad.size:
            with np.errstate(divide="ignore"):
                rate = g.dual * gam_d
                rate[0] -= st.theta * kappa
                dt_max = np.where(rate > 0, mass[:-1] / np.where(rate > 0, rate, 1.0), np.inf)
            j = int(bad[np.argmin(dt_max[bad])])          # the node with the smallest admissible dt
            raise ValueError(
                f"dt={h:.6g} is too large for the non-monotone distributed friction at node {j} "
                f"(ξ={g.xi_nodes[j]:.6g}, gamma={gam_d[j]:.6g}, density {g.rho_n[j]:.6g}): the implicit step is "
                f"uniquely solvable when dt*gamma(ξ_j) < ρ(ξ_j) at every node (the γ-shifted step stays "
                f"strongly convex; {bad.size} of {g.N} nodes violate it); the largest admissible dt is "
                f"{float(dt_max[j]):.6g}")
    if gam_d is None:
        ok, value = 1.0 - h * gN * gam_e / g.Gamma > 0, 1.0 - h * gN * gam_e / g.Gamma
    else:
        value = _bit_margin(st, h, kappa, gam_d)
        ok = value > 0
    if not ok:
        lo, hi = 0.0, h                      # bisection on the step size for the largest admissible dt
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            node_ok = gam_d is None or bool(np.all(mid * g.dual * gam_d < mass[:-1] + np.eye(1, g.N, 0).ravel()
                                                      * (st.theta * mid * kappa)))
            if node_ok and _bit_margin(st, mid, kappa, gam_d) > 0:
                lo = mid
            else:
                hi = mid
        raise ValueError(
            f"dt={h:.6g} is too large for the non-monotone bit law (gamma={gam_e:.6g}) at the bit node {g.N}: the "
            f"implicit step is uniquely solvable only if 1 - dt*g_N*gamma/Gamma > 0 (≈ J/dt + Gamma*G/c > gamma"
            f"{'' if gam_d is None else ', with g_N of the γ-shifted string'}), here the margin is {value:.3g}; "
            f"the largest admissible dt is {lo:.6g}; reduce dt")


class StepFactor:
    """Everything that depends on (h, impedance): banded H, its Cholesky factor, g = H⁻¹e_N, the
    coefficients of the step, and the formulas of the step in place (:meth:`rhs`,
    :meth:`selection`, :meth:`advance`, :meth:`power`) shared by :meth:`Stepper.step` and the
    compiled loop :class:`drill.numerics.fastloop.LeanLoop`."""

    def __init__(self, st: "Stepper", h: float, kappa: float):
        g = st.grid
        N = g.N
        th = st.theta
        w = g.G_c / g.dxi
        he = th * h
        # H = M + (θh)² KᵀW_cK + θhκ e_0e_0ᵀ: monotone's elimination of the strains (Stepper.elimination)
        el = st.elimination
        diag, off = el.bands(he, he * kappa)
        self.mass = el.A0.copy()      # M = diag(ρ_jΔ_j, J_h/Γ)
        self.h, self.kappa = h, kappa
        self.diag, self.off = diag, off
        ab = np.zeros((2, N + 1))
        ab[0, 1:] = off
        ab[1] = diag
        self.chol = cholesky_banded(ab, lower=False)
        e = np.zeros(N + 1)
        e[-1] = 1.0
        self.gvec = cho_solve_banded((self.chol, False), e)
        self.gN = float(self.gvec[-1])
        self.lam_bit = h * self.gN / g.Gamma
        _check_step_condition(st, h, kappa, self.mass, diag, off, self.gN)
        self.w = w
        self.lam_d = h * g.dual                # friction parameter at nodes j < N
        self.grid_N, self.Gamma, self.dual = N, g.Gamma, g.dual
        self.c1 = (th * (1.0 - th) * h) * w    # θ(1−θ)h W_c (the θ-part of the stress)
        self.hG, self.hc1 = h * g.G_c, h * self.c1   # h G_c and h c1: rhs forms h σ⁻ in one pass
        self.hdx = h / g.dxi
        self._data: dict[str, object] = {}

    def data(self, name: str, build=None):
        """The solvers' per-factor data ``name`` (the LDLᵀ of H, the banded inclusion, the fixed
        point's factor, ADMM's factorisation, the conic and monotone resolvents), built by ``build()``
        on first use and kept by this factor; None if absent and no ``build`` is given."""
        d = self._data
        if name not in d:
            if build is None:
                return None
            d[name] = build()
        return d[name]

    def H_matvec(self, v):
        out = self.diag * v
        out[:-1] += self.off * v[1:]
        out[1:] += self.off * v[:-1]
        return out

    # -- the formulas of the step (module docstring), in place: Stepper.step and the lean loop ---
    def rhs(self, th: float, tau: np.ndarray, v_old: np.ndarray, traction_old: float,
            u_new: float, r: np.ndarray, sig: np.ndarray, d: np.ndarray) -> None:
        """r = M v⁻ − h Kᵀ(σ⁻ + θ(1−θ) h W_c K v⁻) − h((1−θ) σ_top,k−1 + θ u_k) e_0 into ``r``
        (``sig``, ``d``: work arrays of length N)."""
        h, N = self.h, self.grid_N
        np.multiply(self.hG, tau, out=sig)
        if th != 1.0:
            np.subtract(v_old[1:], v_old[:-1], out=d)
            d *= self.hc1
            sig += d
        np.multiply(self.mass, v_old, out=r)
        r[0] += sig[0]
        dsig = d[:N - 1]
        np.subtract(sig[:-1], sig[1:], out=dsig)
        r[1:N] -= dsig
        r[N] -= sig[N - 1]
        r[0] -= h * ((1.0 - th) * traction_old + th * u_new)

    def selection(self, r: np.ndarray, v: np.ndarray, distributed: bool, f: np.ndarray | None = None):
        """(f_e, f_d): the friction selected by the step, from the residual r − H v of the
        inclusion H v + h ∂Φ(v) ∋ r (f_d None without distributed friction); or, when the solver
        selected it (``f``: f_d at the nodes, f_e last, as the banded inclusion gives it), that."""
        N = self.grid_N
        if f is not None:
            return float(f[N]), (f[:N] if distributed else None)
        res = r - self.H_matvec(v)
        return self.Gamma * res[N] / self.h, (res[:N] / self.lam_d if distributed else None)

    def advance(self, th: float, v: np.ndarray, v_old: np.ndarray, tau: np.ndarray, vbar: np.ndarray,
                d: np.ndarray) -> None:
        """v̄ = θ v_k + (1 − θ) v_{k−1} into ``vbar`` and τ_k = τ_{k−1} + h Δξ⁻¹ K v̄ in place."""
        if th != 1.0:
            np.multiply(v, th, out=vbar)
            vbar += (1.0 - th) * v_old
        elif vbar is not v:
            vbar[:] = v
        np.subtract(vbar[1:], vbar[:-1], out=d)
        d *= self.hdx
        tau += d

    def power(self, th: float, v: np.ndarray, vbar: np.ndarray, fe: float, fd, traction: float,
              traction_old: float) -> tuple[float, float]:
        """(supplied, dissipated) energy of the step: −h σ̄_top z̄ and h ⟨x_k, f_k⟩."""
        h, N = self.h, self.grid_N
        supplied = -h * (th * traction + (1.0 - th) * traction_old) * float(vbar[0])
        diss = h * v[N] * fe / self.Gamma
        if fd is not None:
            diss += h * dot(self.dual * v[:N], fd)
        return float(supplied), float(diss)


class Stepper:
    """Implicit one-step map of the discrete drill string (see the module docstring).

    The solvers with distributed friction (fixed point, monotone's banded solver, the counted
    ADMM fallback) are those of its :attr:`friction`, a
    :class:`drill.numerics.dfriction.DistributedFrictionSolver` (None without F_d); :meth:`compile`
    gives the same scheme as a preallocated loop (:class:`drill.numerics.fastloop.LeanLoop`)."""

    def __init__(self, grid: StaggeredGrid, scheme: str = "euler", theta: float = 0.5, solver: str = "fast",
                 newton_tol: float = 1e-12, newton_maxiter: int = 50, clarabel_tol: float = 1e-11,
                 admm_rounds: int = 400):
        if not isinstance(grid, StaggeredGrid):
            raise ValueError(f"grid must be a StaggeredGrid, got {type(grid).__name__}")
        if scheme not in ("euler", "theta"):
            raise ValueError(f"scheme must be 'euler' or 'theta', got {scheme!r}")
        if solver not in ("fast", "clarabel", "monotone"):
            raise ValueError(f"solver must be 'fast', 'clarabel' or 'monotone', got {solver!r}")
        th = 1.0 if scheme == "euler" else float(theta)
        if not (0.5 <= th <= 1.0):
            raise ValueError(f"theta must satisfy 1/2 <= theta <= 1 (energy-stable θ-scheme), got {theta}")
        self.grid, self.scheme, self.theta, self.solver = grid, scheme, th, solver
        self.newton_tol, self.newton_maxiter, self.clarabel_tol = newton_tol, newton_maxiter, clarabel_tol
        if int(admm_rounds) != admm_rounds or admm_rounds < 0:
            raise ValueError(f"admm_rounds must be an integer >= 0, got {admm_rounds}")
        self.admm_rounds = int(admm_rounds)
        self._cache: dict[tuple[float, float], StepFactor] = {}
        bit = grid.bit_friction
        self._bit_res = bit.scalar_resolver()        # the law's float resolvent (hot loop)
        self._bit_value = bit.scalar_value if bit.is_smooth else None     # smooth bit: direct residual
        fd = grid.fd_laws
        self._fd = fd
        self._groups_s, self._groups_r = [], []
        if fd is not None:
            # a family of one law class (a callable ξ -> Law(…) sampled at the nodes) is one law with
            # array parameters, one vectorised evaluation (monotone.laws.batch_laws)
            ids = np.array([j for j, l in enumerate(fd) if l is not None], np.int64)
            for law, k in batch_laws([fd[j] for j in ids]):
                (self._groups_s if law.is_smooth else self._groups_r).append((law, ids[k]))
        #: the distributed-friction solvers (None without F_d)
        self.friction = None
        if fd is not None:
            self.friction = DistributedFrictionSolver(grid, self._groups_s, self._groups_r, self._solve_bit_only,
                                                      newton_tol=newton_tol, newton_maxiter=newton_maxiter,
                                                      admm_rounds=self.admm_rounds)
        if solver == "clarabel":
            self._check_conic()

    @property
    def elimination(self):
        """The strain block eliminated from the step operator I + h(θ(D_h + κK) + B) (module
        docstring: H = M + (θh)² KᵀW_cK + θhκ e_0e_0ᵀ in the nodal velocities):
        :class:`monotone.solvers.banded.TwoBlockElimination` of D_h + K on X with the strains as X1
        and the scale (1/ρ_j, 1/J_h) to the velocities, K x = −b x_{L_0}/ρ_0 the impedance term;
        built once, its :meth:`~monotone.solvers.banded.TwoBlockElimination.bands` (θh, θhκ) per
        :class:`StepFactor`."""
        el = self.__dict__.get("_elimination")
        if el is None:
            import scipy.sparse as sp
            from monotone.solvers.banded import TwoBlockElimination

            g = self.grid
            N = g.N
            K = sp.csr_matrix((-g.b[N:N + 1] / g.rho_n[0], ([N], [N])), shape=(g.dim, g.dim))
            el = self._elimination = TwoBlockElimination(g.D + K, g.X.weights, np.arange(N),
                                                         scale=np.concatenate([1.0 / g.rho_n, [1.0 / g.J]]))
        return el

    @property
    def newton_counts(self) -> dict:
        """Cumulative work of the banded solver: global O(N) iterations, iterations and rounds of its
        local passes, and the steps that needed the counted fallback (zeros without F_d)."""
        if self.friction is None:
            return {"global": 0, "window": 0, "rounds": 0, "fallback_steps": 0}
        return self.friction.newton_counts

    # -- helpers ---------------------------------------------------------------------------------
    def factor(self, h: float, impedance: float = 0.0) -> StepFactor:
        """The (cached) step data for step size h and top impedance.  Step sizes equal to 12
        significant digits share one factorisation (t_k − t_{k−1} of a uniform partition varies
        in the last bits)."""
        key = (float(f"{float(h):.12g}"), float(impedance))
        f = self._cache.get(key)
        if f is None:
            if not np.isfinite(h) or h <= 0:
                raise ValueError(f"step size dt must be finite and > 0, got {h}")
            if not np.isfinite(impedance) or impedance < 0:
                raise ValueError(f"impedance must be finite and >= 0 (a dissipative top feedback), got {impedance}")
            if len(self._cache) > 16:
                self._cache.clear()
            f = StepFactor(self, key[0], float(impedance))
            if self.friction is not None and self.solver == "fast" and not self.friction.picard_ok(f):
                self.friction.banded(f)    # the banded inclusion is per-factor data: built with it, not in a step
            self._cache[key] = f
        return f

    def initial_state(self, x0: np.ndarray | None = None, t0: float = 0.0, u0: float = 0.0,
                      impedance: float = 0.0) -> StepState:
        """The state at t0 (default: the model's initial data on the grid); traction = impedance·z + u0."""
        g = self.grid
        x = g.initial_state() if x0 is None else g.X.check_vector(x0, "x0").copy()
        v = g.velocities(x)
        return StepState(float(t0), x, v, float(impedance * v[0] + u0), u=float(u0))

    def compile(self, h: float, impedance: float = 0.0):
        """The scheme of :meth:`step` for the constant step ``h`` and top ``impedance`` as a
        preallocated, mutating loop (:class:`drill.numerics.fastloop.LeanLoop`) built from this stepper's
        factorisation :meth:`factor` (h, impedance) and its solvers; equal to :meth:`step` to
        rounding.  ``solver="fast"`` only."""

        return LeanLoop(self, h, impedance)

    @property
    def bit_resolver(self):
        """The scalar bit resolvent x, lam[, v0] ↦ (I + lam F_e)⁻¹ x of the fast path."""
        return self._bit_res

    @property
    def has_distributed_friction(self) -> bool:
        return self._fd is not None

    def solve_fast(self, F: StepFactor, r: np.ndarray, v_old: np.ndarray) -> tuple[np.ndarray, int, np.ndarray | None]:
        """The O(N) solve of H v + h ∂Φ(v) ∋ r from the guess v_old: (v, Newton iterations, f), f the
        friction selected by the banded inclusion (f ∈ F(v), in the units of :meth:`StepFactor.selection`)
        or None where the path selects none (then the selection is the residual r − H v)."""
        return self._solve_fast(F, r, v_old)

    # -- the step --------------------------------------------------------------------------------
    def step(self, state: StepState, t_new: float, u_new: float, impedance: float = 0.0) -> StepState:
        """One implicit step from ``state`` to ``t_new`` with top input u_new: the new top
        traction is impedance·z_new + u_new.  Pure: ``state`` is not modified."""
        if not isinstance(state, StepState) or state.x.shape != (self.grid.dim,):
            raise ValueError(f"state must be a StepState of this grid (x of shape ({self.grid.dim},))")
        h = float(t_new) - state.t
        if not h > 0:
            raise ValueError(f"t_new must be > state.t, got t_new={t_new}, state.t={state.t}")
        if not np.isfinite(u_new):
            raise ValueError(f"u_new must be finite, got {u_new}")
        F = self.factor(h, impedance)
        h = F.h
        g = self.grid
        N, th = g.N, self.theta
        x_old, v_old = state.x, state.v
        r, sig, d = np.empty(N + 1), np.empty(N), np.empty(N)
        F.rhs(th, x_old[:N], v_old, state.traction, u_new, r, sig, d)
        try:
            if self.solver == "clarabel":
                v, its, f = self._solve_clarabel(F, r), 0, None
            elif self.solver == "monotone":
                v, its, f = self._solve_monotone(F, state, u_new), 0, None
            else:
                v, its, f = self._solve_fast(F, r, v_old)
        except (StepSolveError, NonFiniteError) as exc:
            raise at_time(exc, float(t_new)) from None
        fe, fd = F.selection(r, v, self._fd is not None, f)
        tau, vbar = x_old[:N].copy(), np.empty(N + 1)
        F.advance(th, v, v_old, tau, vbar, d)
        if not math.isfinite(dot(v, v) + dot(tau, tau)):   # one reduction per block
            raise locate_nonfinite(float(t_new), N, tau, v)
        x = np.concatenate([tau, g.rho_n * v[:-1], [g.J * v[N]]])
        traction = impedance * v[0] + u_new
        supplied, diss = F.power(th, v, vbar, fe, fd, traction, state.traction)
        return StepState(float(t_new), x, v, float(traction), float(u_new), float(supplied), float(diss),
                         float(fe), fd, its)

    def _solve_fast(self, F: StepFactor, r: np.ndarray, v_old: np.ndarray) -> tuple[np.ndarray, int, np.ndarray | None]:
        """The O(N) solve of H v + h ∂Φ(v) ∋ r (module docstring, ``solver="fast"``)."""
        if self.friction is None:
            return self._solve_bit_only(F, r), 0, None
        return self.friction.solve(F, r, v_old)

    # -- fast path: bit only ---------------------------------------------------------------------
    def _solve_bit_only(self, F: StepFactor, r: np.ndarray, y_guess: float | None = None) -> np.ndarray:
        def factor():                        # LDLᵀ of the tridiagonal H (LAPACK dpttrf), reused
            d, e, info = dpttrf(F.diag.copy(), F.off.copy())
            if info != 0:
                raise StepSolveError(f"the step matrix H is not positive definite (LAPACK dpttrf info={info})",
                                     t=math.nan, solver="cholesky", status=f"info={info}")
            return d, e
        ldl = F.data("ldl", factor)
        a, info = dpttrs(ldl[0], ldl[1], r)
        if info != 0:
            raise StepSolveError(f"tridiagonal solve failed (LAPACK dpttrs info={info})", t=math.nan,
                                 solver="cholesky", status=f"info={info}")
        aN = a.item(-1)
        vN = self._bit_res(aN, F.lam_bit, y_guess)
        s = (aN - vN) / F.gN
        v = a - s * F.gvec
        v[-1] = vN
        return v

    # -- general resolvent of the monotone layer ----------------------------------------------------
    def _solve_monotone(self, F: StepFactor, state: StepState, u_new: float) -> np.ndarray:
        """The step as the resolvent of the operator θD + θκK + B on X (not eliminated):
        x_k = (I + h(θD + θκK + B))⁻¹(x_{k−1} − h(1−θ)D x_{k−1} + h b((1−θ)σ_top,k−1 + θ u_k)),
        K x = −b · x_{L_0}/ρ_0 (the implicit impedance term, symmetric PSD in X), solved by
        ``monotone``'s general resolvent with clarabel (monotone.solvers.dispatch)."""
        from monotone import Linear

        g = self.grid
        th, h = self.theta, F.h
        def build():
            import scipy.sparse as sp

            K = sp.csr_matrix((-g.b[g.N:g.N + 1] / g.rho_n[0], ([g.N], [g.N])), shape=(g.dim, g.dim))
            return Linear(g.X, th * g.D + th * F.kappa * K, name="theta*D+K") + g.B_operator()
        op = F.data("mono", build)
        x_old = state.x
        rhs = x_old + h * g.b * ((1.0 - th) * state.traction + th * u_new)
        if th != 1.0:
            rhs = rhs - h * (1.0 - th) * (g.D @ x_old)
        res = op.resolve(rhs, h, method="clarabel")
        return g.velocities(np.asarray(res.value, float))

    # -- clarabel path -----------------------------------------------------------------------------
    def _conic_terms(self):
        """(node index, law, weight λ) for every friction term, λ = hΔ_j (nodes) or h/Γ (bit)/h."""
        g = self.grid
        terms = []
        if self._fd is not None:
            for j, l in enumerate(self._fd):
                if l is not None:
                    terms.append((j, l, g.dual[j]))
        terms.append((g.N, g.bit_friction, 1.0 / g.Gamma))
        return terms

    def _check_conic(self):
        for j, law, _ in self._conic_terms():
            if type(law).conic_potential is ScalarLaw.conic_potential:
                raise ValueError(f"solver='clarabel' needs friction laws with a conic potential (the hook "
                                 f"ScalarLaw.conic_potential); {type(law).__name__} at node {j} has none, "
                                 "use solver='fast'")

    def _conic_resolvent(self, F: StepFactor):
        """The eliminated step as ``monotone``'s conic resolvent (built once per factorisation).

        On the velocity space X_v = R^{N+1} with the weights w = σ(Δ_0, …, Δ_{N−1}, 1/Γ) and the
        Nemytskii relation B = (F_d(ξ_j, ·), F_e) (Zero where F_d is None), B = ∂Φ_w with
        Σ_i w_i φ_i(v_i) = σ(Σ_j Δ_j φ_d,j + φ_e/Γ), and the symmetric monotone linear part
        D = W⁻¹(H − W)/λ with λ = h/σ, the resolvent (I + λ(D + B))⁻¹ x with W x = r solves
        H v + h ∂Φ(v) ∋ r: its two-block matrix W(I + λD) is H.  σ = ½ min_i M_ii/w_i keeps
        H − W >= M/2 positive definite.  Returns (ConicResolvent, w)."""
        return F.data("conic", lambda: self._build_conic(F))

    def _build_conic(self, F: StepFactor):
        import scipy.sparse as sp
        from monotone import ConicResolvent, Linear, Nemytskii, Space, Zero

        g = self.grid
        w0 = np.concatenate([g.dual, [1.0 / g.Gamma]])
        sigma = 0.5 * float(np.min(F.mass / w0))
        w, lam = sigma * w0, F.h / sigma
        X = Space(w, name="X_v")
        H = sp.diags([F.off, F.diag, F.off], [-1, 0, 1], format="csr")
        D = Linear(X, sp.diags(1.0 / w) @ (H - sp.diags(w)) / lam, name="(H-W)/lam")
        zero = Zero()
        laws = ([zero] * g.N if self._fd is None else [zero if l is None else l for l in self._fd])
        B = Nemytskii(X, laws + [g.bit_friction])
        return ConicResolvent(B, lam, D, tol=self.clarabel_tol, max_iter=400, form="two-block"), w

    def _solve_clarabel(self, F: StepFactor, r: np.ndarray) -> np.ndarray:
        """The step by ``monotone``'s conic resolvent (clarabel, then its active-set polish, which
        is exact to rounding for polyhedral laws such as Coulomb)."""
        from monotone import ConvergenceError

        cr, w = self._conic_resolvent(F)
        try:
            res = cr.solve(r / w, polish=True)
        except ConvergenceError as exc:
            raise StepSolveError(f"clarabel did not solve the step QP: status {exc.status} (after {exc.iterations} "
                                 f"iterations)", t=math.nan, solver="clarabel", status=str(exc.status)) from None
        return np.asarray(res.value, float)
