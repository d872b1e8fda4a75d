"""The paper's own numerical method (§5) as an in-project peer: the method of lines.

:func:`method_of_lines` simulates the drill string (1.1), in open loop or under the funnel
controller (FC) (4.1), the way §5 of the paper describes its simulations, so that users can
reproduce the paper's numbers and the benchmarks (``drill bench``) can compare the toolkit
against the method a user would otherwise pick:

* N equispaced points ξ_i = i·dx, i = 0..N−1, dx = ℓ/(N−1), unknown the angle φ_i(t);
* second-order differences at the interior and top nodes,
  ρ φ_i'' = G (φ_{i+1} − 2φ_i + φ_{i−1})/dx² − F_d(φ_i'),  i = 0..N−2;
* the top boundary G φ_ξ(0,t) = u(t) by the paper's ghost point φ_{−1} = φ_0 − (dx/G) u(t)
  (a one-sided difference, hence *first order* in dx);
* the bit equation at the last node, J φ_{N−1}'' = −Γ G (φ_{N−1} − φ_{N−2})/dx − F_e(φ_{N−1}');
* set-valued friction replaced by the smooth regularisation of §5, Sgn(v) ≈ v/√(v² + ε²)
  (:func:`regularise`); smooth laws (the paper's bit law, arctan) are used as they are;
* time integration by scipy's explicit ``RK23`` (what ``solve_ivp(method="RK23")`` runs), with
  solve_ivp's default tolerances rtol = 1e−3, atol = 1e−6 (the paper gives none);
* closed loop: (FC) in the *oracle* form the paper simulated, e(t) = (y(t−ω) − y_ref(t−ω) +
  I(t))/ψ(t−ω) with the delayed y(t−ω), v(t−2ω) taken by linear interpolation from a history
  buffer (pre-filled with ``history_points`` values on [−2ω, 0]) and I in the ODE state,
  İ = −αI − β(v(t) − v(t−2ω)), u = κ z + v; e is evaluated explicitly (no implicit barrier).

Time loop: the function steps the ``scipy.integrate.RK23`` OdeSolver object exactly as
``solve_ivp`` does internally (``solver.step()`` until ``status != "running"``), because it
needs three things ``solve_ivp`` does not offer: a CPU/wall-clock budget (``max_cpu_s``,
``max_wall_s``; a run that exhausts it stops and reports how far it got), the history buffer
extended at *accepted* steps (``history="steps"``; ``"calls"`` extends it at every right-hand-
side evaluation, stages of rejected steps included, as a script recording inside the RHS
would), and the stop when the error leaves the funnel.  The integration itself is scipy's.

This is a baseline for comparison, not the toolkit's solver: the toolkit's
:func:`drill.simulate` (the implicit scheme (2.2) on a staggered grid) keeps set-valued friction
exact and |e| < 1 at every step size.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Optional

import numpy as np
from scipy.integrate import DOP853, RK23, RK45

from monotone import Coulomb, Relay, ScalarLaw, Zero

from drill.control.funnel import FunnelController, barrier
from drill.model.drill_string import DrillString
from drill.numerics.inputs import torque_input

__all__ = ["MOLResult", "method_of_lines", "regularise"]

_METHODS = {"RK23": RK23, "RK45": RK45, "DOP853": DOP853}
_HISTORY = ("steps", "calls")


# ----------------------------------------------------------------------------------------------
# result
# ----------------------------------------------------------------------------------------------
@dataclass
class MOLResult:
    """Output of :func:`method_of_lines`, sampled at ``t`` (the accepted RK steps, or the
    requested ``t_eval`` points that were reached).

    ``y`` bit velocity φ_t(ℓ), ``z`` top velocity φ_t(0), ``u`` top torque; in closed loop also
    ``e`` (the normalised error of (FC)), ``I``, ``v`` and ``psi`` = ψ(t−ω) (None in open loop).
    ``reached`` is the last time the integrator reached, ``completed`` is True iff it reached T;
    ``message`` says why it stopped.  ``cpu_s`` (``time.process_time``) and ``wall_s`` time the
    whole call; ``steps`` counts accepted steps, ``nfev`` right-hand-side evaluations.
    ``max_abs_e`` (over accepted steps), ``left_funnel`` and ``first_exit`` report the funnel.
    """

    t: np.ndarray
    y: np.ndarray
    z: np.ndarray
    u: np.ndarray
    reached: float
    completed: bool
    message: str
    cpu_s: float
    wall_s: float
    nfev: int
    steps: int
    N: int
    e: Optional[np.ndarray] = None
    I: Optional[np.ndarray] = None
    v: Optional[np.ndarray] = None
    psi: Optional[np.ndarray] = None
    max_abs_e: float = float("nan")
    left_funnel: bool = False
    first_exit: Optional[float] = None
    params: dict = field(default_factory=dict)

    @property
    def closed_loop(self) -> bool:
        return self.e is not None

    def to_pandas(self):
        """A pandas DataFrame of the time series (index t; columns y, z, u and, in closed loop,
        e, I, v, psi).  pandas is imported lazily."""
        import pandas as pd

        cols = {"y": self.y, "z": self.z, "u": self.u}
        for name in ("e", "I", "v", "psi"):
            a = getattr(self, name)
            if a is not None:
                cols[name] = a
        return pd.DataFrame(cols, index=pd.Index(self.t, name="t"))

    def summary(self) -> dict[str, Any]:
        """Key numbers as plain data."""
        out = {"N": self.N, "reached": self.reached, "completed": self.completed,
               "message": self.message, "cpu_s": self.cpu_s, "wall_s": self.wall_s,
               "steps": self.steps, "nfev": self.nfev, "y_final": float(self.y[-1])}
        if self.closed_loop:
            out.update({"max_abs_e": self.max_abs_e, "left_funnel": self.left_funnel,
                        "first_exit": self.first_exit})
        return out

    def __repr__(self) -> str:
        kind = "closed loop" if self.closed_loop else "open loop"
        return (f"MOLResult({kind}, N={self.N}, reached t={self.reached:g} "
                f"({'completed' if self.completed else self.message}), cpu {self.cpu_s:.3g} s)")


# ----------------------------------------------------------------------------------------------
# friction: the paper's smooth regularisation
# ----------------------------------------------------------------------------------------------
def _sgn_eps(v, eps):
    return v / np.sqrt(v * v + eps * eps)


def regularise(law, eps: float = 1e-3, name: str = "friction") -> Callable[[Any], Any]:
    """A single-valued function v ↦ F_ε(v) standing in for the law F in the paper's method (§5).

    Set-valued parts are smoothed as the paper smooths its bit law, Sgn(v) ≈ v/√(v² + ε²):
    ``Coulomb(level, viscous)`` → level·v/√(v²+ε²) + viscous·v; ``Relay(lo, hi)`` →
    (hi+lo)/2 + (hi−lo)/2·v/√(v²+ε²); ``Stribeck`` → its formula with sgn regularised.
    Smooth laws (``value`` method: the paper's bit law, arctan, regularised Coulomb) and laws
    that are single-valued with domain R (checked on a sample) are used unchanged.  ``None``
    gives 0.  Anything else raises ``ValueError`` naming ``name``.
    """
    eps = float(eps)
    if not (math.isfinite(eps) and eps > 0):
        raise ValueError(f"eps (friction regularisation) must be finite and > 0, got {eps!r}")
    if law is None or isinstance(law, Zero):
        return lambda v: 0.0 * v
    if not isinstance(law, ScalarLaw):
        raise ValueError(f"{name} must be a monotone.ScalarLaw or None for the method of lines, got "
                         f"{type(law).__name__} (position-dependent laws are not part of the paper's method)")
    if isinstance(law, Coulomb):
        lv, vi = law.level, law.viscous
        return lambda v: lv * _sgn_eps(v, eps) + vi * v
    if isinstance(law, Relay):
        if not (math.isfinite(law.lo) and math.isfinite(law.hi)):
            raise ValueError(f"{name}: a Relay with an infinite end ({law!r}) has no smooth regularisation")
        mid, half = 0.5 * (law.hi + law.lo), 0.5 * (law.hi - law.lo)
        return lambda v: mid + half * _sgn_eps(v, eps)
    from drill.model.friction import Stribeck

    if isinstance(law, Stribeck):
        ms, mk, vs, vi = law.mu_s, law.mu_k, law.v_s, law.viscous

        def stribeck(v):
            w = np.abs(v)
            return _sgn_eps(v, eps) * (ms + (mk - ms) * (1.0 - np.exp(-w / vs))) + vi * v
        return stribeck
    if callable(getattr(law, "value", None)):
        return law.value
    probe = np.concatenate([-np.logspace(3, -9, 61), [0.0], np.logspace(-9, 3, 61)])
    lo, hi = law.bounds(probe)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if np.all(np.isfinite(lo)) and np.all(lo == hi):
        return lambda v: law.minimal_section(v)
    raise ValueError(f"{name}: no smooth regularisation is known for {law!r} (the paper's method needs "
                     "a single-valued law; Coulomb, Relay, Stribeck and smooth laws are supported)")


# ----------------------------------------------------------------------------------------------
# the history buffer of the delayed signals
# ----------------------------------------------------------------------------------------------
class _History:
    """Growing buffer of (t, y, v) samples read by linear interpolation (the paper's buffer)."""

    def __init__(self, t0: np.ndarray, y0: np.ndarray, v0: np.ndarray):
        cap = max(4096, 2 * t0.size)
        self.t, self.y, self.v = np.empty(cap), np.empty(cap), np.empty(cap)
        self.n = t0.size
        self.t[: self.n], self.y[: self.n], self.v[: self.n] = t0, y0, v0

    def append(self, t: float, y: float, v: float) -> None:
        if t <= self.t[self.n - 1]:
            return
        if self.n == self.t.size:
            self.t, self.y, self.v = (np.concatenate((a, np.empty(a.size))) for a in (self.t, self.y, self.v))
        self.t[self.n], self.y[self.n], self.v[self.n] = t, y, v
        self.n += 1

    def _interp(self, s: float, arr: np.ndarray) -> float:
        n, tt = self.n, self.t
        if s <= tt[0]:
            return float(arr[0])
        if s >= tt[n - 1]:
            return float(arr[n - 1])
        i = int(np.searchsorted(tt[:n], s)) - 1
        w = (s - tt[i]) / (tt[i + 1] - tt[i])
        return float((1.0 - w) * arr[i] + w * arr[i + 1])

    def y_at(self, s: float) -> float:
        return self._interp(s, self.y)

    def v_at(self, s: float) -> float:
        return self._interp(s, self.v)


# ----------------------------------------------------------------------------------------------
# the method
# ----------------------------------------------------------------------------------------------
def _torque_fn(torque) -> Callable[[float], float]:
    """The torque of :func:`drill.numerics.inputs.torque_input` (None, a number or a checked
    callable of t; the method of lines evaluates it between grid points, so no samples)."""
    return torque_input(torque)


#: The clocks the budgets read (``max_cpu_s``, ``max_wall_s``); module attributes so that a test
#: can make a budget bind deterministically with a fake clock instead of the machine's speed.
_cpu_clock = time.process_time
_wall_clock = time.perf_counter


def _budget(name: str, value) -> float:
    if value is None:
        return math.inf
    v = float(value)
    if not v > 0:
        raise ValueError(f"{name} must be None or > 0 seconds, got {value!r}")
    return v


def method_of_lines(model: DrillString, torque=None, controller: FunnelController | None = None, *,
                    T: float, N: int, rtol: float = 1e-3, atol: float = 1e-6, eps: float = 1e-3,
                    method: str = "RK23", history: str = "steps", history_points: int = 200,
                    t_eval=None, max_cpu_s: float | None = None, max_wall_s: float | None = None,
                    stop_on_exit: bool = True, warn: bool = False) -> MOLResult:
    """Simulate (1.1) (or the closed loop (4.3) with (FC) (4.1)) by the paper's §5 method.

    Parameters
    ----------
    model: a uniform :class:`~drill.model.drill_string.DrillString` (constant ρ, G; the paper's §5 setting).
    torque: top torque u(t) = G φ_ξ(0,t) in open loop (callable of t, number or None);
        must be None when ``controller`` is given.
    controller: a :class:`~drill.control.funnel.FunnelController` in mode "oracle" (the form the paper
        simulated); its gains, v̂, bump and ψ are used as bound to ``model`` (κ, α, β of
        :meth:`FunnelController.bind`).  Its ``update`` option does not apply (e is explicit).
    T: final time; N: number of grid points (>= 3), dx = ℓ/(N−1).
    rtol, atol: tolerances of the RK method (solve_ivp's defaults).
    eps: ε of the friction regularisation (:func:`regularise`).
    method: "RK23" (the paper's), "RK45" or "DOP853" (scipy's explicit OdeSolvers).
    history: "steps" (buffer extended at accepted steps) or "calls" (at every RHS call).
    history_points: samples pre-filling the buffer on [−2ω, 0] (y = initial bit velocity, v = v̂).
    t_eval: None (output at the accepted steps, like solve_ivp) or increasing times in [0, T]
        (dense-output interpolation).
    max_cpu_s, max_wall_s: budgets; when one is exhausted the run stops and reports ``reached``.
    stop_on_exit: stop when an accepted step has |e| >= 1 (else go on, as a script without the
        check would, until T, the budget or a failure of the integrator).
    warn: pass Theorem 4.1 warnings of the controller's bind through.

    Returns a :class:`MOLResult`.
    """
    if not isinstance(model, DrillString):
        raise ValueError(f"model must be a drill.DrillString, got {type(model).__name__}")
    if not model.is_uniform:
        raise ValueError("model must be a uniform string (constant density and shear_modulus): the paper's "
                         "method of lines uses one ρ and one G")
    if isinstance(N, bool) or int(N) != N or N < 3:
        raise ValueError(f"N (number of grid points) must be an integer >= 3, got {N!r}")
    N = int(N)
    try:
        T = float(T)
    except (TypeError, ValueError):
        raise ValueError(f"T must be a number > 0, got {T!r}") from None
    if not (math.isfinite(T) and T > 0):
        raise ValueError(f"T must be finite and > 0, got {T!r}")
    for name, tol in (("rtol", rtol), ("atol", atol)):
        if not (math.isfinite(float(tol)) and float(tol) > 0):
            raise ValueError(f"{name} must be finite and > 0, got {tol!r}")
    if method not in _METHODS:
        raise ValueError(f"method must be one of {sorted(_METHODS)} (explicit scipy OdeSolvers), got {method!r}")
    if history not in _HISTORY:
        raise ValueError(f"history must be 'steps' or 'calls', got {history!r}")
    if isinstance(history_points, bool) or int(history_points) != history_points or history_points < 2:
        raise ValueError(f"history_points must be an integer >= 2, got {history_points!r}")
    cpu_cap, wall_cap = _budget("max_cpu_s", max_cpu_s), _budget("max_wall_s", max_wall_s)
    if t_eval is not None:
        t_eval = np.asarray(t_eval, float)
        if t_eval.ndim != 1 or t_eval.size < 1 or np.any(np.diff(t_eval) <= 0) or t_eval[0] < 0 \
                or t_eval[-1] > T:
            raise ValueError("t_eval must be an increasing 1-D array of times in [0, T]")
    closed = controller is not None
    if closed:
        if torque is not None:
            raise ValueError("give either torque (open loop) or controller (closed loop), not both")
        if not isinstance(controller, FunnelController):
            raise ValueError(f"controller must be a drill.FunnelController, got {type(controller).__name__}")
        if controller.mode != "oracle":
            raise ValueError(f"controller.mode must be 'oracle' for the method of lines (the paper simulated "
                             f"the oracle form of (FC)), got {controller.mode!r}")
    u_fn = _torque_fn(torque)
    fe = regularise(model.bit_friction, eps, "bit_friction")
    fd_law = model.distributed_friction
    fd = None if fd_law is None else regularise(fd_law, eps, "distributed_friction")

    cpu0, wall0 = time.process_time(), time.perf_counter()
    budget_cpu0, budget_wall0 = _cpu_clock(), _wall_clock()
    ell = model.length
    rho = float(model.density(np.array([0.0]))[0])
    G = float(model.shear_modulus(np.array([0.0]))[0])
    J, Gam = model.bit_inertia, model.Gamma
    dx = ell / (N - 1)
    xi = dx * np.arange(N)
    lap = G / (rho * dx * dx)
    # initial data: φ0 = ∫ τ0 (trapezoid; an additive constant does not matter), v0 at the nodes
    tau0 = np.asarray(model.initial_strain(xi), float) * np.ones(N)
    phi0 = np.concatenate([[0.0], np.cumsum(0.5 * (tau0[1:] + tau0[:-1]) * dx)])
    vel0 = np.asarray(model.initial_velocity(xi), float) * np.ones(N)
    vel0[-1] = float(model.initial_bit_velocity)

    def accel(t, phi, vel, u):
        acc = np.empty(N)
        acc[1:-1] = phi[2:] - 2.0 * phi[1:-1] + phi[:-2]
        ghost = phi[0] - dx / G * u
        acc[0] = phi[1] - 2.0 * phi[0] + ghost
        acc[:-1] *= lap
        if fd is not None:
            acc[:-1] -= fd(vel[:-1]) / rho
        vb = vel[-1]
        acc[-1] = (-Gam * G * (phi[-1] - phi[-2]) / dx - fe(vb)) / J
        return acc

    params = {"N": N, "dx": dx, "rtol": float(rtol), "atol": float(atol), "eps": float(eps), "method": method,
              "T": T, "bit_regularised": repr(model.bit_friction),
              "distributed_regularised": repr(fd_law)}
    if closed:
        bound = controller.bind(model, T=T, warn=warn)
        om, kappa, alpha, beta = bound.omega, bound.kappa, bound.alpha, bound.beta
        k = bound.k
        y_init = float(model.initial_bit_velocity)
        e0 = bound.start(y_init)
        hist = _History(np.linspace(-2.0 * om, 0.0, int(history_points)), np.full(int(history_points), y_init),
                        np.full(int(history_points), bound.v_hat))
        psi_f, yref_f, p_hat = controller.psi, controller.yref, bound.p_hat

        def ctrl(t, I):
            s = t - om
            psi_s = float(psi_f(s))
            e = (hist.y_at(s) - float(yref_f(s)) + I) / psi_s
            return e, barrier(e, k) + p_hat(t), psi_s

        def rhs(t, q):
            phi, vel, I = q[:N], q[N:2 * N], q[2 * N]
            e, v, _ = ctrl(t, I)
            acc = accel(t, phi, vel, kappa * vel[0] + v)
            dI = -alpha * I - beta * (v - hist.v_at(t - 2.0 * om))
            if history == "calls":
                hist.append(t, vel[-1], v)
            return np.concatenate((vel, acc, [dI]))

        q0 = np.concatenate((phi0, vel0, [0.0]))
        params.update({"history": history, "history_points": int(history_points), "controller": bound.summary(),
                       "e0": e0})
    else:
        def rhs(t, q):
            return np.concatenate((q[N:], accel(t, q[:N], q[N:], float(u_fn(t)))))

        q0 = np.concatenate((phi0, vel0))

    solver = _METHODS[method](rhs, 0.0, q0, T, rtol=float(rtol), atol=float(atol))
    # only the outputs are recorded (y = φ_t(ℓ), z = φ_t(0), I), never the whole state: a run with
    # N = 6401 takes ~1e5 steps and its states would need gigabytes
    iy, iz, iI = 2 * N - 1, N, 2 * N

    def outputs(q):
        return (float(q[iy]), float(q[iz]), float(q[iI]) if closed else 0.0)

    rec_t, rec_q, rec_e, rec_v, rec_psi = [0.0], [outputs(q0)], [], [], []
    max_e, first_exit = 0.0, None
    if closed:
        e_, v_, ps_ = ctrl(0.0, 0.0)
        rec_e.append(e_), rec_v.append(v_), rec_psi.append(ps_)
        max_e = abs(e_)
    j = 1 if (t_eval is not None and t_eval[0] == 0.0) else 0
    if t_eval is not None:
        rec_t, rec_q = ([0.0], [outputs(q0)]) if j == 1 else ([], [])
    steps = 0
    message = "reached T"
    failed = False
    while solver.status == "running":
        msg = solver.step()
        if solver.status == "failed":
            message = f"integrator failed at t = {solver.t:.6g}: {msg}"
            failed = True
            break
        steps += 1
        tk, qk = float(solver.t), solver.y
        stop = None
        if closed:
            ek, vk, psk = ctrl(tk, float(qk[2 * N]))
            if history == "steps":
                hist.append(tk, float(qk[2 * N - 1]), vk)
            max_e = max(max_e, abs(ek))
            if abs(ek) >= 1.0:
                if first_exit is None:
                    first_exit = tk
                if stop_on_exit:
                    stop = f"left the funnel (|e| = {abs(ek):.4g} >= 1) at t = {tk:.6g}"
        if t_eval is None:
            rec_t.append(tk)
            rec_q.append(outputs(qk))
            if closed:
                rec_e.append(ek), rec_v.append(vk), rec_psi.append(psk)
        elif j < t_eval.size and tk >= t_eval[j]:
            dense = solver.dense_output()
            while j < t_eval.size and t_eval[j] <= tk:
                rec_t.append(float(t_eval[j]))
                rec_q.append(outputs(dense(t_eval[j])))
                j += 1
        if stop:
            message = stop
            break
        if _cpu_clock() - budget_cpu0 > cpu_cap:
            message = f"CPU budget of {cpu_cap:g} s exhausted at t = {tk:.6g}"
            break
        if _wall_clock() - budget_wall0 > wall_cap:
            message = f"wall-clock budget of {wall_cap:g} s exhausted at t = {tk:.6g}"
            break
    completed = (not failed) and solver.status == "finished" and message == "reached T"
    t = np.asarray(rec_t, float)
    Q = np.array(rec_q, float).reshape(len(rec_q), 3)
    y, z = Q[:, 0], Q[:, 1]
    extra: dict[str, Any] = {}
    if closed:
        I = Q[:, 2]
        if t_eval is None:
            e, v, psi = np.asarray(rec_e), np.asarray(rec_v), np.asarray(rec_psi)
        else:
            evp = [ctrl(ti, Ii) for ti, Ii in zip(t, I)]
            e = np.array([a[0] for a in evp]).reshape(-1)
            v = np.array([a[1] for a in evp]).reshape(-1)
            psi = np.array([a[2] for a in evp]).reshape(-1)
        u = kappa * z + v
        extra = {"e": e, "I": I, "v": v, "psi": psi}
    else:
        u = np.array([float(u_fn(ti)) for ti in t])
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    return MOLResult(t=t, y=y, z=z, u=u, reached=float(solver.t), completed=completed, message=message,
                     cpu_s=cpu, wall_s=wall, nfev=int(solver.nfev), steps=steps, N=N,
                     max_abs_e=float(max_e) if closed else float("nan"), left_funnel=first_exit is not None,
                     first_exit=first_exit, params=params, **extra)
