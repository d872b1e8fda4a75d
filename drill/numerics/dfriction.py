"""The distributed-friction solvers of the implicit step (scheme (2.2)) with F_d != 0: the inclusion

    H v + h ∂Φ(v) ∋ r,   ∂Φ = (Δ_j F_d(ξ_j, ·))_j at the nodes and F_e/Γ at the bit,

of :mod:`drill.numerics.stepper` (H tridiagonal SPD), solved in O(N) per step:

* fixed point (``_solve_picard``) on the factorised F_d-free step when every F_d law is smooth with
  a known Lipschitz constant L and q = max hL/ρ/(1 − λγ) <= 0.05 (a contraction with factor q);
* semismooth Newton (``_solve_newton``) on the linearised smooth laws and on the resolvent residual
  v_j = J_{c_j h Δ_j F_j}(v_j − c_j((Hv)_j − r_j)) of set-valued laws, the bit exactly through
  the Schur complement of each Newton matrix, accelerated by local windows;
* ADMM (``_solve_admm_newton``, convergent for the convex step problem) with Newton restarts when
  Newton does not converge.

:class:`DistributedFrictionSolvers` is a mixin of :class:`drill.numerics.stepper.Stepper`.  Contract of the
host class: attributes ``grid``, ``theta``, ``newton_tol``, ``newton_maxiter``, ``admm_rounds``,
``newton_counts``, ``_groups_s`` / ``_groups_r`` (smooth / set-valued F_d laws with their node
indices), ``_bit_res`` (scalar bit resolvent x, lam[, v0]), ``_bit_value`` (value of a smooth bit
law or None) and ``_solve_bit_only(F, r, y_guess)``; the error classes ``solve_error`` (with
``t, solver, status, residual``) and ``nonfinite_error``, and ``locate_nonfinite(t, N, tau, v)``.
The step data ``F`` is the stepper's factorisation (``diag``, ``off``, ``mass``, ``lam_d``,
``lam_bit``, ``h``, ``H_matvec``); the solvers cache their own data on it.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import cholesky_banded
from scipy.linalg.lapack import dgtsv, dpbtrs

from drill.errors import SolverFailure
from drill.model.friction import law_gamma
from drill.numerics.grid import dot

__all__ = ["DistributedFrictionSolvers", "NewtonFailure"]


class NewtonFailure(SolverFailure):
    """Semismooth Newton did not converge (triggers the ADMM globalisation)."""


class DistributedFrictionSolvers:
    """The O(N) solvers of the step with distributed friction (module docstring); a mixin."""

    def _global_groups_s(self):
        """The smooth friction groups with slices for contiguous indices."""
        gg = getattr(self, "_gg_s", None)
        if gg is None:
            gg = self._gg_s = self._window_groups(self._groups_s, 0, self.grid.N)
        return gg


    # -- fast path: smooth distributed friction with a small Lipschitz constant -------------------
    def _picard_ok(self, F) -> bool:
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

    def _solve_picard(self, F, r: np.ndarray, v0: np.ndarray) -> tuple[np.ndarray, int]:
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
            if not math.isfinite(dot(v_new, v_new)):
                raise self.locate_nonfinite(math.nan, self.grid.N, np.zeros(0), v_new)
            # a-posteriori bound: |v* − v_new|_H <= q/(1−q) |v_new − v|_H
            change = float(np.max(np.abs(v_new - v)))
            if change <= tol:
                return v_new, it
            v = v_new
        raise self.solve_error(f"fixed-point iteration for the step with smooth distributed friction did not converge "
                             f"in {self.newton_maxiter} iterations (contraction factor {q:.3g}); reduce dt",
                             t=math.nan, solver="picard", status="MaxIterations",
                             residual=change)

    # -- fast path: distributed friction, (semismooth) Newton ------------------------------------
    def _newton_halfwidth(self, F) -> int:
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

    def _newton_window(self, F, r: np.ndarray, v: np.ndarray, lo: int, hi: int, tol: float,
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
                raise self.nonfinite_error(f"semismooth Newton: non-finite residual in the {comp} at node {lo + j}; "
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
                raise self.solve_error(f"semismooth Newton: singular tridiagonal Newton matrix (LAPACK info={info})",
                                     t=math.nan, solver="newton", status=f"info={info}", residual=resmax)
            if has_bit:
                a, gv = sol[:, 0], sol[:, 1]
                gN = gv[-1]
                if not gN > 0:
                    raise self.solve_error("semismooth Newton: the Schur complement of the bit is not positive "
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

    def _solve_newton(self, F, r: np.ndarray, v0: np.ndarray, final: bool = False) -> tuple[np.ndarray, int]:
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
        exc = (self.solve_error(msg, t=math.nan, solver="admm", status="MaxIterations")
               if final else NewtonFailure(msg))
        exc.residual = resmax
        raise exc

    def _solve_admm_newton(self, F, r: np.ndarray, v0: np.ndarray, inner: int = 25) -> tuple[np.ndarray, int]:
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
                except NewtonFailure as exc:
                    self._admm_last_residual = getattr(exc, "residual", None)
                    continue
        finally:
            self.newton_maxiter = maxit
        last = getattr(self, "_admm_last_residual", None)
        raise self.solve_error(f"the step with distributed friction did not converge: semismooth Newton failed and "
                             f"{rounds * inner} ADMM iterations with Newton restarts did not help"
                             f"{'' if last is None else f' (last Newton residual {last:.3g})'}; reduce dt",
                             t=math.nan, solver="admm", status="MaxIterations", residual=last)
