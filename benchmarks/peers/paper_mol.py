"""Peer: the paper's own simulation method, rebuilt from §5.

Method of lines on N equispaced points ξ_i = i·dx, i = 0..N−1, dx = ℓ/(N−1), for the angle φ:

* interior (and top) nodes:  ρ φ_tt,i = G (φ_{i+1} − 2φ_i + φ_{i−1})/dx² − F_d(φ_t,i),
* top boundary by the paper's ghost point  φ_{−1} = φ_0 − (dx/G) u(t)  (a one-sided
  approximation of G φ_ξ(0,t) = u, hence first order in dx),
* the bit ODE at ξ = ℓ:  J φ_tt,N−1 = −Γ G (φ_{N−1} − φ_{N−2})/dx − F_e(φ_t,N−1),
* friction regularised (the paper's bit law, or regularised Coulomb μ v/√(v²+ε²)),
* time integration by scipy's explicit RK23 (what the paper's ``solve_ivp(method="RK23")`` runs),
* for the funnel loop, the delayed signals y(t−ω), v(t−2ω) taken by linear interpolation from a
  history buffer pre-filled with 200 values on [−2ω, 0] and extended at every accepted step.

Sign convention of (1.1): G φ_ξ(0,t) = u and friction laws increasing (they enter with a minus).

The peer is a *reference implementation of someone else's method*, used by the benchmarks; it
is not part of the toolkit.  Every run has a wall-clock cap and reports how far it got.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import RK23, RK45

try:  # package import (tests) or script import (benchmarks/ on sys.path)
    from .cases import FunnelCase, OpenLoopCase
except ImportError:  # pragma: no cover
    from cases import FunnelCase, OpenLoopCase

__all__ = ["MOLResult", "simulate_open_loop", "simulate_funnel"]

_METHODS = {"RK23": RK23, "RK45": RK45}


@dataclass
class MOLResult:
    """Output of a method-of-lines run, sampled at ``t`` (the requested evaluation points
    that were reached).  ``reached`` is the last time the integrator reached; ``completed`` is
    True when it reached T; ``message`` says why it stopped otherwise."""

    t: np.ndarray
    y: np.ndarray          # bit velocity φ_t(ℓ, t)
    z: np.ndarray          # top velocity φ_t(0, t)
    u: np.ndarray          # top torque
    reached: float
    completed: bool
    message: str
    wall_time: float
    steps: int
    nfev: int
    N: int
    extra: dict = field(default_factory=dict)


def _check_N(N) -> int:
    if int(N) != N or N < 3:
        raise ValueError(f"N (number of grid points) must be an integer >= 3, got {N!r}")
    return int(N)


def _laplacian_rhs(phi, G, rho, dx, ghost):
    """(G/ρ)(φ_{i+1} − 2φ_i + φ_{i−1})/dx² for i = 0..N−2, ghost value φ_{−1} given."""
    acc = np.empty(phi.size - 1)
    acc[1:] = phi[2:] - 2.0 * phi[1:-1] + phi[:-2]
    acc[0] = phi[1] - 2.0 * phi[0] + ghost
    return acc * (G / (rho * dx * dx))


def _integrate(rhs, q0, T, t_eval, method, rtol, atol, max_wall, on_step=None):
    """Step an explicit scipy OdeSolver to T (the loop solve_ivp runs), with a wall-clock cap.

    Returns (samples at the reached t_eval points, reached time, completed, message, steps)."""
    if method not in _METHODS:
        raise ValueError(f"method must be one of {sorted(_METHODS)}, got {method!r}")
    solver = _METHODS[method](rhs, 0.0, q0, T, rtol=rtol, atol=atol)
    out = [q0.copy()]
    j = 1
    steps = 0
    start = time.perf_counter()
    message = "reached T"
    while solver.status == "running":
        msg = solver.step()
        steps += 1
        if solver.status == "failed":
            message = f"integrator failed at t = {solver.t:.6g}: {msg}"
            break
        if on_step is not None:
            stop = on_step(solver.t, solver.y)
            if stop:
                message = stop
                break
        if j < t_eval.size and solver.t >= t_eval[j]:
            dense = solver.dense_output()
            while j < t_eval.size and t_eval[j] <= solver.t:
                out.append(dense(t_eval[j]))
                j += 1
        if time.perf_counter() - start > max_wall:
            message = f"wall-clock cap of {max_wall:g} s hit at t = {solver.t:.6g}"
            break
    completed = solver.status == "finished" and message == "reached T"
    return np.array(out), float(solver.t), completed, message, steps, solver.nfev


def simulate_open_loop(N: int, case: OpenLoopCase | None = None, *, eps: float = 1e-3,
                       method: str = "RK23", rtol: float = 1e-3, atol: float = 1e-6,
                       n_eval: int = 501, max_wall: float = 30.0) -> MOLResult:
    """Open loop (1.1) by the paper's §5 method with the regularised Coulomb bit
    F_e(v) = μ v/√(v²+ε²) + viscous·v, F_d = 0, u = ``case.torque``.

    ``rtol``/``atol`` default to solve_ivp's defaults (the paper gives none).
    """
    N = _check_N(N)
    case = case or OpenLoopCase()
    if not eps > 0:
        raise ValueError(f"eps (friction regularisation) must be > 0, got {eps!r}")
    if not (max_wall > 0):
        raise ValueError(f"max_wall must be > 0 seconds, got {max_wall!r}")
    G, rho, J, Gam = case.shear_modulus, case.density, case.bit_inertia, case.Gamma
    mu, visc = case.mu, case.viscous
    dx = case.length / (N - 1)

    def rhs(t, q):
        phi, vel = q[:N], q[N:]
        u = case.amplitude * min(t / case.ramp_time, 1.0)
        acc = np.empty(N)
        acc[:-1] = _laplacian_rhs(phi, G, rho, dx, phi[0] - dx / G * u)
        vb = vel[-1]
        acc[-1] = (-Gam * G * (phi[-1] - phi[-2]) / dx
                   - (mu * vb / np.sqrt(vb * vb + eps * eps) + visc * vb)) / J
        return np.concatenate((vel, acc))

    t_eval = np.linspace(0.0, case.T, int(n_eval))
    start = time.perf_counter()
    Q, reached, completed, message, steps, nfev = _integrate(
        rhs, np.zeros(2 * N), case.T, t_eval, method, rtol, atol, max_wall)
    wall = time.perf_counter() - start
    t = t_eval[: Q.shape[0]]
    return MOLResult(t=t, y=Q[:, 2 * N - 1], z=Q[:, N], u=case.torque(t), reached=reached,
                     completed=completed, message=message, wall_time=wall, steps=steps,
                     nfev=nfev, N=N, extra={"eps": eps, "rtol": rtol, "atol": atol,
                                            "method": method})


class _History:
    """Growing buffer of (t, y, v) samples, linear interpolation (the paper's history buffer)."""

    def __init__(self, t0: np.ndarray, y0: np.ndarray, v0: np.ndarray):
        cap = max(4096, 2 * t0.size)
        self.t = np.empty(cap)
        self.y = np.empty(cap)
        self.v = np.empty(cap)
        self.n = t0.size
        self.t[: self.n], self.y[: self.n], self.v[: self.n] = t0, y0, v0

    def append(self, t, y, v):
        if t <= self.t[self.n - 1]:
            return
        if self.n == self.t.size:
            for name in ("t", "y", "v"):
                arr = getattr(self, name)
                setattr(self, name, np.concatenate((arr, np.empty(arr.size))))
        self.t[self.n], self.y[self.n], self.v[self.n] = t, y, v
        self.n += 1

    def _interp(self, s, arr):
        n = self.n
        tt = self.t
        if s <= tt[0]:
            return arr[0]
        if s >= tt[n - 1]:
            return arr[n - 1]
        i = int(np.searchsorted(tt[:n], s)) - 1
        w = (s - tt[i]) / (tt[i + 1] - tt[i])
        return (1.0 - w) * arr[i] + w * arr[i + 1]

    def y_at(self, s):
        return self._interp(s, self.y)

    def v_at(self, s):
        return self._interp(s, self.v)


def simulate_funnel(case: FunnelCase | None = None, N: int = 51, *, method: str = "RK23",
                    rtol: float = 1e-3, atol: float = 1e-6, n_eval: int = 501,
                    max_wall: float = 30.0, history_points: int = 200,
                    history: str = "steps", stop_on_exit: bool = True) -> MOLResult:
    """The paper's §5 closed loop: (1.1) under the funnel controller (FC)

        e(t) = (y(t−ω) − y_ref + I(t))/ψ(t−ω),
        v(t) = k e/(1−e²) + (v̂ − k e(0)/(1−e(0)²)) p(t),
        İ(t) = −α I − β (v(t) − v(t−2ω)),  I(0) = 0,
        u(t) = z(t)/c + v(t),

    in the oracle form the paper simulated (y(t−ω) read from the simulation's own history),
    with the paper's bit law, F_d = d·arctan, v = v̂ and y = 0 on [−2ω, 0].  The extra state I
    is integrated with the PDE; e is evaluated explicitly (no implicit treatment of the barrier).

    ``history`` chooses what fills the buffer: ``"steps"`` appends (t, y, v) at every accepted
    RK step (sound); ``"calls"`` appends at every right-hand-side evaluation with a new largest t,
    including the stages of steps that are later rejected -- the naive buffer of a script that
    records inside the RHS, which is how we read the paper's description.  With
    ``stop_on_exit`` (default) the run stops when an accepted step has |e| ≥ 1; otherwise it goes
    on (as a script without the check would) until T or the wall-clock cap.

    Returns a :class:`MOLResult` whose ``extra`` holds e, I, v, ψ(t−ω) at the sample times,
    ``max_abs_e`` over accepted steps, ``left_funnel`` (True if an accepted step had |e| ≥ 1)
    and ``first_exit`` (the first such time, or None).
    """
    if history not in ("steps", "calls"):
        raise ValueError(f"history must be 'steps' or 'calls', got {history!r}")
    N = _check_N(N)
    case = case or FunnelCase()
    if not (max_wall > 0):
        raise ValueError(f"max_wall must be > 0 seconds, got {max_wall!r}")
    if int(history_points) < 2:
        raise ValueError(f"history_points must be >= 2, got {history_points!r}")
    G, rho, J, Gam = case.shear_modulus, case.density, case.bit_inertia, case.Gamma
    c, om = case.c, case.omega
    dx = case.length / (N - 1)
    k, alpha, beta, v_hat, y_ref = case.k, case.alpha, case.beta, case.v_hat, case.y_ref
    psi = case.psi
    e0 = (0.0 - y_ref + 0.0) / float(psi(-om))
    shaping = v_hat - k * e0 / (1.0 - e0 * e0)
    hist = _History(np.linspace(-2.0 * om, 0.0, int(history_points)),
                    np.zeros(int(history_points)), np.full(int(history_points), v_hat))

    def controller(t, I):
        s = t - om
        e = (hist.y_at(s) - y_ref + I) / float(psi(s))
        v = k * e / (1.0 - e * e) + shaping * case.p(t)
        return e, v

    def rhs(t, q):
        phi, vel, I = q[:N], q[N:2 * N], q[2 * N]
        e, v = controller(t, I)
        u = vel[0] / c + v
        acc = np.empty(N)
        acc[:-1] = _laplacian_rhs(phi, G, rho, dx, phi[0] - dx / G * u)
        acc[:-1] -= case.distributed_friction(vel[:-1]) / rho
        acc[-1] = (-Gam * G * (phi[-1] - phi[-2]) / dx - case.bit_friction(vel[-1])) / J
        dI = -alpha * I - beta * (v - hist.v_at(t - 2.0 * om))
        if history == "calls":
            hist.append(t, vel[-1], v)
        return np.concatenate((vel, acc, [dI]))

    max_e = [abs(e0)]
    first_exit = [None]

    def on_step(t, q):
        e, v = controller(t, q[2 * N])
        if history == "steps":
            hist.append(t, q[2 * N - 1], v)
        max_e[0] = max(max_e[0], abs(e))
        if abs(e) >= 1.0:
            if first_exit[0] is None:
                first_exit[0] = t
            if stop_on_exit:
                return f"left the funnel (|e| = {abs(e):.4g} >= 1) at t = {t:.6g}"
        return None

    q0 = np.zeros(2 * N + 1)
    t_eval = np.linspace(0.0, case.T, int(n_eval))
    start = time.perf_counter()
    Q, reached, completed, message, steps, nfev = _integrate(
        rhs, q0, case.T, t_eval, method, rtol, atol, max_wall, on_step=on_step)
    wall = time.perf_counter() - start
    t = t_eval[: Q.shape[0]]
    I = Q[:, 2 * N]
    y = Q[:, 2 * N - 1]
    z = Q[:, N]
    e = np.array([(hist.y_at(ti - om) - y_ref + Ii) / float(psi(ti - om)) for ti, Ii in zip(t, I)])
    v = k * e / (1.0 - e * e) + shaping * np.array([case.p(ti) for ti in t])
    return MOLResult(t=t, y=y, z=z, u=z / c + v, reached=reached, completed=completed,
                     message=message, wall_time=wall, steps=steps, nfev=nfev, N=N,
                     extra={"e": e, "I": I, "v": v, "psi_delayed": psi(t - om),
                            "max_abs_e": max_e[0], "left_funnel": first_exit[0] is not None,
                            "first_exit": first_exit[0], "e0": e0, "history": history,
                            "method": method, "rtol": rtol, "atol": atol})
