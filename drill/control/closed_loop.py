"""The closed loop (4.3): the drill string (1.1) under the funnel controller (FC).

Plant solvers (the :class:`drill.numerics.plant.Plant` contract and the registry :data:`drill.numerics.plant.SOLVERS`):

* ``solver="pde"`` (= ``"fast"``; ``"clarabel"``, ``"monotone"``): the staggered implicit stepper
  (:class:`drill.numerics.stepper.Stepper`, implicit Euler or θ-scheme); the top condition
  Gτ(0, t_k) = κ z_k + v_k is implicit in z_k inside the step.  Oracle mode only (see below).
* ``solver="characteristics"``: constant ρ, G.  With F_d = 0 the exact Riemann-invariant solver
  :class:`drill.numerics.characteristics.CharacteristicsLoop` (Thm 3.5, (3.12); w− = v − cφ_ξ travels
  down, w+ = v + cφ_ξ up, J y' ∈ −(ΓG/c)(y − w−(ℓ,t)) − F_e(y) at the bit, midpoint or implicit
  Euler).  With F_d ≠ 0 the invariants are shifted exactly on the characteristic grid
  ξ_j = j c Δt and the damping is applied implicitly at the nodes (first order in Δt).  The top
  loop z = w+(0,t) − (c/G)u, u = κz + v is solved exactly, so for κ = G/c the top is exactly
  non-reflecting.

Time grid and delays
--------------------
t_k = k h, h = T/n with n = ceil(T/dt) (h = dt when dt divides T).  Values at t_k − ω and
t_k − 2ω are exact index shifts when h divides ω (checked to 1e-9 relative); otherwise they are
linear interpolations of the stored grid values (an O(h²) interpolation error; choose dt = ω/m
to avoid it).  h ≤ ω is required (the delayed values must be in the past).

History (t ≤ 0): v = v̂ on [−2ω, 0), I = 0, y = y_hist (default: the initial bit velocity);
the incoming invariants for t < ω come from the initial data (w±₀ = v₀ ± cτ₀), and the
measured controller's history of z − (c/G)u on [−2ω, 0) is the invariant w−₀ of the data.

Each step: the controller update at t_k (oracle: from the true y(t_k − ω); measured: from z_k
and its own past inputs, the algebraic loop z_k(v_k) being solved jointly with e_k), then the
plant step with the top input v_k.  The result adds e, w = y(t−ω) − y_ref(t−ω) + I(t) (true y),
ψ(t−ω), v, I; ``result.diagnostics`` holds y(t−ω), y_ref(t) and, in measured mode, the
reconstruction ŷ(t−ω), its defect Δ = y(t−ω) − ŷ and the §4 data R(t), μ of F_t(e) = R(t).

Measured mode is restricted to the characteristics solver: on the PDE grid the discrete top is
not exactly transparent and the gain k > 2‖ψ‖∞/q amplifies its spurious reflection (an
instability of the discrete algebraic loop observed for every grid and θ tried).
"""
from __future__ import annotations

import math
import time
from typing import Callable, Optional

import numpy as np

from drill.numerics.budget import check_run
from drill.numerics.characteristics import CharacteristicsPlant
from drill.control.funnel import BoundFunnel, FunnelController, FunnelViolation, ModelConstants, barrier, delay_time_grid
from drill.model.drill_string import finite_number
from drill.numerics.plant import PDEPlant, Plant, plant_class
from drill.result import SimulationResult
from drill.numerics.timegrid import TimeGrid

__all__ = ["simulate_closed_loop", "time_grid", "funnel_check", "FunnelCheck", "CharacteristicGridPlant"]


time_grid = delay_time_grid  # the closed loop's grid (n, h, exact_delay); defined with the delay checks


