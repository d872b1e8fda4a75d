"""The distributed-friction solvers of the implicit step (scheme (2.2)) with F_d != 0: the inclusion

    H v + h ∂Φ(v) ∋ r,   ∂Φ = (Δ_j F_d(ξ_j, ·))_j at the nodes and F_e/Γ at the bit,

of :mod:`drill.numerics.stepper` (H tridiagonal SPD), solved in O(N) per step:

* fixed point (``solve_picard``) on the factorised F_d-free step when every F_d law is smooth with
  a known Lipschitz constant L and q = max hL/ρ/(1 − λγ) <= 0.05 (a contraction with factor q);
* otherwise ``monotone``'s banded solver (``solve_banded``, :class:`monotone.solvers.banded.BandedInclusion`:
  semismooth Newton on the forward-backward envelope with a certified line search, globally
  convergent, exact to rounding for piecewise-linear laws), capped at ``newton_maxiter``
  iterations;
* only if that cap is hit: ADMM (``solve_admm_newton``, convergent for the convex step problem)
  with restarts of the banded solver, counted in ``newton_counts["fallback_steps"]``.

:class:`DistributedFrictionSolver` owns what these solvers need and keep: it is built by
:class:`drill.numerics.stepper.Stepper` from the grid, the groups of equal F_d laws (smooth / set-valued,
with their node indices), the tolerances and the stepper's F_d-free solve ``bit_only(F, r, y_guess)``;
it keeps the work counters ``newton_counts`` (``global`` (O(N) iterations), ``window`` (iterations of
the local passes), ``rounds`` (local rounds), ``fallback_steps``).  The step data ``F`` is the
stepper's :class:`drill.numerics.stepper.StepFactor` (``diag``, ``off``, ``mass``, ``lam_d``,
``lam_bit``, ``h``); the per-factor data of these solvers (the fixed point's factor, the banded
inclusion, ADMM's factorisation) are kept by the factor itself through :meth:`StepFactor.data`.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import cholesky_banded
from scipy.linalg.lapack import dpbtrs

from drill.errors import NonFiniteError, SolverFailure, StepSolveError
from drill.model.friction import law_gamma
from drill.numerics.grid import dot
from drill.numerics.state import locate_nonfinite
from monotone.solvers.banded import LOCAL_WINDOW_CAP, BandedInclusion, green_halfwidth
from monotone.errors import ConvergenceError
from monotone.errors import NonFiniteError as MonotoneNonFinite
from monotone.laws import Zero
from monotone.laws.scalar import warn_missing_hook

__all__ = ["DistributedFrictionSolver", "NewtonFailure"]


class NewtonFailure(SolverFailure):
    """The banded semismooth Newton hit its iteration cap (triggers the counted ADMM fallback)."""


class DistributedFrictionSolver:
    """The O(N) solvers of the step with distributed friction (module docstring)."""

    #: the banded inclusion's active-set step first (monotone.solvers.banded.activeset: one elimination
    #: with the bit solved by its scalar resolvent, the stick/slip pattern of the last step as the
    #: guess); False: its semismooth Newton method alone
    active_set = True

    def __init__(self, grid, groups_s, groups_r, bit_only, *, newton_tol: float, newton_maxiter: int,
                 admm_rounds: int):
        self.grid = grid
        self.groups_s, self.groups_r = list(groups_s), list(groups_r)
        self.bit_only = bit_only                       # the F_d-free step: (F, r, y_guess) -> v
        self.newton_tol, self.newton_maxiter, self.admm_rounds = newton_tol, newton_maxiter, admm_rounds
        #: cumulative work of the banded solver (module docstring)
        self.newton_counts = {"global": 0, "window": 0, "rounds": 0, "fallback_steps": 0}
        #: the last residual of a failed banded solve (reported when the fallback fails too)
        self.last_newton_residual = None
        # the smooth groups with slices for contiguous indices
        self._groups_s_sl = []
        for law, idx in self.groups_s:
            if idx[-1] - idx[0] + 1 == idx.size:
                idx = slice(int(idx[0]), int(idx[-1]) + 1)
            self._groups_s_sl.append((law, idx))

    def solve(self, F, r: np.ndarray, v_old: np.ndarray) -> tuple[np.ndarray, int, np.ndarray | None]:
        """H v + h ∂Φ(v) ∋ r: the fixed point where it applies, else the banded solver, and only at
        its cap the counted ADMM fallback.  Returns (v, iterations, f or None)."""
        if self.picard_ok(F):
            return (*self.solve_picard(F, r, v_old), None)
        try:
            return self.solve_banded(F, r, v_old)
        except NewtonFailure as exc:
            self.last_newton_residual = getattr(exc, "residual", None)
            return self.solve_admm_newton(F, r, v_old)

    # -- fast path: smooth distributed friction with a small Lipschitz constant -------------------
    def picard_ok(self, F) -> bool:
        """Fixed-point iteration v ← S(r − hΔ F_d(v)) (S: the F_d-free step, factorised) is a
        contraction in the H-norm with factor q = max_j hΔ_j L_j/(ρ_jΔ_j) (L_j the Lipschitz
        constant of F_d at node j; the step operator S is nonexpansive from the M⁻¹- to the H-norm
        for a monotone bit law).  For a non-monotone bit law (F_e + γI monotone) S is Lipschitz
        with constant 1/(1 − λγ), λ = h g_N/Γ: with a = H⁻¹r split H-orthogonally as
        a = a_⊥ + (a_N/g_N) g, S(r) = a_⊥ + (J_{λF_e}(a_N)/g_N) g and J_{λF_e} is
        1/(1 − λγ)-Lipschitz; so the factor is q/(1 − λγ).  Used when every F_d law is smooth
        with known L and that factor is <= 0.05 (e.g. the §5 loop: 0.3·arctan, the §5 bit law)."""
        return F.data("picard_q", lambda: self._picard_factor(F)) <= 0.05

    def _picard_factor(self, F) -> float:
        """The contraction factor q/(1 − λγ) of :meth:`picard_ok` (inf where it does not apply)."""
        gam = law_gamma(self.grid.bit_friction)
        if not self.groups_r and 1.0 - F.lam_bit * gam > 0:
            for law, _ in self.groups_s:              # the recipe's hook that makes this path possible
                if law.lipschitz is None:
                    warn_missing_hook(law, "lipschitz", "smooth distributed friction (drill's step)",
                                      "the step uses the banded semismooth Newton with root-finding resolvents "
                                      "(about 10x slower than the fixed-point path); give the law `lipschitz` = "
                                      "sup F' (a property) to allow the fixed point")
        if self.groups_r or not 1.0 - F.lam_bit * gam > 0 or any(law.lipschitz is None for law, _ in self.groups_s):
            return math.inf
        q = 0.0
        for law, idx in self.groups_s:
            q = max(q, float(np.max(F.lam_d[idx] * law.lipschitz / F.mass[idx])))
        return q / (1.0 - F.lam_bit * gam)

    def solve_picard(self, F, r: np.ndarray, v0: np.ndarray) -> tuple[np.ndarray, int]:
        """The fixed-point iteration of :meth:`picard_ok` from v0; (v, iterations)."""
        lam = F.lam_d
        q = F.data("picard_q", lambda: self._picard_factor(F))
        v = v0
        scale = 1.0 + np.max(np.abs(r) / F.diag)
        tol = self.newton_tol * scale * (1.0 - q) / max(q, 1e-300)
        groups = self._groups_s_sl
        rhs = np.empty_like(r)
        for it in range(1, self.newton_maxiter + 1):
            rhs[:] = r
            for law, sel in groups:
                rhs[sel] -= lam[sel] * law.value(v[sel])
            v_new = self.bit_only(F, rhs, float(v[-1]))
            if not math.isfinite(dot(v_new, v_new)):
                raise locate_nonfinite(math.nan, self.grid.N, np.zeros(0), v_new)
            # a-posteriori bound: |v* − v_new|_H <= q/(1−q) |v_new − v|_H
            change = float(np.max(np.abs(v_new - v)))
            if change <= tol:
                return v_new, it
            v = v_new
        raise StepSolveError(f"fixed-point iteration for the step with smooth distributed friction did not converge "
                             f"in {self.newton_maxiter} iterations (contraction factor {q:.3g}); reduce dt",
                             t=math.nan, solver="picard", status="MaxIterations",
                             residual=change)

    # -- distributed friction: monotone's banded semismooth Newton ---------------------------------
    def banded(self, F):
        """The :class:`monotone.solvers.banded.BandedInclusion` of the step H v + h W F(v) ∋ r (W = (Δ_j, 1/Γ),
        F = (F_d(ξ_j, ·), F_e); Zero where F_d is None), built once per factorisation."""
        return F.data("banded", lambda: self._build_banded(F))

    def _build_banded(self, F):
        g = self.grid
        zero = Zero()
        # one object per group of equal laws (the stepper's grouping by class and parameters): a
        # callable ξ -> Law(…) returning fresh but equal objects is one group, not one per node
        laws = [zero] * g.N + [g.bit_friction]
        for law, idx in self.groups_s + self.groups_r:
            for j in idx:
                laws[j] = law
        W = np.concatenate([g.dual, [1.0 / g.Gamma]])
        try:
            inc = BandedInclusion([F.diag, F.off], laws, W, F.h, tol=self.newton_tol,
                                   max_iter=self.newton_maxiter, rows=True,
                                   window=self.newton_halfwidth(F), active_set=self.active_set)
        except ValueError as exc:
            raise ValueError(f"dt={F.h:.6g}: the step with distributed friction is not uniquely solvable "
                             f"({exc}); reduce dt") from None
        return inc

    def newton_halfwidth(self, F) -> int:
        """Half-width of the local passes of the banded solver: the decay length of the Green's
        function of H to 1e-18 (:func:`monotone.solvers.banded.green_halfwidth`), at most
        ``monotone.solvers.banded.LOCAL_WINDOW_CAP`` (the passes are accepted only as records, so a
        shorter window costs a further round, never correctness)."""
        return min(green_halfwidth(F.diag, F.off), LOCAL_WINDOW_CAP)

    def solve_banded(self, F, r: np.ndarray, v0: np.ndarray, max_iter: int | None = None
                      ) -> tuple[np.ndarray, int, np.ndarray]:
        """H v + h ∂Φ(v) ∋ r by :class:`monotone.solvers.banded.BandedInclusion` (semismooth Newton on the
        forward-backward envelope with a certified line search: globally convergent, exact to
        rounding for piecewise-linear laws), warm-started from v0; at most ``max_iter`` (default
        ``newton_maxiter``) iterations, else :class:`NewtonFailure`.  Returns (v, iterations, f): f
        the friction the inclusion selected, f ∈ F(v) exactly (h W f = r − H v up to its certificate);
        the iterations are the global ones plus those of the local passes."""
        inc = self.banded(F)
        try:
            res = inc.solve(r, y0=v0, max_iter=max_iter)
        except ConvergenceError as exc:
            err = NewtonFailure(f"banded semismooth Newton for the step with distributed friction: {exc}")
            err.residual = getattr(exc, "residual", None)
            raise err from None
        except MonotoneNonFinite as exc:
            N = self.grid.N
            comp = "bit velocity y" if exc.component == N else "velocity v"
            raise NonFiniteError(f"{exc}; check the friction laws or reduce dt", t=math.nan, component=comp,
                                       index=int(exc.component)) from None
        v = res.value
        if not math.isfinite(dot(v, v)):
            raise locate_nonfinite(math.nan, self.grid.N, np.zeros(0), v)
        cnt = self.newton_counts
        cnt["global"] += res.iterations
        cnt["window"] += res.info["window_iterations"]
        cnt["rounds"] += res.info["window_rounds"]
        # the step's iterations: the global O(N) ones and those of its local passes (each exact chain
        # solve counted as one), so that a run's record shows the work, not a count of steps
        return v, res.iterations + res.info["window_iterations"], res.info["selection"]

    def solve_admm_newton(self, F, r: np.ndarray, v0: np.ndarray, inner: int = 25) -> tuple[np.ndarray, int]:
        """The counted fallback (``newton_counts["fallback_steps"]``) when the banded iteration
        hits its cap: ADMM for min ½vᵀHv − rᵀv + h Σ Φ_j(v_j) with the splitting v = w and the
        diagonal penalty P = sqrt(diag(M) diag(H)):
            v ← (H + P)⁻¹(r + P(w − μ)),  w_j ← J_{λ_j/P_j F_j}(v_j + μ_j),  μ ← μ + v − w,
        convergent for convex Φ (monotone laws; non-monotone ones through the γ-shift, with H̃ and F + γI); every ``inner`` ADMM iterations the banded
        solver is restarted from w (at most 8 iterations); the first success is returned."""
        g = self.grid
        N = g.N
        p = np.sqrt(F.mass * F.diag)
        lam_w = np.concatenate([F.lam_d, [F.h / g.Gamma]])
        laws = self.groups_s + self.groups_r + [(g.bit_friction, np.array([N]))]
        # non-monotone laws: the γ-shifted problem (stepper docstring, "the step condition"), convex:
        # H̃ = H − h diag(wγ) and the laws F + γI, whose resolvent is J_{a(F+γ)}(x) = J_{a/(1+aγ) F}(x/(1+aγ))
        gam = np.zeros(N + 1)
        for law, idx in laws:
            gam[idx] = law_gamma(law)
        def factor():
            ab = np.zeros((2, N + 1))
            ab[0, 1:] = F.off
            ab[1] = F.diag - lam_w * gam + p
            return cholesky_banded(ab, lower=False)
        chol = F.data("admm_chol", factor)
        lam = lam_w / p
        shift = 1.0 + lam * gam
        w = v0.copy()
        mu = np.zeros(N + 1)
        total = 0
        for _ in range(self.admm_rounds):
            for _ in range(inner):
                v, info = dpbtrs(chol, r + p * (w - mu))
                w = v + mu
                for law, idx in laws:
                    w[idx] = law.resolvent_batch(w[idx] / shift[idx], lam[idx] / shift[idx])
                mu = mu + v - w
            total += inner
            try:
                v, its, f = self.solve_banded(F, r, w, max_iter=8)
            except NewtonFailure as exc:
                self.last_newton_residual = getattr(exc, "residual", None)
                continue
            self.newton_counts["fallback_steps"] += 1
            return v, total + its, f
        last = self.last_newton_residual
        raise StepSolveError(f"the step with distributed friction did not converge: semismooth Newton failed and "
                               f"{self.admm_rounds * inner} ADMM iterations with Newton restarts did not help"
                               f"{'' if last is None else f' (last Newton residual {last:.3g})'}; reduce dt",
                               t=math.nan, solver="admm", status="MaxIterations", residual=last)
