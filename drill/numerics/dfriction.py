"""The distributed-friction solvers of the implicit step (scheme (2.2)) with F_d != 0: the inclusion

    H v + h ∂Φ(v) ∋ r,   ∂Φ = (Δ_j F_d(ξ_j, ·))_j at the nodes and F_e/Γ at the bit,

of :mod:`drill.numerics.stepper` (H tridiagonal SPD), solved in O(N) per step:

* fixed point (``solve_picard``) on the factorised F_d-free step when every F_d law is smooth with
  a known Lipschitz constant L and q = max hL/ρ/(1 − λγ) <= 0.05 (a contraction with factor q);
* otherwise, when every F_d law is smooth: a damped Newton method (``solve_newton``) on the
  tridiagonal system H + hΔ·diag(F_d'(v)) with the bit kept exact, from the laws' ``value`` and
  ``derivative`` alone (no Lipschitz bound), globally convergent under the step condition (its
  docstring); a failure hands over to the banded solver, counted in ``newton_handover_steps``;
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
the local passes), ``rounds`` (local rounds), ``fallback_steps``; the steps each path took,
``picard_steps``, ``newton_steps``, ``newton_handover_steps``, ``banded_steps``; and the damped
Newton's ``newton_solves``, ``newton_factorisations``, ``newton_trials`` (line-search points)).  The step data ``F`` is the
stepper's :class:`drill.numerics.stepper.StepFactor` (``diag``, ``off``, ``mass``, ``lam_d``,
``lam_bit``, ``h``); the per-factor data of these solvers (the fixed point's factor, the banded
inclusion, ADMM's factorisation) are kept by the factor itself through :meth:`StepFactor.data`.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import cholesky_banded
from scipy.linalg.lapack import dpbtrs, dpttrf, dpttrs

from drill.errors import NonFiniteError, SolverFailure, StepSolveError
from drill.model.friction import law_gamma
from drill.numerics.grid import dot
from drill.numerics.state import locate_nonfinite
from monotone.solvers.banded import LOCAL_WINDOW_CAP, BandedInclusion, green_halfwidth
from monotone.errors import ConvergenceError
from monotone.errors import NonFiniteError as MonotoneNonFinite
from monotone.laws import Zero

__all__ = ["DistributedFrictionSolver", "NewtonFailure"]


NEWTON_RENEW = 0.1
"""The damped Newton method of :meth:`DistributedFrictionSolver.solve_newton` renews its slopes (a
new factorisation with F_d' at the current iterate) when the relative residual falls by less than
this factor over one iteration."""


class _NewtonData:
    """The per-factor data of the damped Newton method: the LDLᵀ of H + diag(hΔD, 0) (D the slopes of
    its last renewal), g = its inverse applied to e_N, and work vectors."""

    def __init__(self, F, grid):
        N = grid.N
        self.N = N
        self.dn = F.diag[:N].copy()
        self.dinv = 1.0 / self.dn
        self.hb = F.h / grid.Gamma
        self.dN, self.oN = float(F.diag[N]), float(F.off[N - 1])
        self.mu_b = self.hb / self.dN
        self.D = np.zeros(N)
        self.tmp = np.empty(N)
        self.rhs = np.empty(N + 1)
        self._dk = F.diag.copy()
        self._off = F.off
        self._e = np.zeros(N + 1)
        self._e[N] = 1.0
        self.ld = self.le = self.gv = None
        self.gN = math.nan
        self.stale = False

    def factor(self, lam: np.ndarray) -> bool:
        """Factorise H + diag(lam·D, 0); False if it is not positive definite (or not finite)."""
        N = self.N
        dk = self._dk
        np.multiply(lam, self.D, out=dk[:N])
        dk[:N] += self.dn
        if not math.isfinite(float(dk.sum())):
            return False
        ld, le, info = dpttrf(dk, self._off)
        if info != 0:
            return False
        gv, info = dpttrs(ld, le, self._e)
        if info != 0 or not gv.item(N) > 0:
            return False
        self.ld, self.le, self.gv, self.gN = ld, le, gv, float(gv.item(N))
        return True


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
        self.newton_counts = {"global": 0, "window": 0, "rounds": 0, "fallback_steps": 0,
                              "picard_steps": 0, "newton_steps": 0, "newton_handover_steps": 0, "banded_steps": 0,
                              "newton_solves": 0, "newton_factorisations": 0,
                              "newton_trials": 0}
        #: why the last damped Newton solve handed over to the banded solver (None if none did)
        self.last_newton_failure = None
        self._bit_res = grid.bit_friction.scalar_resolver()
        #: the last residual of a failed banded solve (reported when the fallback fails too)
        self.last_newton_residual = None
        # the smooth groups with slices for contiguous indices
        self._groups_s_sl = []
        for law, idx in self.groups_s:
            if idx[-1] - idx[0] + 1 == idx.size:
                idx = slice(int(idx[0]), int(idx[-1]) + 1)
            self._groups_s_sl.append((law, idx))

    def solve(self, F, r: np.ndarray, v_old: np.ndarray) -> tuple[np.ndarray, int, np.ndarray | None]:
        """H v + h ∂Φ(v) ∋ r: the fixed point where it applies, else (every F_d law smooth) the damped
        Newton method, else the banded solver, and only at its cap the counted ADMM fallback.
        Returns (v, iterations, f or None); a step that handed over counts the damped Newton's
        solves in its iterations too."""
        cnt = self.newton_counts
        if self.picard_ok(F):
            cnt["picard_steps"] += 1
            return (*self.solve_picard(F, r, v_old), None)
        spent = 0                              # solves of a damped Newton attempt that handed over
        if self.newton_ok():
            before = cnt["newton_solves"]
            try:
                v, its = self.solve_newton(F, r, v_old)
            except NewtonFailure as exc:       # counted hand-over to the banded solver (globally convergent)
                cnt["newton_handover_steps"] += 1
                self.last_newton_failure = str(exc)
                spent = cnt["newton_solves"] - before
            else:
                cnt["newton_steps"] += 1
                return v, its, None
        cnt["banded_steps"] += 1
        try:
            v, its, f = self.solve_banded(F, r, v_old)
            return v, its + spent, f
        except NewtonFailure as exc:
            self.last_newton_residual = getattr(exc, "residual", None)
        try:
            v, its, f = self.solve_admm_newton(F, r, v_old)
            return v, its + spent, f
        except ConvergenceError as exc:             # a law's resolvent failed inside ADMM: the step's failure
            raise StepSolveError(f"the step with distributed friction did not converge: the banded solver "
                                 f"failed and ADMM stopped ({exc})", t=math.nan, solver="admm",
                                 status="ConvergenceError", residual=self.last_newton_residual) from None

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

    # -- smooth distributed friction, no Lipschitz bound needed: damped Newton ---------------------
    def newton_ok(self) -> bool:
        """Every F_d law is smooth (``value`` and ``derivative``): the damped Newton method applies."""
        return bool(self.groups_s) and not self.groups_r

    def _fd_value(self, w: np.ndarray, out: np.ndarray) -> np.ndarray:
        """F_d(ξ_j, w_j) at the nodes into ``out`` (0 where F_d is None)."""
        for law, sel in self._groups_s_sl:
            out[sel] = law.value(w[sel])
        return out

    def _fd_derivative(self, w: np.ndarray, out: np.ndarray) -> np.ndarray:
        """F_d'(ξ_j, w_j) at the nodes into ``out`` (0 where F_d is None)."""
        for law, sel in self._groups_s_sl:
            out[sel] = law.derivative(w[sel])
        return out

    def solve_newton(self, F, r: np.ndarray, v0: np.ndarray) -> tuple[np.ndarray, int]:
        """H v + h ∂Φ(v) ∋ r for smooth F_d by a damped Newton method that needs no Lipschitz bound,
        only the laws' ``value`` and ``derivative``: (v, linear solves), else :class:`NewtonFailure`
        (the caller hands over to the banded solver).

        The bit is kept exact (any law, set-valued or not): for the node velocities w the bit velocity
        is β(w) = J_{μF_e}((r_N − H_{N,N−1} w_{N−1})/H_NN), μ = h/(Γ H_NN), and the step is the root
        of the reduced residual G(w) = (H v(w) − r)_{<N} + hΔ F_d(w), v(w) = (w, β(w)): the gradient
        of the reduced potential Ψ(w) = min_{v_N} [½vᵀHv − rᵀv + h Σ_i w_i φ_i(v_i)], convex and C¹
        under the step condition (H̃ ≻ 0, stepper docstring; φ_i + ½γ_i v² convex).

        Direction (Josephy–Newton): F_d linearised with a slope vector D, the bit kept:
        (H + diag(hΔD, 0)) v + (h/Γ) F_e(v_N) ∋ r − hΔ(F_d(w_k) − D w_k), solved as the F_d-free step
        (the LDLᵀ of a tridiagonal matrix, kept with g = its inverse applied to e_N; one solve and the
        scalar bit resolvent).  D = F_d'(w) at some iterate w, so D >= −γ_j (γ_j = 0 for monotone
        laws) and the matrix is >= H̃, SPD (condition (N)); hence d = w_{k+1} − w_k = −J̄⁻¹G(w_k) with
        J̄ = H_ww + hΔD − s̄ H_{N−1,N}²/H_NN e eᵀ SPD (s̄ the mean slope of the bit resolvent along d,
        in [0, 1/(1 − μγ_e)]): a descent direction of Ψ, ψ'(0) = G(w_k)·d < 0 (ψ(t) = Ψ(w_k + t d)).
        D = F_d'(w_k) is Newton's method; the factorisation is kept from step to step and renewed
        (D = F_d' at the current iterate) when the relative residual falls by less than a factor
        :data:`NEWTON_RENEW` over an iteration (the fixed point of :meth:`solve_picard` is this
        iteration with D = 0 and no line search).

        Globalisation with only ψ' (no potential needed): ψ is convex, so ψ(t) − ψ(0) <= t ψ'(t) and
        <= (t/2)(ψ'(t/2) + ψ'(t)) (upper Riemann sum of the nondecreasing ψ'); t = 1, 1/2, 1/4, … is
        accepted as soon as either bound is <= c₁ t ψ'(0) (c₁ = 0.1), which certifies the Armijo
        decrease.  The accepted t is bounded below by (1 − c₁)|ψ'(0)|/(2 L ‖d‖²) (L the Lipschitz
        constant of G on the level set), the directions are gradient-related (J̄ uniformly SPD on the
        bounded level set), so G(w_k) → 0 (Zoutendijk; Nocedal & Wright, Numerical Optimization,
        2006, Thm 3.2 and §11.2).  Near the root ψ' is affine, the upper sum is ≈ ψ'(0)/4 and the
        unit step is taken.  The first step from v0 (the previous step's velocities, the warm start)
        is taken undamped: it only chooses the starting point.

        Stopped when the relative residual max_j |G_j|/H_jj <= ``newton_tol`` · max(max_j |r_j|/H_jj,
        max_j |v_j|) (velocity over velocity: no unit enters).  Failure (a non-finite value, slope or
        iterate, a matrix that is not positive definite -- a law with F' < −γ --, the line search
        below t = 2⁻³⁰, or ``newton_maxiter`` solves) raises :class:`NewtonFailure` naming it."""
        g = self.grid
        N = g.N
        nw = F.data("newton", lambda: _NewtonData(F, g))
        lam, dn, off, dinv = F.lam_d, nw.dn, F.off, nw.dinv
        bit, hb, mu_b, dN, oN = self._bit_res, nw.hb, nw.mu_b, nw.dN, nw.oN
        rN = float(r[N])
        rw = r[:N]
        tmp = nw.tmp
        np.abs(rw, out=tmp)
        tmp *= dinv
        scale_r = max(float(tmp.max()), abs(rN) / dN)
        tol, maxit = self.newton_tol, self.newton_maxiter
        cnt = self.newton_counts
        isfinite = math.isfinite

        def fail(why: str, res: float | None = None):
            err = NewtonFailure(f"damped Newton for the step with smooth distributed friction: {why}")
            err.residual = res
            return err

        def renew(w):
            self._fd_derivative(w, nw.D)
            if not nw.factor(lam):
                raise fail("the Newton matrix H + hΔ·diag(F_d') is not positive definite or not finite (a law "
                           "with F_d' < −gamma or a non-finite F_d', or the step condition violated)")
            cnt["newton_factorisations"] += 1

        def jn_step(w, f, yg):
            """The Josephy–Newton point from the nodes w (f = F_d(w))."""
            rhs = nw.rhs
            np.multiply(nw.D, w, out=tmp)
            np.subtract(tmp, f, out=tmp)
            np.multiply(tmp, lam, out=tmp)
            rhs[:N] = rw
            rhs[:N] += tmp
            rhs[N] = rN
            a, info = dpttrs(nw.ld, nw.le, rhs)
            aN = a.item(N)
            if info != 0:
                raise fail(f"the tridiagonal solve failed (LAPACK dpttrs info={info})")
            if not isfinite(aN):
                raise fail(f"the Newton point is not finite (a_N = {aN}: F_d not finite at the iterate)")
            try:
                vN = bit(aN, hb * nw.gN, yg)
            except (ValueError, ArithmeticError) as exc:
                raise fail(f"the bit resolvent failed ({exc})") from None
            a -= ((aN - vN) / nw.gN) * nw.gv
            a[N] = vN
            cnt["newton_solves"] += 1
            return a

        def residual(v):
            """(F_d(w), G(w), relative residual) at v = (w, β(w)) (the bit row holds exactly)."""
            w = v[:N]
            fv = self._fd_value(w, np.empty(N))
            G = dn * w
            G -= rw
            G += lam * fv
            G += off * v[1:]
            G[1:] += off[:N - 1] * v[:N - 1]
            np.abs(G, out=tmp)
            np.multiply(tmp, dinv, out=tmp)
            sc = max(scale_r, float(np.abs(v).max()))
            rr = float(tmp.max()) / sc if sc > 0 else float(tmp.max())
            if not isfinite(rr):
                raise fail(f"the residual is not finite ({rr})")
            return fv, G, rr

        if nw.ld is None:
            renew(v0[:N])
        w0 = v0[:N]
        f0 = self._fd_value(w0, np.empty(N))
        v = jn_step(w0, f0, v0.item(N))
        its = 1
        fv, G, rr = residual(v)
        c1 = 0.1
        while rr > tol:
            if its >= maxit:
                raise fail(f"relative residual {rr:.3g} above newton_tol={tol:.3g} after {its} solves", rr)
            w = v[:N]
            if its == 1 or rr > NEWTON_RENEW * rr_old:
                if its > 1 or nw.stale:
                    renew(w)
            rr_old = rr
            vn = jn_step(w, fv, v.item(N))
            its += 1
            d = vn[:N] - w
            s0 = dot(G, d)
            if not s0 < 0.0:
                raise fail(f"no descent direction (ψ'(0) = {s0:.3g}) at relative residual {rr:.3g}", rr)
            trial = residual(vn)
            if trial[2] <= tol:
                v, (fv, G, rr) = vn, trial
                break
            t, s_t, vt = 1.0, dot(trial[1], d), vn
            while s_t > c1 * s0:                       # else ψ(t) − ψ(0) <= t ψ'(t) <= c₁ t ψ'(0)
                vm = np.empty(N + 1)
                vm[:N] = w + (0.5 * t) * d
                try:
                    vm[N] = bit((rN - oN * vm.item(N - 1)) / dN, mu_b, v.item(N))
                except (ValueError, ArithmeticError) as exc:
                    raise fail(f"the bit resolvent failed ({exc})") from None
                cnt["newton_trials"] += 1
                mid = residual(vm)
                s_m = dot(mid[1], d)
                if 0.5 * (s_m + s_t) <= c1 * s0:        # the upper Riemann sum on [0, t/2, t]
                    break
                t *= 0.5
                if t < 2.0 ** -30:
                    raise fail(f"line search: no sufficient decrease down to t = {t:.3g} (relative residual "
                               f"{rr:.3g})", rr)
                trial, s_t, vt = mid, s_m, vm
            v, (fv, G, rr) = vt, trial
        nw.stale = its > 2                           # a slow step: renew the slopes first next time
        return v, its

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
            # each node's own γ (a merged family's, ScalarLaw.defects), not the family's largest
            gam[idx] = law.defects() if hasattr(law, "defects") and not law.monotone else law_gamma(law)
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