class _Delayed:
    """Grid values a[0..n] with history for t < 0; lookup at t by index shift or interpolation."""

    def __init__(self, n: int, h: float, hist: Callable[[float], float]):
        self.a = np.zeros(n + 1)
        self.h = h
        self.hist = hist

    def at(self, s: float, k_now: int) -> float:
        if s < -1e-12 * self.h:
            return float(self.hist(s))
        x = max(s, 0.0) / self.h
        j = int(math.floor(x + 1e-9))
        f = x - j
        if f <= 1e-9:
            if j >= k_now:
                raise RuntimeError("delayed lookup into the future")  # guarded by h <= ω
            return float(self.a[j])
        if j + 1 >= k_now:
            raise RuntimeError("delayed lookup into the future")
        return float((1 - f) * self.a[j] + f * self.a[j + 1])


def _as_hist(y_hist, default: float) -> Callable[[float], float]:
    if y_hist is None:
        return lambda s: default
    if callable(y_hist):
        return lambda s: float(y_hist(s))
    c = finite_number("y_hist", y_hist, "None, a number or a callable of t <= 0")
    return lambda s: c


def simulate_closed_loop(model, controller: FunnelController, T: float, dt: float, cells: Optional[int] = None,
                         scheme: str = "euler", solver: str = "pde", theta: float = 0.5, y_hist=None,
                         store_fields=None, stick_tol: float = 1e-12, warn: bool = True,
                         char_scheme: str = "midpoint") -> SimulationResult:
    """Simulate the closed loop (4.3) of ``model`` (a :class:`~drill.model.drill_string.DrillString`) with the
    funnel controller (FC) on [0, T].

    Parameters
    ----------
    model: a uniform drill string (Assumption 4.1 (ii)).
    controller: a :class:`FunnelController` (bound to ``model`` here, see
        :meth:`FunnelController.bind`).
    T, dt: horizon and (maximal) step size, dt ≤ ω.
    cells: number of cells of the PDE grid; default ceil(ℓ/0.02) (Table 1, dξ = 0.02).
    scheme: time scheme of the PDE plant: "euler" (implicit Euler, (2.2)) or "theta"
        (θ-rule, ``theta``; less numerical dissipation, used for measured mode).  The controller's
        I equation is always implicit Euler.
    solver: a name of the registry :data:`drill.numerics.plant.SOLVERS` (or a :class:`drill.numerics.plant.Plant`
        subclass): "pde" (= "fast", the O(N) stepper), "clarabel" / "monotone" (the stepper's
        conic / general-resolvent path) or "characteristics" (exact for F_d = 0; ``char_scheme``
        "midpoint" or "euler" at the bit; with F_d != 0 the :class:`CharacteristicGridPlant`).
        Every plant follows the :class:`drill.numerics.plant.Plant` contract (start, step(k, v_k),
        top_response for measured mode) with the top impedance κ.
    y_hist: the history y on [−ω, 0] (number or callable); default the initial bit velocity.
    store_fields: not supported in closed loop (must be None).
    stick_tol: |y| ≤ stick_tol counts as sticking (``result.sticking_intervals``).

    Raises :class:`FunnelViolation` (a ``SolverFailure``) with the time and the reason if the error
    reaches the funnel boundary (|e_k| within 1e−12 of 1) or, in measured mode, if the true
    corrected error w leaves ±ψ.
    """
    from drill.result import sticking_intervals

    if not isinstance(controller, FunnelController):
        raise ValueError(f"controller must be a drill.FunnelController, got {type(controller).__name__}")
    if scheme not in ("euler", "theta"):
        raise ValueError(f"scheme must be 'euler' (implicit Euler, scheme (2.2)) or 'theta', got {scheme!r}")
    cls, fixed = plant_class(solver)
    char = issubclass(cls, CharacteristicsPlant)
    if scheme == "theta" and char:
        raise ValueError("scheme='theta' applies to the PDE plant only; the characteristics solver uses "
                         "char_scheme='midpoint'|'euler'")
    if store_fields is not None:
        raise ValueError("store_fields is not supported by the closed loop (use the open-loop drill.simulate)")
    if not (np.isfinite(stick_tol) and stick_tol >= 0):
        raise ValueError(f"stick_tol must be finite and >= 0, got {stick_tol}")
    if char and model.distributed_friction is not None:
        cls = CharacteristicGridPlant
    if controller.mode == "measured" and cls.top_response is Plant.top_response:
        raise ValueError("measured mode needs solver='characteristics': on the PDE grid the discrete top boundary "
                         "is not exactly non-reflecting, and the gain k > 2‖ψ‖∞/q that measured mode requires "
                         "amplifies its spurious reflection into an instability of the algebraic loop z_k(v_k) "
                         "(observed for every grid tried); the characteristics solver is exactly transparent and "
                         "handles F_d on the characteristic grid")
    bound = controller.bind(model, T=T, warn=warn)
    # the time grid, checked to resolve ω (delays="exact": ω/dt an integer)
    grid = controller.time_grid(bound.omega, T, dt)
    n, h, exact_delay = grid.n, grid.h, grid.exact_delay
    if issubclass(cls, PDEPlant):
        if cells is not None:
            model.check_step(dt, cells)  # the PDE plant's implicit step is not numerically singular
            check_run(cells, n)  # memory and work before allocating (issue 14)
        opts = dict(fixed, cells=cells, scheme=scheme, theta=theta)
    elif cls is CharacteristicsPlant:
        opts = dict(fixed, scheme=char_scheme)
    else:
        opts = dict(fixed)
    setup_wall0, setup_cpu0 = time.perf_counter(), time.process_time()
    plant = cls(model, grid, impedance=bound.kappa, **opts)
    t0, cpu0 = time.perf_counter(), time.process_time()
    res = _run(model, bound, plant, _as_hist(y_hist, float(model.initial_bit_velocity)))
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    res.stick_tol = float(stick_tol)
    res.sticking_intervals = sticking_intervals(res.t, res.y, stick_tol)
    res.params.update({"T": float(T), "dt": h, "dt_requested": float(dt), "steps": n, "cells": plant.cells,
                       "scheme": char_scheme if char else scheme,
                       "solver": solver if isinstance(solver, str) else cls.__name__,
                       "exact_delay": exact_delay, "plant": type(plant).__name__,
                       "delay_handling": "index shift" if exact_delay else "linear interpolation",
                       "wall_s": wall, "loop_wall_s": wall, "loop_cpu_s": cpu,
                       "setup_wall_s": t0 - setup_wall0, "setup_cpu_s": cpu0 - setup_cpu0,
                       "controller": bound.summary(), "model": model.parameters()})
    return res


