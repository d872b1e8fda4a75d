"""The lean time loop of the staggered stepper: the same scheme as :meth:`drill.numerics.stepper.Stepper.step`
(scheme (2.2) / the θ-scheme) for a constant step h and top impedance, with everything that does
not change from step to step precomputed and all arrays preallocated (mutating, not pure).

:meth:`Stepper.step` stays the general, validated, pure API; this loop is what
:func:`drill.simulate` and the closed loop run.  Its results agree with ``Stepper.step`` to
rounding (tests/drill/test_performance_paths.py asserts ≤ 1e-13 for every law family).

F_d = 0 (the bit is the only friction): the step is solved for the θ-average v̄ = θ v_k + (1−θ) v_{k−1}
instead of v_k.  With σ = G_c τ and the scaled stress s = θ h σ, the step of :mod:`drill.numerics.stepper`
(H v_k + (h/Γ) f_e e_N = r) is equivalent to

    H v̄ = M v_{k−1} − Kᵀ s_{k−1} − θ h (θ u_k + (1−θ)(σ_top,k−1 − κ z_{k−1})) e_0 − θ (h/Γ) f_e e_N,
    s_k = s_{k−1} + θ h² W_c K v̄,     v_k = (v̄ − (1−θ) v_{k−1})/θ,

(no W_c K v_{k−1} term in the right-hand side, fewer vector operations), with the same
H = M + (θh)² Kᵀ W_c K + θ h κ e_0 e_0ᵀ, factorised once as LDLᵀ (LAPACK ``dpttrf``; solves by
``dpttrs``).  With a = H⁻¹(the F_e-free right-hand side) and g = H⁻¹ e_N, the bit velocity is the
scalar resolvent v_N = J_{λF_e}(b), b = (a_N − (1−θ) v_{N,k−1})/θ, λ = h g_N/Γ (the stepper's
Schur complement; the law's ``scalar_resolver()``, validated once), and v̄ = a − θ (b − v_N)/g_N · g.

F_d ≠ 0: the right-hand side r of the stepper is built in preallocated buffers and the stepper's
own solvers (fixed point, monotone.solvers.banded.BandedInclusion, the counted ADMM fallback) are called, so the result is the
one of ``Stepper.step``.  The banded inclusion's start point is the linear extrapolation 2 v_{k−1} − v_{k−2}
(from the second step on; ``Stepper.step``, a pure map of one state, starts from v_{k−1}): stick/slip fronts
travel, so the last two steps predict the next pattern of the banded inclusion's active-set step
(measured on the Stribeck bench case at 2e4 cells: one elimination at 61 % of the steps instead
of 30 %).  Its solution does not depend on the start where the active-set step is accepted (exact
to rounding; else within the Newton tolerance); the fixed point keeps v_{k−1}.

Subnormal numbers are avoided by a background solution β·1 (see ``_BETA``).

Non-finite values: the stored energy (a reduction over the whole state, needed anyway) is
checked every step; only if it is not finite is the state scanned for the first non-finite
component (:class:`drill.numerics.stepper.NonFiniteError` with the time and the component).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dpttrf, dpttrs

from drill.numerics.grid import dot
from drill.errors import NonFiniteError, StepSolveError
from drill.numerics.state import StepState, at_time, locate_nonfinite

__all__ = ["LeanLoop"]

#: Subnormal guard.  Far ahead of a wave front the exact solution of the tridiagonal solve decays
#: geometrically into the subnormal range, where floating-point arithmetic is ~100x slower (and
#: where rounding stalls the decay at the smallest subnormal, so the tail is O(N) long): measured
#: 240 ns/node for LAPACK dpttrs on such a right-hand side vs 14 ns/node otherwise.  Every
#: right-hand side therefore gets the background H(β·1) (solution β·1, subtracted after the solve),
#: which keeps all intermediate values normal; the price is an absolute rounding of ulp(β) ≈ 1e-116
#: on the velocities (values below it are not resolved; irrelevant at any tolerance used here).
_BETA = 1e-100
_FLUSH = 1e-200


class LeanLoop:
    """The stepper's scheme for constant step ``h`` and impedance, as a mutating loop.

    ``loop = stepper.compile(h, impedance)`` (= ``LeanLoop(stepper, h, impedance)``: built from the
    stepper's factorisation and solvers); ``loop.reset(state)`` (a :class:`StepState`);
    then ``loop.step(t_new, u_new)`` advances in place and returns (y, z, traction);
    ``loop.stored`` (½‖x_k‖²), ``loop.supplied``, ``loop.dissipated``, ``loop.fe``,
    ``loop.iterations`` describe the last step (as the fields of :class:`StepState`), and
    ``loop.state()`` returns the current :class:`StepState` (τ, v copied)."""

    def __init__(self, stepper, h: float, impedance: float = 0.0):   # a drill.numerics.stepper.Stepper
        if not hasattr(stepper, "factor") or not hasattr(stepper, "grid"):
            raise ValueError(f"stepper must be a drill.numerics.stepper.Stepper, got {type(stepper).__name__}")
        if stepper.solver != "fast":
            raise ValueError(f"LeanLoop runs the stepper's fast path only, got solver={stepper.solver!r}")
        self.st = st = stepper
        self.F = F = st.factor(h, impedance)
        g = st.grid
        N = self.N = g.N
        th = self.theta = st.theta
        self.h, self.kappa = F.h, F.kappa
        self.bit_only = not st.has_distributed_friction
        self._res = st.bit_resolver
        self._gamma_inv = 1.0 / g.Gamma
        self.v = np.zeros(N + 1)
        self.tau = np.zeros(N)
        self._r = np.empty(N + 1)
        self._d = np.empty(N)
        if self.bit_only:
            # LDLᵀ of the tridiagonal H (same matrix as the stepper's banded Cholesky)
            d, e, info = dpttrf(F.diag.copy(), F.off.copy())
            if info != 0:
                raise ValueError(f"the step matrix H is not positive definite (LAPACK dpttrf info={info})")
            self._ld, self._le = d, e
            gv, info = dpttrs(d, e, _unit(N + 1))
            gv = np.ascontiguousarray(gv.reshape(-1))
            big = np.flatnonzero(np.abs(gv) >= _FLUSH)   # the tail far from the bit is dropped
            self._j0 = j0 = int(big[0]) if big.size else N
            self._g = gv[j0:].copy()
            # the velocity state is stored shifted, ṽ = v + β·1: H(β·1) = β(mass + θhκ e_0) (K1 = 0),
            # so M ṽ gives the background of the right-hand side except the scalar βθhκ at e_0
            self._r0bg = _BETA * th * F.h * F.kappa
            self._gN = float(self._g[-1])
            # state: X = [v̄ or v | s], s = θhσ (contiguous, so the energy is one weighted dot)
            self._X = np.zeros(2 * N + 1)
            self._vs = self._X[:N + 1]            # ṽ = v + β
            self._s = self._X[N + 1:]
            self._wX = 0.5 * np.concatenate([F.mass, g.dxi / (g.G_c * (th * F.h) ** 2)])
            self._tmpX = np.empty(2 * N + 1)
            self._c2 = th * F.h * F.h * F.w        # s_k − s_{k−1} = θh² W_c K v̄
            # persistent views (dpttrs solves in place: the solution is the buffer r)
            r = self._r
            self._r_head, self._r_tail, self._a_tail = r[:N], r[1:], r[self._j0:]
            self._gtmp = np.empty(N + 1 - self._j0)
            self._buf = tuple(np.zeros(2) for _ in range(6))   # one step of run: y, z, u, energies
        else:
            self._sig = np.empty(N)
            self._vbar = np.empty(N + 1)
            self._tmp_tau, self._tmp_v = np.empty(N), np.empty(N + 1)   # work vectors of the energies
            self._wtau = 0.5 * g.G_c * g.dxi
            self._wv = 0.5 * F.mass
            self._guess = np.empty(N + 1)
            # the extrapolated start for the banded inclusion only (its point does not depend on the
            # start; the fixed point's stopping test does, at its tolerance)
            self._extrapolate = st.friction is not None and not st.friction.picard_ok(F)
        self.t = 0.0
        self.traction = 0.0
        self.u = 0.0
        self.stored = self.supplied = self.dissipated = self.fe = 0.0
        self.fd = None
        self.iterations = 0
        #: Newton iterations of every step since :meth:`reset` (global + local passes; 0 without
        #: distributed friction): :meth:`iteration_stats`
        self.step_iterations: list[int] = []
        self._y = 0.0
        self._vprev = None                    # v_{k−2} (the solver's start, F_d != 0)

    # -- state ---------------------------------------------------------------------------------
    def reset(self, state: StepState) -> None:
        """Start from ``state`` (its x and traction are copied)."""
        g = self.st.grid
        N = self.N
        self.t, self.traction, self.u = float(state.t), float(state.traction), float(state.u)
        self._y = float(state.v[-1])
        tau = state.x[:N]
        if self.bit_only:
            self._vs[:] = state.v
            self._vs += _BETA
            self._s[:] = (self.theta * self.h) * g.G_c * tau
            np.multiply(self._X, self._wX, out=self._tmpX)
            self.stored = dot(self._tmpX, self._X)
        else:
            self.v[:] = state.v
            self.tau[:] = tau
            self.stored = dot(self._wtau * tau, tau) + dot(self._wv * self.v, self.v)
        self.supplied = self.dissipated = self.fe = 0.0
        self.iterations = 0
        self.step_iterations = []
        self._vprev = None

    def iteration_stats(self) -> dict:
        """Newton iterations per step since :meth:`reset`: ``newton_iterations_median``, ``_max``
        (per step) and ``newton_iterations`` (total), as a run's ``params`` records them."""
        its = np.asarray(self.step_iterations, dtype=float)
        if its.size == 0:
            return {"newton_iterations": 0, "newton_iterations_median": 0.0, "newton_iterations_max": 0}
        return {"newton_iterations": int(its.sum()), "newton_iterations_median": float(np.median(its)),
                "newton_iterations_max": int(its.max())}

    def strains(self) -> np.ndarray:
        """τ_k (a copy)."""
        if self.bit_only:
            return self._s / ((self.theta * self.h) * self.st.grid.G_c)
        return self.tau.copy()

    def velocities(self) -> np.ndarray:
        """v_k (a copy; v_N = y exactly)."""
        if self.bit_only:
            v = self._vs - _BETA
            v[-1] = self._y
            return v
        return self.v.copy()

    def state(self) -> StepState:
        """The current state as a :class:`StepState` (arrays copied)."""
        g = self.st.grid
        tau = self.strains()
        v = self.velocities()
        x = np.concatenate([tau, g.rho_n * v[:-1], [g.J * v[-1]]])
        return StepState(self.t, x, v, self.traction, self.u, self.supplied, self.dissipated, self.fe,
                         None if self.fd is None else self.fd.copy(), self.iterations)

    # -- the step ------------------------------------------------------------------------------
    def step(self, t_new: float, u_new: float) -> tuple[float, float, float]:
        """Advance to ``t_new`` (= t + h up to rounding) with top input ``u_new``."""
        if self.bit_only:
            return self._step_bit_only(t_new, u_new)
        return self._step_general(t_new, u_new)

    def _step_bit_only(self, t_new: float, u_new: float) -> tuple[float, float, float]:
        """One step of :meth:`run` (the formulas exist once, there)."""
        buf = self._buf
        self.run((self.t, t_new), lambda t: u_new, *buf, check_input=False)
        return buf[0].item(1), buf[1].item(1), buf[2].item(1)

    def run(self, times, u_fn, y, z, u, stored, supplied, dissipated, fields=None, check_input: bool = True) -> int:
        """Steps k = 1..len(times)−1 to ``times[k]`` with input ``u_fn(times[k])``, writing y, z,
        the traction u, the stored energy and the per-step supplied / dissipated energies into the
        given arrays at index k; ``fields = (mask, taus, vels)`` appends τ_k, v_k where mask[k].
        Returns the number of Newton iterations.  The bit-only scheme (module docstring) is
        written here once, with the attribute look-ups hoisted out of the loop; :meth:`step` runs
        it for one step.  ``check_input``: a non-finite ``u_fn(t)`` raises ValueError naming it."""
        isfinite = math.isfinite
        n = len(times)
        if not self.bit_only or fields is not None:
            its = 0
            for k in range(1, n):
                tk = times[k]
                uk = float(u_fn(tk))
                if not isfinite(uk):
                    raise ValueError(f"torque({tk:g}) = {uk} is not finite")
                y[k], z[k], u[k] = self.step(tk, uk)
                stored[k], supplied[k], dissipated[k] = self.stored, self.supplied, self.dissipated
                its += self.iterations
                if fields is not None and fields[0][k]:
                    fields[1].append(self.strains())
                    fields[2].append(self.velocities())
            return its
        th, h, kap, N = self.theta, self.h, self.kappa, self.N
        vs, sv, r, d = self._vs, self._s, self._r, self._d
        rh, rt, gt, at, gvec = self._r_head, self._r_tail, self._gtmp, self._a_tail, self._g
        mass, ld, le, X, wX, tmpX, c2 = self.F.mass, self._ld, self._le, self._X, self._wX, self._tmpX, self._c2
        lam, gN, res, r0bg, ginv = self.F.lam_bit, self._gN, self._res, self._r0bg, self._gamma_inv
        mul, add, sub = np.multiply, np.add, np.subtract
        beta = _BETA
        y_old, T_old = self._y, self.traction
        big = X.size >= 4096
        for k in range(1, n):
            t_new = times[k]
            u_new = float(u_fn(t_new))
            if check_input and not isfinite(u_new):
                raise ValueError(f"torque({t_new:g}) = {u_new} is not finite")
            z_old = vs.item(0) - beta
            mul(mass, vs, out=r)
            add(rh, sv, out=rh)
            sub(rt, sv, out=rt)
            r[0] += r0bg - th * h * (th * u_new + (1.0 - th) * (T_old - kap * z_old))
            a, info = dpttrs(ld, le, r, overwrite_b=1)
            if info != 0:
                raise at_time(StepSolveError(f"tridiagonal solve failed (LAPACK dpttrs info={info})", t=math.nan,
                                              solver="cholesky", status=f"info={info}"), float(t_new))
            aN = a.item(N) - beta
            b = (aN - (1.0 - th) * y_old) / th if th != 1.0 else aN
            try:
                vN = res(b, lam)
            except ValueError:
                if not isfinite(b):
                    raise locate_nonfinite(float(t_new), N, self.strains(), a - beta) from None
                raise
            sp = th * (b - vN) / gN
            mul(gvec, sp, out=gt)
            sub(at, gt, out=at)
            sub(rt, rh, out=d)
            mul(d, c2, out=d)
            add(sv, d, out=sv)
            if th == 1.0:
                vs[:] = a
            elif th == 0.5:
                sub(a, vs, out=vs)
                add(vs, a, out=vs)
            else:
                vs *= (1.0 - th)
                sub(a, vs, out=vs)
                vs *= 1.0 / th
            vs[N] = vN + beta
            zk = vs.item(0) - beta
            fe = (b - vN) / lam if lam > 0 else 0.0
            traction = kap * zk + u_new
            supplied[k] = -h * (th * traction + (1.0 - th) * T_old) * (a.item(0) - beta)
            dissipated[k] = h * vN * fe * ginv
            mul(X, wX, out=tmpX)
            e = float(np.einsum("i,i->", tmpX, X)) if big else float(np.dot(tmpX, X))
            if not isfinite(e) or not isfinite(traction):
                self._y = vN
                raise locate_nonfinite(float(t_new), N, self.strains(), vs - beta, traction)
            stored[k], y[k], z[k], u[k] = e, vN, zk, traction
            y_old, T_old = vN, traction
        if n > 1:
            self.stored, self.fe, self._y = e, fe, y_old
            self.supplied, self.dissipated = float(supplied[n - 1]), float(dissipated[n - 1])
            self.t, self.traction, self.u = times[n - 1], T_old, u_new
        return 0

    def _step_general(self, t_new: float, u_new: float) -> tuple[float, float, float]:
        st, F = self.st, self.F
        th, N = self.theta, self.N
        v_old, tau, r = self.v, self.tau, self._r
        T_old = self.traction
        F.rhs(th, tau, v_old, T_old, u_new, r, self._sig, self._d)
        guess = v_old
        if self._vprev is not None and self._extrapolate:   # the start 2 v_{k−1} − v_{k−2} (module docstring)
            guess = np.multiply(v_old, 2.0, out=self._guess)
            guess -= self._vprev
        try:
            v, its, f = st.solve_fast(F, r, guess)
        except (StepSolveError, NonFiniteError) as exc:
            raise at_time(exc, float(t_new)) from None
        self._vprev = v_old                   # (not written again: self.v becomes the solver's new vector)
        fe, fd = F.selection(r, v, True, f)
        vbar = v if th == 1.0 else self._vbar            # θ = 1: v̄ = v, no copy
        F.advance(th, v, v_old, tau, vbar, self._d)
        stored = (dot(np.multiply(self._wtau, tau, out=self._tmp_tau), tau)
                  + dot(np.multiply(self._wv, v, out=self._tmp_v), v))
        traction = self.kappa * v[0] + u_new
        if not math.isfinite(stored) or not math.isfinite(traction):
            raise locate_nonfinite(float(t_new), N, tau, v, traction)
        self.supplied, diss = F.power(th, v, vbar, fe, fd, traction, T_old)
        self.v = v if v is not v_old else v.copy()        # the solver's fresh vector: no copy
        self.stored, self.dissipated, self.fe, self.fd, self.iterations = stored, diss, float(fe), fd, its
        self.step_iterations.append(its)
        self.t, self.traction, self.u = t_new, float(traction), u_new
        return float(v[N]), float(v[0]), float(traction)


def _unit(n: int) -> np.ndarray:
    e = np.zeros(n)
    e[-1] = 1.0
    return e
