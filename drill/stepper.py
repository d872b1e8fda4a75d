"""One implicit time step of the discrete drill string = one resolvent (scheme (2.2)).

The semi-discrete system of :mod:`drill.grid` is ẋ ∈ −D x − B(x) + b σ_top, with the top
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
  * other F_d: Newton on the linearised smooth laws (tridiagonal Jacobians), semismooth Newton on
    the resolvent residual v_j = J_{c_j h Δ_j F_j}(v_j − c_j((Hv)_j − r_j)) for set-valued laws,
    and the bit exactly through the Schur complement of each Newton matrix.  If Newton does not
    converge (it can cycle for large steps with strong set-valued F_d), it is globalised by ADMM
    (convergent for the convex step problem) with Newton restarts every 25 ADMM iterations; a
    ``ValueError`` with the reason is raised if that fails too (``admm_rounds`` restarts).
``solver="monotone"``: the same step, not eliminated, as the resolvent of θD + θκK + B on the
  energy space through ``monotone``'s general resolvent path (clarabel + active set); slow,
  an independent cross-check of the elimination.
``solver="clarabel"``: the same step as the convex program
  min ½ vᵀHv − rᵀv + h Σ Φ_i(v_i) (conic potentials: Coulomb |v|, viscous v², regularised
  Coulomb √(v²+ε²)) solved by clarabel's own API (one problem per (h, impedance); only the
  linear term is updated per step).  Laws without a conic potential raise ``ValueError``.

Non-monotone bit laws (F_e + γI monotone, γ > 0): the scalar bit inclusion
v_N + (h g_N/Γ) F_e(v_N) ∋ a_N is uniquely solvable for every a_N iff 1 − h g_N γ/Γ > 0.
Since 1/g_N ≈ J_h/Γ + h √(Gρ) (the bit mass plus the string's impedance over one step), this is
the characteristic-form condition J/h + Γ G/c > γ.  It is checked, and a ``ValueError``
naming dt and γ is raised otherwise.

Faults: a NaN/inf in the new state raises :class:`NonFiniteError` (a ``SolverFailure``) with the
step time ``t``, the ``component`` ("bit velocity y", "strain tau", "velocity v") and the cell or
node ``index`` (one reduction per step; the full scan only when it is not finite).  A step solve
that fails (Newton/fixed point/ADMM caps, clarabel status other than Solved) raises
:class:`StepSolveError` with ``t``, ``solver``, ``status`` and the last ``residual``.

The time loops of :func:`drill.simulate` and the closed loop run :class:`drill.fastloop.LeanLoop`,
the same scheme with everything precomputed (equal to :meth:`Stepper.step` to rounding).

API (pure functions: the input state is never mutated, so trial steps are free)::

    st = Stepper(grid, scheme="euler" | "theta", theta=0.5, solver="fast" | "clarabel")
    s0 = st.initial_state(x0=None, t0=0.0, u0=0.0, impedance=0.0)   # -> StepState
    s1 = st.step(s0, t_new, u_new, impedance=0.0)                    # -> StepState
    s1.y, s1.z, s1.traction, s1.x, s1.v, s1.supplied, s1.dissipated, s1.fe, s1.fd

``traction`` is σ_top,k = impedance·z_k + u_k (the torque actually applied at the top).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_solve_banded, cholesky_banded, solve_banded
from scipy.linalg.lapack import dgtsv, dpbtrs, dpttrf, dpttrs

from monotone.scalar import ScalarLaw
from .errors import NonFiniteError, SolverFailure, StepSolveError
from .friction import law_gamma
from .grid import StaggeredGrid

__all__ = ["StepState", "Stepper", "NonFiniteError", "StepSolveError"]


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """aᵀb without multithreaded BLAS for long vectors: OpenBLAS's threaded ddot busy-waits its
    worker threads, which costs ~10x the CPU time of the single-threaded loop (measured: 11.8 vs
    0.8 ns per element at n = 2e5 on a loaded 2-core machine)."""
    return float(np.dot(a, b)) if a.size < 4096 else float(np.einsum("i,i->", a, b))


def _locate_nonfinite(t: float, N: int, tau: np.ndarray, v: np.ndarray, traction: float = 0.0) -> NonFiniteError:
    """The :class:`NonFiniteError` naming the first non-finite component of (tau, v)."""
    bad_tau = np.flatnonzero(~np.isfinite(tau))
    if not math.isfinite(float(v[N])):        # the bit first: a non-finite bit law spreads from there
        comp, idx, val, where = "bit velocity y", N, float(v[N]), "in the bit velocity y"
    elif bad_tau.size:
        comp, idx, val = "strain tau", int(bad_tau[0]), float(tau[bad_tau[0]])
        where = f"in the strain tau at cell {idx}"
    else:
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            comp, idx, val = "velocity v", int(bad[0]), float(v[bad[0]])
            where = f"in the velocity v at node {idx}" + (" (the top velocity z)" if idx == 0 else "")
        elif not np.isfinite(traction):
            comp, idx, val, where = "top traction", None, float(traction), "in the top traction"
        else:
            comp, idx, val, where = "energy", None, float("inf"), "in the stored energy (overflow)"
    return NonFiniteError(f"non-finite value ({val}) at t = {t:.6g} {where}; reduce dt or check the "
                          f"friction laws and the input", t=float(t), component=comp, index=idx)


@dataclass(frozen=True)
class StepState:
    """The discrete state at time t and what the step that produced it selected.

    x: (τ, L, L_b); v: nodal velocities (v[0] = z, v[-1] = y); traction: top torque
    G τ(0,t) = impedance·z + u; u: the input u passed to the step; supplied / dissipated: the
    energy supplied at the top (−h σ̄_top z̄) and dissipated by friction (h ⟨x_k, f_k⟩) in that
    step; fe, fd: the friction torques selected (F_e(y) ∋ fe, F_d(ξ_j, v_j) ∋ fd_j);
    iterations: Newton iterations (0 for closed-form steps).
    """

    t: float
    x: np.ndarray
    v: np.ndarray
    traction: float
    u: float = 0.0
    supplied: float = 0.0
    dissipated: float = 0.0
    fe: float = 0.0
    fd: np.ndarray | None = None
    iterations: int = 0

    @property
    def y(self) -> float:
        return float(self.v[-1])

    @property
    def z(self) -> float:
        return float(self.v[0])


def _at_time(exc, t: float):
    """``exc`` with the step time set (and prefixed to the message)."""
    exc.t = t
    msg = exc.args[0]
    exc.args = ((msg.replace("t = nan", f"t = {t:.6g}") if "t = nan" in msg else f"step to t = {t:.6g}: {msg}"),) \
        + exc.args[1:]
    return exc


class _NewtonFailure(SolverFailure):
    """Semismooth Newton did not converge (triggers the ADMM globalisation)."""


def _has_param_repr(law) -> bool:
    """Whether repr(law) encodes its parameters (laws of drill.friction / monotone define it)."""
    return type(law).__repr__ is not object.__repr__


class _Factor:
    """Everything that depends on (h, impedance): banded H, its Cholesky factor, g = H⁻¹e_N."""

    def __init__(self, st: "Stepper", h: float, kappa: float):
        g = st.grid
        N = g.N
        th = st.theta
        w = g.G_c / g.dxi
        he = th * h
        diag = np.concatenate([g.rho_n * g.dual, [g.J / g.Gamma]]).copy()
        self.mass = diag.copy()
        diag[:-1] += he * he * w
        diag[1:] += he * he * w
        diag[0] += he * kappa
        off = -he * he * w            # H_{c,c+1}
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
        gam = law_gamma(g.bit_friction)
        if gam > 0 and not 1.0 - self.lam_bit * gam > 0:
            raise ValueError(
                f"dt={h:.6g} is too large for the non-monotone bit law (gamma={gam:.6g}): the implicit step "
                f"is uniquely solvable only if 1 - dt*g_N*gamma/Gamma > 0 (≈ J/dt + Gamma*G/c > gamma), "
                f"here 1 - dt*g_N*gamma/Gamma = {1 - self.lam_bit * gam:.3g}; reduce dt")
        self.w = w
        self.lam_d = h * g.dual                # friction parameter at nodes j < N
        self._clarabel = None

    def H_matvec(self, v):
        out = self.diag * v
        out[:-1] += self.off * v[1:]
        out[1:] += self.off * v[:-1]
        return out


class Stepper:
    """Implicit one-step map of the discrete drill string (see the module docstring)."""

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
        self._cache: dict[tuple[float, float], _Factor] = {}
        bit = grid.bit_friction
        self._bit_res = bit.scalar_resolver()        # the law's float resolvent (hot loop)
        #: cumulative Newton work: global O(N) updates, window updates, window rounds
        self.newton_counts = {"global": 0, "window": 0, "rounds": 0}
        self._bit_value = bit.scalar_value if bit.is_smooth else None     # smooth bit: direct residual
        fd = grid.fd_laws
        self._fd = fd
        self._groups_s, self._groups_r = [], []
        if fd is not None:
            groups: dict[object, list[int]] = {}
            for j, l in enumerate(fd):
                if l is not None:
                    # equal laws (same class and parameters, e.g. a callable ξ -> Law(…) returning
                    # fresh but equal objects) share one vectorised evaluation
                    groups.setdefault((type(l), repr(l)) if _has_param_repr(l) else id(l), []).append(j)
            for ids in groups.values():
                law = fd[ids[0]]
                (self._groups_s if law.is_smooth else self._groups_r).append((law, np.array(ids)))
        if solver == "clarabel":
            self._check_conic()

    # -- helpers ---------------------------------------------------------------------------------
    def factor(self, h: float, impedance: float = 0.0) -> _Factor:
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
            f = _Factor(self, key[0], float(impedance))
            self._cache[key] = f
        return f

    def initial_state(self, x0: np.ndarray | None = None, t0: float = 0.0, u0: float = 0.0,
                      impedance: float = 0.0) -> StepState:
        """The state at t0 (default: the model's initial data on the grid); traction = impedance·z + u0."""
        g = self.grid
        x = g.initial_state() if x0 is None else g.X.check_vector(x0, "x0").copy()
        v = g.velocities(x)
        return StepState(float(t0), x, v, float(impedance * v[0] + u0), u=float(u0))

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
        tau_old = x_old[:N]
        sig = g.G_c * tau_old
        if th != 1.0:
            sig = sig + (th * (1.0 - th) * h) * F.w * (v_old[1:] - v_old[:-1])
        r = F.mass * v_old
        r[0] += h * sig[0]
        r[1:N] -= h * (sig[:-1] - sig[1:])
        r[N] -= h * sig[N - 1]
        r[0] -= h * ((1.0 - th) * state.traction + th * u_new)
        try:
            if self.solver == "clarabel":
                v, its = self._solve_clarabel(F, r), 0
            elif self.solver == "monotone":
                v, its = self._solve_monotone(F, state, u_new), 0
            else:
                v, its = self._solve_fast(F, r, v_old)
        except (StepSolveError, NonFiniteError) as exc:
            raise _at_time(exc, float(t_new)) from None
        # selected friction torques from the residual of the inclusion H v + h dPhi(v) ∋ r
        res = r - F.H_matvec(v)
        fe = g.Gamma * res[N] / h
        fd = res[:N] / F.lam_d if self._fd is not None else None
        vbar = th * v + (1.0 - th) * v_old if th != 1.0 else v
        tau = tau_old + h * (vbar[1:] - vbar[:-1]) / g.dxi
        if not math.isfinite(_dot(v, v) + _dot(tau, tau)):   # one reduction per block
            raise _locate_nonfinite(float(t_new), N, tau, v)
        x = np.concatenate([tau, g.rho_n * v[:-1], [g.J * v[N]]])
        traction = impedance * v[0] + u_new
        sig_bar = th * traction + (1.0 - th) * state.traction
        supplied = -h * sig_bar * vbar[0]
        diss = h * v[N] * fe / g.Gamma
        if fd is not None:
            diss += h * _dot(g.dual * v[:N], fd)
        return StepState(float(t_new), x, v, float(traction), float(u_new), float(supplied), float(diss),
                         float(fe), fd, its)

    def _solve_fast(self, F: _Factor, r: np.ndarray, v_old: np.ndarray) -> tuple[np.ndarray, int]:
        """The O(N) solve of H v + h ∂Φ(v) ∋ r (module docstring, ``solver="fast"``)."""
        if self._fd is None:
            return self._solve_bit_only(F, r), 0
        if self._picard_ok(F):
            return self._solve_picard(F, r, v_old)
        try:
            return self._solve_newton(F, r, v_old)
        except _NewtonFailure as exc:
            # globalisation: ADMM (convergent for the convex step problem), restarting
            # semismooth Newton from its iterates until Newton converges
            self._admm_last_residual = getattr(exc, "residual", None)
            return self._solve_admm_newton(F, r, v_old)

    # -- fast path: bit only ---------------------------------------------------------------------
    def _global_groups_s(self):
        """The smooth friction groups with slices for contiguous indices."""
        gg = getattr(self, "_gg_s", None)
        if gg is None:
            gg = self._gg_s = self._window_groups(self._groups_s, 0, self.grid.N)
        return gg

    def _solve_bit_only(self, F: _Factor, r: np.ndarray, y_guess: float | None = None) -> np.ndarray:
        ldl = getattr(F, "_ldl", None)
        if ldl is None:                      # LDLᵀ of the tridiagonal H (LAPACK dpttrf), reused
            d, e, info = dpttrf(F.diag.copy(), F.off.copy())
            if info != 0:
                raise StepSolveError(f"the step matrix H is not positive definite (LAPACK dpttrf info={info})",
                                     t=math.nan, solver="cholesky", status=f"info={info}")
            ldl = F._ldl = (d, e)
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

    # -- fast path: smooth distributed friction with a small Lipschitz constant -------------------
    def _picard_ok(self, F: _Factor) -> bool:
        """Fixed-point iteration v ← S(r − hΔ F_d(v)) (S: the F_d-free step, factorised) is a
        contraction in the H-norm with factor q = max_j hΔ_j L_j/(ρ_jΔ_j) (L_j the Lipschitz
        constant of F_d at node j; the step operator S is nonexpansive from the M⁻¹- to the H-norm
        for a monotone bit law).  For a non-monotone bit law (F_e + γI monotone) S is Lipschitz
        with constant 1/(1 − λγ), λ = h g_N/Γ: with a = H⁻¹r split H-orthogonally as
        a = a_⊥ + (a_N/g_N) g, S(r) = a_⊥ + (J_{λF_e}(a_N)/g_N) g and J_{λF_e} is
        1/(1 − λγ)-Lipschitz; so the factor is q/(1 − λγ).  Used when every F_d law is smooth
        with known L and that factor is <= 0.05 (e.g. the §5 loop: 0.3·arctan, the §5 bit law)."""
        q = getattr(F, "_picard_q", None)
        if q is None:
            q = np.inf
            gam = law_gamma(self.grid.bit_friction)
            if not self._groups_r and 1.0 - F.lam_bit * gam > 0 and \
                    all(law.lipschitz is not None for law, _ in self._groups_s):
                q = 0.0
                for law, idx in self._groups_s:
                    q = max(q, float(np.max(F.lam_d[idx] * law.lipschitz / F.mass[idx])))
                q /= 1.0 - F.lam_bit * gam
            F._picard_q = q
        return q <= 0.05

    def _solve_picard(self, F: _Factor, r: np.ndarray, v0: np.ndarray) -> tuple[np.ndarray, int]:
        lam = F.lam_d
        q = F._picard_q
        v = v0
        scale = 1.0 + np.max(np.abs(r) / F.diag)
        tol = self.newton_tol * scale * (1.0 - q) / max(q, 1e-300)
        groups = self._global_groups_s()
        rhs = np.empty_like(r)
        for it in range(1, self.newton_maxiter + 1):
            rhs[:] = r
            for law, sel in groups:
                rhs[sel] -= lam[sel] * law.value(v[sel])
            v_new = self._solve_bit_only(F, rhs, float(v[-1]))
            if not math.isfinite(_dot(v_new, v_new)):
                raise _locate_nonfinite(math.nan, self.grid.N, np.zeros(0), v_new)
            # a-posteriori bound: |v* − v_new|_H <= q/(1−q) |v_new − v|_H
            change = float(np.max(np.abs(v_new - v)))
            if change <= tol:
                return v_new, it
            v = v_new
        raise StepSolveError(f"fixed-point iteration for the step with smooth distributed friction did not converge "
                             f"in {self.newton_maxiter} iterations (contraction factor {q:.3g}); reduce dt",
                             t=math.nan, solver="picard", status="MaxIterations",
                             residual=change)

    # -- fast path: distributed friction, (semismooth) Newton ------------------------------------
    def _newton_halfwidth(self, F: _Factor) -> int:
        """Half-width of the local Newton windows: the number of nodes over which the Green's
        function of the tridiagonal step matrix decays by 1e-18 (decay factor per node
        μ = (d − √(d² − 4e²))/(2|e|) for the weakest diagonal dominance d/|e| of H)."""
        w = getattr(F, "_newton_w", None)
        if w is None:
            # weakest dominance d_j/√|e_{j−1} e_j| over the interior rows (the end rows have one
            # neighbour); the Green's function of such a row decays like μ^|i−j|
            d, e = F.diag[1:-1], np.abs(F.off)
            ratio = float(np.min(d / np.maximum(np.sqrt(e[:-1] * e[1:]), 1e-300))) if d.size else np.inf
            if not np.isfinite(ratio) or ratio > 1e12:
                w = 8
            else:
                # μ = (r − √(r² − 4))/2 without cancellation (r ≫ 2: mass-dominated steps)
                mu = 2.0 / (ratio + math.sqrt(max(ratio * ratio - 4.0, 0.0)))
                w = int(math.ceil(41.5 / max(-math.log(min(max(mu, 1e-300), 1.0 - 1e-12)), 1e-12))) + 8
            F._newton_w = w
        return w

    @staticmethod
    def _window_groups(groups, lo: int, hi: int):
        """The friction groups restricted to nodes lo..hi−1, with window-local indices (a slice
        where the indices are contiguous)."""
        out = []
        for law, idx in groups:
            i0, i1 = np.searchsorted(idx, lo), np.searchsorted(idx, hi)
            if i1 <= i0:
                continue
            loc = idx[i0:i1] - lo
            if loc[-1] - loc[0] + 1 == loc.size:
                loc = slice(int(loc[0]), int(loc[-1]) + 1)
            out.append((law, loc))
        return out

    def _newton_window(self, F: _Factor, r: np.ndarray, v: np.ndarray, lo: int, hi: int, tol: float,
                       max_updates: int):
        """Semismooth Newton on the nodes lo..hi−1 with v outside fixed (v updated in place).

        Residual of the inclusion (velocity units): smooth rows c_j((Hv)_j − r_j + λ_j F_j(v_j)),
        set-valued rows φ_j = v_j − J_{c_jλ_jF_j}(v_j − c_j((Hv)_j − r_j)), c_j = 1/H_jj, and the
        bit row (in the window iff hi = N+1) in the same resolvent form with F_e/Γ (every update
        solves it exactly through the Schur complement).  Returns (updates, converged, max
        residual, global indices with residual > tol)."""
        g = self.grid
        N = g.N
        has_bit = hi == N + 1
        n = hi - lo
        nf = n - 1 if has_bit else n                 # friction rows (nodes < N)
        diag, off = F.diag[lo:hi], F.off[lo:hi - 1]
        rw = r[lo:hi].copy()
        if lo > 0:
            rw[0] -= F.off[lo - 1] * v[lo - 1]
        if hi < N + 1:
            rw[-1] -= F.off[hi - 1] * v[hi]
        lam = F.lam_d[lo:lo + nf]
        c = F._c_rows[lo:lo + nf]
        if lo == 0 and hi == N + 1:
            if getattr(self, "_global_groups", None) is None:
                self._global_groups = (self._window_groups(self._groups_s, 0, N),
                                       self._window_groups(self._groups_r, 0, N))
            gs, gr = self._global_groups
        else:
            gs = self._window_groups(self._groups_s, lo, lo + nf)
            gr = self._window_groups(self._groups_r, lo, lo + nf)
        cN = 1.0 / F.diag[-1]
        lamN = cN * F.h / g.Gamma
        vw = v[lo:hi]
        resid = np.zeros(n)
        ab = np.empty((3, n))
        Hv = np.empty(n)
        gam = F._bit_gamma
        updates = 0
        while True:
            np.multiply(diag, vw, out=Hv)
            if n > 1:
                Hv[:-1] += off * vw[1:]
                Hv[1:] += off * vw[:-1]
            Hv -= rw                                  # (Hv − r) on the window
            cache_s, cache_r = [], []
            for law, sel in gs:
                fv = law.value(vw[sel])
                resid[sel] = c[sel] * (Hv[sel] + lam[sel] * fv)
                cache_s.append(fv)
            for law, sel in gr:
                cj = c[sel]
                vj = vw[sel]
                arg = vj - cj * Hv[sel]
                Jv = law.resolvent_batch(arg, cj * lam[sel])
                resid[sel] = vj - Jv
                cache_r.append((arg, Jv))
            if has_bit:
                yN = float(vw[-1])
                if self._bit_value is not None:        # smooth bit law: c_N((Hv − r)_N + (h/Γ) F_e(y))
                    resid[-1] = cN * float(Hv[-1]) + lamN * self._bit_value(yN)
                else:
                    resid[-1] = yN - self._bit_res(yN - cN * float(Hv[-1]), lamN)
            resmax = float(np.max(np.abs(resid)))
            if not math.isfinite(resmax):
                j = int(np.flatnonzero(~np.isfinite(resid))[0])
                comp = "bit velocity y" if has_bit and j == n - 1 else "velocity v"
                raise NonFiniteError(f"semismooth Newton: non-finite residual in the {comp} at node {lo + j}; "
                                     f"check the friction laws or reduce dt", t=math.nan, component=comp,
                                     index=lo + j)
            if resmax <= tol:
                for (law, sel), (arg, Jv) in zip(gr, cache_r):
                    vw[sel] = Jv          # exact zeros on the sticking set (not linear-solve rounding)
                return updates, True, resmax, None
            if updates >= max_updates:
                return updates, False, resmax, np.flatnonzero(np.abs(resid) > tol) + lo
            # Newton matrix (tridiagonal, banded layout ab[1 + i - j, j] = A[i, j]) and right-hand
            # side of the linearised system A v_new (+ s e_N) = rhs
            ab[0, 0] = 0.0
            ab[0, 1:] = off
            ab[1] = diag
            ab[2, :-1] = off
            ab[2, -1] = 0.0
            rhs = rw.copy()
            for (law, sel), fv in zip(gs, cache_s):
                vi = vw[sel]
                li = lam[sel]
                dv = law.derivative(vi)
                ab[1, sel] += li * dv
                rhs[sel] += li * (dv * vi - fv)
            if gr:
                up, dn = ab[0, 1:], ab[2, :-1]        # A[j, j+1], A[j+1, j]
                for (law, sel), (arg, _) in zip(gr, cache_r):
                    # row j of the semismooth Newton matrix: (1 − P) e_j + P c_j H_j,:  (P ∈ ∂J)
                    if isinstance(sel, slice):          # contiguous rows a..b−1: slices, no gathers
                        a0, b0 = sel.start, sel.stop
                        Pc = law.resolvent_slope(arg, c[sel] * lam[sel]) * c[sel]
                        ab[1, a0:b0] = 1.0
                        Av = vw[a0:b0].copy()
                        bb = min(b0, n - 1)             # rows with a right neighbour
                        if bb > a0:
                            np.multiply(Pc[:bb - a0], off[a0:bb], out=up[a0:bb])
                            Av[:bb - a0] += up[a0:bb] * vw[a0 + 1:bb + 1]
                        aa = max(a0, 1)                 # rows with a left neighbour
                        if b0 > aa:
                            np.multiply(Pc[aa - a0:], off[aa - 1:b0 - 1], out=dn[aa - 1:b0 - 1])
                            Av[aa - a0:] += dn[aa - 1:b0 - 1] * vw[aa - 1:b0 - 1]
                        np.subtract(Av, resid[sel], out=rhs[sel])
                        continue
                    idx = np.arange(n)[sel]
                    Pc = law.resolvent_slope(arg, c[sel] * lam[sel]) * c[sel]
                    ab[1, idx] = 1.0
                    Av = vw[idx].copy()
                    hiok = idx + 1 < n
                    ih = idx[hiok]
                    up[ih] = Pc[hiok] * off[ih]
                    Av[hiok] += up[ih] * vw[ih + 1]
                    lok = idx >= 1
                    il = idx[lok]
                    dn[il - 1] = Pc[lok] * off[il - 1]
                    Av[lok] += dn[il - 1] * vw[il - 1]
                    rhs[idx] = Av - resid[sel]
            if has_bit:
                rhs2 = np.zeros((n, 2))
                rhs2[:, 0] = rhs
                rhs2[-1, 1] = 1.0
                _, _, _, sol, info = dgtsv(ab[2, :-1], ab[1], ab[0, 1:], rhs2)
            else:
                _, _, _, sol, info = dgtsv(ab[2, :-1], ab[1], ab[0, 1:], rhs)
            if info != 0:
                raise StepSolveError(f"semismooth Newton: singular tridiagonal Newton matrix (LAPACK info={info})",
                                     t=math.nan, solver="newton", status=f"info={info}", residual=resmax)
            if has_bit:
                a, gv = sol[:, 0], sol[:, 1]
                gN = gv[-1]
                if not gN > 0:
                    raise StepSolveError("semismooth Newton: the Schur complement of the bit is not positive "
                                         f"(g_N={gN:.3g}); the step is ill-posed", t=math.nan, solver="newton",
                                         status="IllPosed", residual=resmax)
                lb = F.h * gN / g.Gamma
                if gam > 0 and not 1.0 - lb * gam > 0:
                    raise ValueError(f"dt={F.h:.6g} is too large for the non-monotone bit law (gamma={gam:.6g}): "
                                     f"1 - dt*g_N*gamma/Gamma = {1 - lb * gam:.3g} <= 0; reduce dt")
                vN = self._bit_res(float(a[-1]), lb, float(vw[-1]))
                s = (a[-1] - vN) / gN
                a -= s * gv
                a[-1] = vN
            else:
                a = sol
            vw[:] = a
            updates += 1

    def _solve_newton(self, F: _Factor, r: np.ndarray, v0: np.ndarray, final: bool = False) -> tuple[np.ndarray, int]:
        """Semismooth Newton for H v + h ∂Φ(v) ∋ r from v0, accelerated by local windows.

        Why local windows: in the semismooth Newton matrix a sticking node j has the row e_j,
        which decouples it, so one update can move the stick/slip boundary by at most one node.
        Warm-started from the previous step, the iteration count is the number of nodes the
        boundary crosses in one step, ≈ the Courant number h c/Δξ plus the smeared tail of the
        implicit front (measured: 22 iterations per step at N = 1e5, Δt = 1e-4, Coulomb F_d
        everywhere; each a full O(N) iteration).  Starting instead from the friction-free step
        (all sliding) makes the two-sided Coulomb iteration cycle (sign flips at the overshooting
        front; measured).  So after each global update the remaining residual is inspected: if it
        lives in clusters much shorter than N, Newton is continued on windows around them (the
        outside held fixed; the window half-width is the decay length of H's Green's function to
        1e-18, so the neglected coupling is below the tolerance), and the global residual is
        checked again.  Converged means the *global* residual is below the tolerance, as before.
        Caps: ``newton_maxiter`` global updates and ``newton_maxiter`` window rounds, each window
        solve at most 4·``newton_maxiter`` updates (an O(window) cost); the iteration count
        returned is the number of all updates, global and windowed."""
        g = self.grid
        N = g.N
        if getattr(F, "_c_rows", None) is None:
            F._c_rows = 1.0 / F.diag[:N]           # scales rows to velocity units
            F._bit_gamma = law_gamma(g.bit_friction)
        v = v0.copy()
        scale = 1.0 + float(np.max(np.abs(r) / F.diag))     # velocity scale of the step
        tol = self.newton_tol * scale
        maxit = self.newton_maxiter
        w = self._newton_halfwidth(F)
        total = glob = rounds = 0
        if N + 1 < 8 * w + 8:
            # too short for windows (each ≥ 2w+1 nodes, at most a quarter of the string)
            k, ok, resmax, bad = self._newton_window(F, r, v, 0, N + 1, tol, maxit)
            self.newton_counts["global"] += k
            if ok:
                return v, k
            total = glob = maxit
        else:
            k, ok, resmax, bad = self._newton_window(F, r, v, 0, N + 1, tol, 0)      # residual at v0
        while not ok and glob < maxit and rounds < maxit:
            # clusters of the remaining residual, continued on windows around them if they are small
            cuts = np.flatnonzero(np.diff(bad) > 2 * w) + 1
            wins = []
            for part in np.split(bad, cuts):
                lo, hi = max(0, int(part[0]) - w), int(part[-1]) + w + 1
                wins.append((lo, N + 1 if hi >= N else hi))
            done = 0
            if sum(hi - lo for lo, hi in wins) <= (N + 1) // 4:
                rounds += 1
                self.newton_counts["rounds"] += 1
                for lo, hi in wins:
                    k, _, _, _ = self._newton_window(F, r, v, lo, hi, tol, 4 * maxit)
                    total += k
                    done += k
                    self.newton_counts["window"] += k
            if done:
                k, ok, resmax, bad = self._newton_window(F, r, v, 0, N + 1, tol, 0)     # global check
            else:
                k, ok, resmax, bad = self._newton_window(F, r, v, 0, N + 1, tol, 1)     # global update
                total += k
                glob += k
                self.newton_counts["global"] += k
        if ok:
            return v, total
        msg = (f"semismooth Newton for the step with distributed friction did not converge in "
               f"{self.newton_maxiter} iterations (residual {resmax:.3g}, "
               f"tolerance {tol:.3g}){' after the ADMM fallback' if final else ''}; "
               f"reduce dt or raise newton_maxiter")
        exc = (StepSolveError(msg, t=math.nan, solver="admm", status="MaxIterations")
               if final else _NewtonFailure(msg))
        exc.residual = resmax
        raise exc

    def _solve_admm_newton(self, F: _Factor, r: np.ndarray, v0: np.ndarray, inner: int = 25) -> tuple[np.ndarray, int]:
        """ADMM for min ½vᵀHv − rᵀv + h Σ Φ_j(v_j) with the splitting v = w and the diagonal
        penalty P = sqrt(diag(M) diag(H)):
            v ← (H + P)⁻¹(r + P(w − μ)),  w_j ← J_{λ_j/P_j F_j}(v_j + μ_j),  μ ← μ + v − w,
        convergent for convex Φ (monotone laws).  Every ``inner`` ADMM iterations semismooth Newton
        is restarted from w (a few iterations); the first Newton success is returned."""
        g = self.grid
        N = g.N
        p = np.sqrt(F.mass * F.diag)
        if getattr(F, "_admm_chol", None) is None:
            ab = np.zeros((2, N + 1))
            ab[0, 1:] = F.off
            ab[1] = F.diag + p
            F._admm_chol = cholesky_banded(ab, lower=False)
        lam = np.concatenate([F.lam_d, [F.h / g.Gamma]]) / p
        laws = list(self._groups_s) + list(self._groups_r) + [(g.bit_friction, np.array([N]))]
        w = v0.copy()
        mu = np.zeros(N + 1)
        maxit = self.newton_maxiter
        rounds = self.admm_rounds
        total = 0
        try:
            self.newton_maxiter = 8
            for _ in range(rounds):
                for _ in range(inner):
                    v, info = dpbtrs(F._admm_chol, r + p * (w - mu))
                    w = v + mu
                    for law, idx in laws:
                        w[idx] = law.resolvent_batch(w[idx], lam[idx])
                    mu = mu + v - w
                total += inner
                try:
                    v, its = self._solve_newton(F, r, w)
                    return v, total + its
                except _NewtonFailure as exc:
                    self._admm_last_residual = getattr(exc, "residual", None)
                    continue
        finally:
            self.newton_maxiter = maxit
        last = getattr(self, "_admm_last_residual", None)
        raise StepSolveError(f"the step with distributed friction did not converge: semismooth Newton failed and "
                             f"{rounds * inner} ADMM iterations with Newton restarts did not help"
                             f"{'' if last is None else f' (last Newton residual {last:.3g})'}; reduce dt",
                             t=math.nan, solver="admm", status="MaxIterations", residual=last)

    # -- general resolvent of the monotone layer ----------------------------------------------------
    def _solve_monotone(self, F: _Factor, state: StepState, u_new: float) -> np.ndarray:
        """The step as the resolvent of the operator θD + θκK + B on X (not eliminated):
        x_k = (I + h(θD + θκK + B))⁻¹(x_{k−1} − h(1−θ)D x_{k−1} + h b((1−θ)σ_top,k−1 + θ u_k)),
        K x = −b · x_{L_0}/ρ_0 (the implicit impedance term, symmetric PSD in X), solved by
        ``monotone``'s general resolvent with clarabel (monotone.resolvent)."""
        from monotone import Linear

        g = self.grid
        th, h = self.theta, F.h
        if getattr(F, "_mono", None) is None:
            import scipy.sparse as sp

            K = sp.csr_matrix((-g.b[g.N:g.N + 1] / g.rho_n[0], ([g.N], [g.N])), shape=(g.dim, g.dim))
            F._mono = Linear(g.X, th * g.D + th * F.kappa * K, name="theta*D+K") + g.B_operator()
        x_old = state.x
        rhs = x_old + h * g.b * ((1.0 - th) * state.traction + th * u_new)
        if th != 1.0:
            rhs = rhs - h * (1.0 - th) * (g.D @ x_old)
        res = F._mono.resolve(rhs, h, method="clarabel")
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

    def _build_clarabel(self, F: _Factor):
        """min ½vᵀHv − rᵀv + Σ λ_j Φ_j(v_j): the conic forms are the laws' own
        (``ScalarLaw.conic_potential``), assembled by ``monotone.conic.ConicBuilder``."""
        import clarabel
        import scipy.sparse as sp
        from monotone.conic import ConicBuilder

        n = self.grid.N + 1
        builder = ConicBuilder(n)
        for j, law, wgt in self._conic_terms():
            law.conic_potential(builder, np.array([j]), np.ones(1), np.array([F.h * wgt]))
        H = sp.diags([F.diag, F.off], [0, 1], shape=(n, n), format="csc")
        P, q, A, b, cones = builder.assemble(H)
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False
        for k in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio"):
            setattr(settings, k, self.clarabel_tol)
        settings.max_iter = 400
        F._clarabel = {"P": P, "A": A, "b": b, "cones": cones, "settings": settings, "q": q, "n": n,
                       "solver": None}

    def _solve_clarabel(self, F: _Factor, r: np.ndarray) -> np.ndarray:
        import clarabel

        if F._clarabel is None:
            self._build_clarabel(F)
        C = F._clarabel
        q = C["q"].copy()
        q[:C["n"]] -= r
        solver = C["solver"]
        if solver is not None:
            try:
                solver.update(q=q)
            except Exception:  # noqa: BLE001 - older clarabel without data updates: rebuild
                solver = None
        if solver is None:
            solver = clarabel.DefaultSolver(C["P"], q, C["A"], C["b"], C["cones"], C["settings"])
            C["solver"] = solver
        sol = solver.solve()
        status = str(sol.status)
        if status != "Solved":
            raise StepSolveError(f"clarabel did not solve the step QP: status {status} (after {sol.iterations} "
                                 f"iterations)", t=math.nan, solver="clarabel", status=status)
        v = np.asarray(sol.x[:C["n"]], float)
        return self._polish(F, r, v)

    def _polish(self, F: _Factor, r: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Active-set polishing of the interior-point solution (Coulomb terms only): fix the
        sticking set {|v_j| small} and the signs elsewhere, solve the resulting linear KKT system
        exactly and accept it iff it satisfies the optimality conditions (multipliers in
        [−1, 1] on the sticking set, unchanged signs elsewhere).  An interior-point method is
        only ~sqrt(tol) accurate at the degenerate stick/slip transition; this removes that."""
        terms = []
        for j, law, wgt in self._conic_terms():
            ab = _coulomb_form(law)
            if ab is None:
                return v
            terms.append((j, ab, wgt))
        scale = 1.0 + np.max(np.abs(v))
        for thr in (1e-9, 1e-7, 1e-5, 1e-3):
            vp = self._polish_try(F, r, v, terms, thr * scale)
            if vp is not None:
                return vp
        return v

    def _polish_try(self, F: _Factor, r: np.ndarray, v: np.ndarray, terms, thr: float):
        n = v.size
        diag = F.diag.copy()
        rhs = r.copy()
        stuck = []
        for j, (level, viscous), wgt in terms:
            lamj = F.h * wgt
            diag[j] += lamj * viscous
            if level > 0:
                if abs(v[j]) <= thr:
                    stuck.append((j, lamj * level))
                else:
                    rhs[j] -= lamj * level * np.sign(v[j])
        ab = np.zeros((3, n))
        ab[0, 1:] = F.off
        ab[1] = diag
        ab[2, :-1] = F.off
        for j, _ in stuck:
            ab[1, j] = 1.0
            rhs[j] = 0.0
            if j + 1 < n:
                ab[0, j + 1] = 0.0      # row j: no coupling to j+1
            if j >= 1:
                ab[2, j - 1] = 0.0      # row j: no coupling to j-1
        vp = solve_banded((1, 1), ab, rhs, check_finite=False)
        # optimality check on the original problem
        Hv = F.H_matvec(vp)
        for j, (_, viscous), wgt in terms:
            lamj = F.h * wgt
            Hv[j] += lamj * viscous * vp[j]
        for j, w in stuck:
            if abs(r[j] - Hv[j]) > w * (1 + 1e-12):
                return None
        stuck_idx = {k for k, _ in stuck}
        for j, (level, _), wgt in terms:
            if level > 0 and j not in stuck_idx and np.sign(vp[j]) != np.sign(v[j]):
                return None
        return vp


def _coulomb_form(law) -> tuple[float, float] | None:
    """(a, b) if the law's polyhedral pieces (``ScalarLaw.pieces``) are those of a Sgn + b I
    (a, b >= 0), else None: the graphs the stepper's active-set polish handles."""
    pcs = law.pieces()
    if pcs is None:
        return None
    inf = np.inf
    if len(pcs) == 1 and tuple(pcs[0][:1]) == (0,) and pcs[0][1] == 0.0 and pcs[0][3:] == (-inf, inf):
        return 0.0, float(pcs[0][2])
    if len(pcs) == 3:
        (k0, p0, _, lo0, hi0), (k1, a, b, l1, h1), (k2, ma, b2, l2, h2) = pcs
        if (k0, p0, k1, k2, l1, h1, l2, h2) == (1, 0.0, 0, 0, 0.0, inf, -inf, 0.0) and \
                lo0 == -a and hi0 == a and ma == -a and b2 == b and a >= 0:
            return float(a), float(b)
    return None