# ----------------------------------------------------------------------------------------------
def _zu_history(model, bound: BoundFunnel) -> Callable[[float], float]:
    """z − q u on t < 0 consistent with the initial data: the invariant w−₀(−cs) = v₀ − cτ₀ leaving
    the top (scaled for the paper's q)."""
    mc = bound.mc
    c, ell, scale = mc.c, mc.length, bound.q * mc.G / mc.c
    v0, tau0 = model.initial_velocity, model.initial_strain

    def zu(s: float) -> float:
        x = np.array([min(ell, max(0.0, -c * s))])
        return float(v0(x)[0] - c * tau0(x)[0]) * scale
    return zu


def _run(model, bound: BoundFunnel, plant: Plant, y_hist: Callable) -> SimulationResult:
    """The closed loop (4.3) on the plant's grid: the controller update at t_k, then
    ``plant.step(k, v_k)`` (the :class:`drill.numerics.plant.Plant` contract)."""
    ctrl = bound.ctrl
    om = bound.omega
    mode, update = ctrl.mode, ctrl.update
    grid = plant.grid
    n, h, t = grid.n, grid.h, grid.t
    bound.check_history(y_hist)
    Yd = _Delayed(n, h, y_hist)                              # y on the grid
    Vd = _Delayed(n, h, lambda s: bound.v_hat)                # v on the grid, v̂ before 0
    ZUd = _Delayed(n, h, _zu_history(model, bound))           # z − q u on the grid
    I = np.zeros(n + 1)
    e = np.zeros(n + 1)
    z = np.zeros(n + 1)
    u = np.zeros(n + 1)
    w = np.zeros(n + 1)
    psi = np.asarray(ctrl.psi(t - om), float)
    yref_d = np.asarray(ctrl.yref(t - om), float)
    yhat = np.full(n + 1, np.nan)
    # t = 0
    e[0] = bound.start(float(y_hist(-om)))
    Vd.a[0] = barrier(e[0], bound.k) + bound.p_hat(0.0)
    Yd.a[0], z[0], u[0] = plant.start(Vd.a[0])
    ZUd.a[0] = z[0] - bound.q * u[0]
    w[0] = float(y_hist(-om)) - yref_d[0]
    R_paper = np.full(n + 1, np.nan)
    hb = h * bound.beta / (1.0 + h * bound.alpha)
    k_done = 0
    try:
        for k in range(1, n + 1):
            tk = t[k]
            y_del = Yd.at(tk - om, k)
            v_2w = Vd.at(tk - 2 * om, k)
            if update == "explicit":
                v_2w_prev = Vd.at(t[k - 1] - 2 * om, k)
                ek, vk, Ik = bound.explicit_update(tk, h, y_del - yref_d[k], I[k - 1], Vd.a[k - 1], v_2w_prev)
            elif mode == "oracle":
                ek, vk, Ik = bound.implicit_update(tk, h, y_del - yref_d[k], I[k - 1], v_2w, e[k - 1])
            else:
                zu_2w = ZUd.at(tk - 2 * om, k)
                if tk - om < -1e-12 * h:
                    # y(t−ω) is still history (Assumption 4.1 (iv)): known to the controller
                    ek, vk, Ik = bound.implicit_update(tk, h, y_del - yref_d[k], I[k - 1], v_2w, e[k - 1])
                    yhat[k] = y_del
                else:
                    z0, slope = plant.top_response(k)         # z_k = z0 + slope v_k, exactly
                    ek, vk, Ik, yhat[k] = bound.measured_update(tk, h, z0, slope, zu_2w, I[k - 1], v_2w, e[k - 1])
            yk, zk, uk = plant.step(k, vk)
            if mode == "measured" and update != "explicit" and tk - om >= -1e-12 * h:
                # right-hand side of the §4 equation F_t(e) = R(t), z_k taken as measured data
                P = bound.p_hat(tk)
                R_paper[k] = (0.5 * ((1.0 + bound.q * bound.kappa) * zk + bound.q * P + zu_2w) - yref_d[k]
                              + (I[k - 1] - h * bound.beta * (P - v_2w)) / (1.0 + h * bound.alpha))
            e[k], I[k], Vd.a[k], Yd.a[k], z[k], u[k] = ek, Ik, vk, yk, zk, uk
            ZUd.a[k] = zk - bound.q * uk
            w[k] = y_del - yref_d[k] + Ik
            k_done = k
            if not np.isfinite(yk):
                raise FunnelViolation(f"closed loop diverged at t = {tk:.6g} (non-finite bit velocity)")
            if mode == "measured" and not abs(w[k]) < psi[k]:
                raise FunnelViolation(f"measured mode: the true corrected error left the funnel at t = {tk:.6g}: "
                                      f"|w| = {abs(w[k]):.6g} >= ψ(t-ω) = {psi[k]:.6g} (reconstruction defect "
                                      f"from F_d; increase k, bound {bound.error_bound:.3g})")
    except FunnelViolation as exc:
        m_ = k_done + 1
        exc.result = SimulationResult(t=t[:m_], y=Yd.a[:m_].copy(), z=z[:m_], u=u[:m_], e=e[:m_], w=w[:m_],
                                      psi=psi[:m_], v=Vd.a[:m_].copy(), I=I[:m_])
        exc.result.diagnostics = {"yref": np.asarray(ctrl.yref(t[:m_]), float) * np.ones(m_)}
        exc.time = float(t[min(k_done + 1, n)])
        raise
    res = SimulationResult(t=t, y=Yd.a.copy(), z=z, u=u, e=e, w=w, psi=psi, v=Vd.a.copy(), I=I)
    diag = {"y_delayed": np.array([Yd.at(tk - om, n + 1) for tk in t]),
            "yref": np.asarray(ctrl.yref(t), float) * np.ones_like(t)}
    if mode == "measured":
        diag["y_reconstructed"] = yhat
        diag["reconstruction_defect"] = diag["y_delayed"] - yhat
        diag["R_paper"] = R_paper
        diag["mu_paper"] = -bound.k * (0.5 * bound.q - hb)
    res.diagnostics = diag
    return res


