"""The lean time loop of the staggered stepper: the same scheme as :meth:`drill.stepper.Stepper.step`
(scheme (2.2) / the θ-scheme) for a constant step h and top impedance, with everything that does
not change from step to step precomputed and all arrays preallocated (mutating, not pure).

:meth:`Stepper.step` stays the general, validated, pure API; this loop is what
:func:`drill.simulate` and the closed loop run.  Its results agree with ``Stepper.step`` to
rounding (tests/drill/test_performance_paths.py asserts ≤ 1e-13 for every law family).

F_d = 0 (the bit is the only friction): the step is solved for the θ-average v̄ = θ v_k + (1−θ) v_{k−1}
instead of v_k.  With σ = G_c τ and the scaled stress s = θ h σ, the step of :mod:`drill.stepper`
(H v_k + (h/Γ) f_e e_N = r) is equivalent to

    H v̄ = M v_{k−1} − Kᵀ s_{k−1} − θ h (θ u_k + (1−θ)(σ_top,k−1 − κ z_{k−1})) e_0 − θ (h/Γ) f_e e_N,
    s_k = s_{k−1} + θ h² W_c K v̄,     v_k = (v̄ − (1−θ) v_{k−1})/θ,

(no W_c K v_{k−1} term in the right-hand side, fewer vector operations), with the same
H = M + (θh)² Kᵀ W_c K + θ h κ e_0 e_0ᵀ, factorised once as LDLᵀ (LAPACK ``dpttrf``; solves by
``dpttrs``).  With a = H⁻¹(the F_e-free right-hand side) and g = H⁻¹ e_N, the bit velocity is the
scalar resolvent v_N = J_{λF_e}(b), b = (a_N − (1−θ) v_{N,k−1})/θ, λ = h g_N/Γ (the stepper's
Schur complement; the law's ``scalar_resolver()``, validated once), and v̄ = a − θ (b − v_N)/g_N · g.

F_d ≠ 0: the right-hand side r of the stepper is built in preallocated buffers and the stepper's
own solvers (fixed point, semismooth Newton, ADMM fallback) are called, so the result is the
one of ``Stepper.step``.

Subnormal numbers are avoided by a background solution β·1 (see ``_BETA``).

Non-finite values: the stored energy (a reduction over the whole state, needed anyway) is
checked every step; only if it is not finite is the state scanned for the first non-finite
component (:class:`drill.stepper.NonFiniteError` with the time and the component).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dpttrf, dpttrs

from .stepper import NonFiniteError, StepSolveError, StepState, Stepper, _at_time, _dot, _locate_nonfinite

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

    ``loop = LeanLoop(stepper, h, impedance)``; ``loop.reset(state)`` (a :class:`StepState`);
    then ``loop.step(t_new, u_new)`` advances in place and returns (y, z, traction);
    ``loop.stored`` (½‖x_k‖²), ``loop.supplied``, ``loop.dissipated``, ``loop.fe``,
    ``loop.iterations`` describe the last step (as the fields of :class:`StepState`), and
    ``loop.state()`` returns the current :class:`StepState` (τ, v copied)."""

    def __init__(self, stepper: Stepper, h: float, impedance: float = 0.0):
        if not isinstance(stepper, Stepper):
            raise ValueError(f"stepper must be a drill.stepper.Stepper, got {type(stepper).__name__}")
        if stepper.solver != "fast":
            raise ValueError(f"LeanLoop runs the stepper's fast path only, got solver={stepper.solver!r}")
        self.st = st = stepper
        self.F = F = st.factor(h, impedance)
        g = st.grid
        N = self.N = g.N
        th = self.theta = st.theta
        self.h, self.kappa = F.h, F.kappa
        self.bit_only = st._fd is None
        self._res = g.bit_friction.scalar_resolver()     # the bit law's float resolvent (its hook)
        self._gamma_inv = 1.0 / g.Gamma
        self.v = np.zeros(N + 1)
        self.tau = np.zeros(N)
        self._r = np.empty(N + 1)
        self._tmp = np.empty(N + 1)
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
        else:
            self._sig = np.empty(N)
            self._c1 = (th * (1.0 - th) * F.h) * F.w
            self._hdx = F.h / g.dxi
            self._vbar = np.empty(N + 1)
            self._wtau = 0.5 * g.G_c * g.dxi
            self._wv = 0.5 * F.mass
        self.t = 0.0
        self.traction = 0.0
        self.u = 0.0
        self.stored = self.supplied = self.dissipated = self.fe = 0.0
        self.fd = None
        self.iterations = 0
        self._y = 0.0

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
            self.stored = _dot(self._tmpX, self._X)
        else:
            self.v[:] = state.v
            self.tau[:] = tau
            self.stored = _dot(self._wtau * tau, tau) + _dot(self._wv * self.v, self.v)
        self.supplied = self.dissipated = self.fe = 0.0
        self.iterations = 0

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
        th, h, kap, N = self.theta, self.h, self.kappa, self.N
        vs, s, r, d = self._vs, self._s, self._r, self._d
        z_old, y_old = vs.item(0) - _BETA, self._y
        T_old = self.traction
        # r' + H(β1) = M ṽ⁻ − Kᵀ s − θh(θu + (1−θ)(σ_top⁻ − κ z⁻)) e_0 + βθhκ e_0
        rh, rt = self._r_head, self._r_tail
        np.multiply(self.F.mass, vs, out=r)
        np.add(rh, s, out=rh)
        np.subtract(rt, s, out=rt)
        r[0] += self._r0bg - th * h * (th * u_new + (1.0 - th) * (T_old - kap * z_old))
        a, info = dpttrs(self._ld, self._le, r, overwrite_b=1)       # ã = a + β1
        if info != 0:
            raise _at_time(StepSolveError(f"tridiagonal solve failed (LAPACK dpttrs info={info})", t=math.nan,
                                          solver="cholesky", status=f"info={info}"), float(t_new))
        aN = a.item(N) - _BETA
        b = (aN - (1.0 - th) * y_old) / th if th != 1.0 else aN
        lam = self.F.lam_bit
        try:
            vN = self._res(b, lam)
        except ValueError:
            if not math.isfinite(b):
                raise _locate_nonfinite(float(t_new), N, self.strains(), a - _BETA) from None
            raise
        sp = th * (b - vN) / self._gN
        gt, at = self._gtmp, self._a_tail      # ṽ̄ = ã − sp g (g = 0 below the flush level)
        np.multiply(self._g, sp, out=gt)
        np.subtract(at, gt, out=at)
        # s_k = s⁻ + θh² W K v̄
        np.subtract(rt, rh, out=d)
        np.multiply(d, self._c2, out=d)
        np.add(s, d, out=s)
        if th == 1.0:
            vs[:] = a
        elif th == 0.5:
            np.subtract(a, vs, out=vs)
            np.add(vs, a, out=vs)
        else:
            vs *= (1.0 - th)
            np.subtract(a, vs, out=vs)
            vs *= 1.0 / th
        vs[N] = vN + _BETA
        z = vs.item(0) - _BETA
        fe = (b - vN) / lam if lam > 0 else 0.0
        traction = kap * z + u_new
        sig_bar = th * traction + (1.0 - th) * T_old
        self.supplied = -h * sig_bar * (a.item(0) - _BETA)
        self.dissipated = h * vN * fe * self._gamma_inv
        # ½‖x‖² (up to β·Σ mass|v| ≈ 1e-100 from the shift)
        np.multiply(self._X, self._wX, out=self._tmpX)
        stored = _dot(self._tmpX, self._X)
        if not math.isfinite(stored) or not math.isfinite(traction):
            raise _locate_nonfinite(float(t_new), N, self.strains(), vs - _BETA, traction)
        self.stored, self.fe, self._y = stored, fe, vN
        self.t, self.traction, self.u = t_new, traction, u_new
        return vN, z, traction

    def run(self, times, u_fn, y, z, u, stored, supplied, dissipated, fields=None) -> int:
        """Steps k = 1..len(times)−1 to ``times[k]`` with input ``u_fn(times[k])``, writing y, z,
        the traction u, the stored energy and the per-step supplied / dissipated energies into the
        given arrays at index k; ``fields = (mask, taus, vels)`` appends τ_k, v_k where mask[k].
        Returns the number of Newton iterations.  (The bit-only loop is :meth:`step` with the
        attribute look-ups hoisted out of the loop: the same operations, the same results.)"""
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
            if not isfinite(u_new):
                raise ValueError(f"torque({t_new:g}) = {u_new} is not finite")
            z_old = vs.item(0) - beta
            mul(mass, vs, out=r)
            add(rh, sv, out=rh)
            sub(rt, sv, out=rt)
            r[0] += r0bg - th * h * (th * u_new + (1.0 - th) * (T_old - kap * z_old))
            a, info = dpttrs(ld, le, r, overwrite_b=1)
            if info != 0:
                raise _at_time(StepSolveError(f"tridiagonal solve failed (LAPACK dpttrs info={info})", t=math.nan,
                                              solver="cholesky", status=f"info={info}"), float(t_new))
            aN = a.item(N) - beta
            b = (aN - (1.0 - th) * y_old) / th if th != 1.0 else aN
            try:
                vN = res(b, lam)
            except ValueError:
                if not isfinite(b):
                    raise _locate_nonfinite(float(t_new), N, self.strains(), a - beta) from None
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
                raise _locate_nonfinite(float(t_new), N, self.strains(), vs - beta, traction)
            stored[k], y[k], z[k], u[k] = e, vN, zk, traction
            y_old, T_old = vN, traction
        if n > 1:
            self.stored, self.fe, self._y = e, fe, y_old
            self.supplied, self.dissipated = float(supplied[n - 1]), float(dissipated[n - 1])
            self.t, self.traction, self.u = times[n - 1], T_old, u_new
        return 0

    def _step_general(self, t_new: float, u_new: float) -> tuple[float, float, float]:
        st, F = self.st, self.F
        g = st.grid
        th, h, N = self.theta, self.h, self.N
        v_old, tau, r, sig = self.v, self.tau, self._r, self._sig
        T_old = self.traction
        np.multiply(g.G_c, tau, out=sig)
        if th != 1.0:
            np.subtract(v_old[1:], v_old[:-1], out=self._d)
            self._d *= self._c1
            sig += self._d
        np.multiply(F.mass, v_old, out=r)
        r[0] += h * sig[0]
        dsig = self._d[:N - 1]
        np.subtract(sig[:-1], sig[1:], out=dsig)
        dsig *= h
        r[1:N] -= dsig
        r[N] -= h * sig[N - 1]
        r[0] -= h * ((1.0 - th) * T_old + th * u_new)
        try:
            v, its = st._solve_fast(F, r, v_old)
        except (StepSolveError, NonFiniteError) as exc:
            raise _at_time(exc, float(t_new)) from None
        res = r - F.H_matvec(v)
        fe = g.Gamma * res[N] / h
        fd = res[:N] / F.lam_d
        vbar = self._vbar
        if th != 1.0:
            np.multiply(v, th, out=vbar)
            vbar += (1.0 - th) * v_old
        else:
            vbar[:] = v
        np.subtract(vbar[1:], vbar[:-1], out=self._d)
        self._d *= self._hdx
        tau += self._d
        stored = _dot(self._wtau * tau, tau) + _dot(self._wv * v, v)
        traction = self.kappa * v[0] + u_new
        if not math.isfinite(stored) or not math.isfinite(traction):
            raise _locate_nonfinite(float(t_new), N, tau, v, traction)
        sig_bar = th * traction + (1.0 - th) * T_old
        self.supplied = -h * sig_bar * float(vbar[0])
        diss = h * v[N] * fe / g.Gamma + h * _dot(g.dual * v[:N], fd)
        self.v[:] = v
        self.stored, self.dissipated, self.fe, self.fd, self.iterations = stored, float(diss), float(fe), fd, its
        self.t, self.traction, self.u = t_new, float(traction), u_new
        return float(v[N]), float(v[0]), float(traction)


def _unit(n: int) -> np.ndarray:
    e = np.zeros(n)
    e[-1] = 1.0
    return e