# ----------------------------------------------------------------------------------------------
# ----------------------------------------------------------------------------------------------
class CharacteristicGridPlant(Plant):
    """Characteristics with distributed damping F_d: the invariants on the characteristic grid
    ξ_j = j c h (N = ω/h cells, h must divide ω) are shifted exactly by one node per step, and
    the damping is applied implicitly at the interior nodes (splitting, first order in h):
    w±_j ← w±_j − (h/ρ) F_d(ξ_j, v_j) with v_j = J_{(h/ρ)F_d}((w+_j + w−_j)/2) (one resolvent per
    node; the strain (w+ − w−)/(2c) is unchanged).  Top: w−(0) = z − (c/G)u with u = κz + v
    (exactly non-reflecting for κ = G/c); bit: implicit Euler for J y' ∈ −(ΓG/c)(y − w_in) − F_e(y).
    For F_d = 0 it agrees with the implicit-Euler characteristics scheme up to O(h) at jumps
    (it reads right limits where :class:`~drill.numerics.characteristics.CharacteristicsLoop` reads left limits).
    A :class:`drill.numerics.plant.Plant` of the closed loop (``solver="characteristics"`` with F_d != 0)."""

    name = "characteristics"

    def __init__(self, model, grid, *, impedance: float = 0.0):
        super().__init__(model, grid, impedance=impedance)
        mc = ModelConstants.of(model)
        h = grid.h
        delay = TimeGrid.delay_of(h, mc.omega)
        if not delay.exact:
            raise ValueError(f"solver='characteristics' with distributed friction needs dt dividing ω = "
                             f"{mc.omega:.6g} (characteristic grid ξ_j = j c dt); use dt = ω/m, got dt = {h:.6g}")
        N = delay.steps
        self.N, self.cells = N, N
        self.c, self.G, self.rho, self.ell = mc.c, mc.G, mc.rho, mc.length
        self.cG = mc.c / mc.G
        self.den = 1.0 + mc.c * self.kappa / mc.G
        self.a_imp = mc.Gamma * mc.G / mc.c
        self.J = mc.J
        self.law = model.bit_friction
        self._bit_res = self.law.scalar_resolver()      # the law's float resolvent
        xi = np.linspace(0.0, mc.length, N + 1)
        v0 = np.asarray(model.initial_velocity(xi), float)
        t0 = np.asarray(model.initial_strain(xi), float)
        self.wp = v0 + mc.c * t0
        self.wm = v0 - mc.c * t0
        fd = model.distributed_friction
        if hasattr(fd, "resolvent"):
            self._fd_uniform, self._fd_laws = fd, None
        else:
            self._fd_uniform, self._fd_laws = None, [model.distributed_friction_at(x) for x in xi[1:-1]]
        self.y0 = float(model.initial_bit_velocity)
        self.y = self.y0
        self._prep = None

    def _prepare(self, k: int):
        if self._prep is not None and self._prep[0] == k:
            return self._prep
        wp = np.empty_like(self.wp)
        wm = np.empty_like(self.wm)
        wp[:-1] = self.wp[1:]
        wm[1:] = self.wm[:-1]
        # interior damping, implicit: v = J_{(h/ρ)F_d}(v_pred)
        vp = 0.5 * (wp[1:-1] + wm[1:-1])
        lam = self.h / self.rho
        if self._fd_uniform is not None:
            vn = np.asarray(self._fd_uniform.resolvent(vp, lam), float)
        else:
            vn = np.array([x if law is None else float(law.resolvent(x, lam))
                           for x, law in zip(vp, self._fd_laws)])
        d = vp - vn
        wp[1:-1] -= d
        wm[1:-1] -= d
        self._prep = (k, wp, wm)
        return self._prep

    def top_response(self, k: int) -> tuple[float, float]:
        _, wp, _ = self._prepare(k)
        return wp[0] / self.den, -self.cG / self.den

    def start(self, v0: float) -> tuple[float, float, float]:
        z = (self.wp[0] - self.cG * v0) / self.den
        u = self.kappa * z + v0
        self.wm[0] = z - self.cG * u
        self.k = 0
        return self.y0, z, u

    def _step_impl(self, k: int, vk: float) -> tuple[float, float, float]:
        _, wp, wm = self._prepare(k)
        z = (wp[0] - self.cG * vk) / self.den
        u = self.kappa * z + vk
        wm[0] = z - self.cG * u
        w_in = wm[-1]
        a = self.J / self.h + self.a_imp
        x = (self.J / self.h * self.y + self.a_imp * w_in) / a
        y = self._bit_res(x, 1.0 / a)
        wp[-1] = 2.0 * y - w_in
        self.wp, self.wm, self.y = wp, wm, y
        self._prep = None
        return y, z, u


# ----------------------------------------------------------------------------------------------
from dataclasses import dataclass as _dataclass


@_dataclass
class FunnelCheck:
    """Funnel inequality of Theorem 4.1 (iii) evaluated on a closed-loop result.

    ``ratio_e`` = max |w(t)|/ψ(t−ω) with w = y(t−ω) − y_ref(t−ω) + I(t) as recorded;
    ``ratio_independent`` = max |y(t) − y_ref(t) + I(t+ω)|/ψ(t) over grid times with t + ω ≤ T,
    computed from the simulated y and I alone (not from e); ``held`` iff both are < 1.
    """

    ratio_e: float
    ratio_independent: float
    max_abs_e: float
    max_abs_v: float

    @property
    def held(self) -> bool:
        return bool(self.ratio_e < 1.0 and self.ratio_independent < 1.0)


def funnel_check(result: SimulationResult, psi: Callable, omega: float) -> FunnelCheck:
    """Check |w| < ψ on ``result`` (see :class:`FunnelCheck`); ``psi`` is the funnel function,
    ``omega`` the delay ℓ/c.  The independent form reads I(t+ω) by index shift (or linear
    interpolation when the step does not divide ω)."""
    t = result.t
    yref = result.diagnostics["yref"] if hasattr(result, "diagnostics") else None
    if yref is None:
        raise ValueError("funnel_check needs a closed-loop result of simulate_closed_loop")
    ratio_e = float(np.max(np.abs(result.w) / result.psi))
    mask = t + omega <= t[-1] + 1e-9 * (t[1] - t[0])
    tj = t[mask]
    I_shift = np.interp(tj + omega, t, result.I)
    w_ind = result.y[mask] - yref[mask] + I_shift
    ratio_i = float(np.max(np.abs(w_ind) / np.asarray(psi(tj), float))) if tj.size else 0.0
    return FunnelCheck(ratio_e, ratio_i, float(np.max(np.abs(result.e))), float(np.max(np.abs(result.v))))
