"""Exact solution of the uniform drill string by characteristics (paper §3.3, Thm 3.5, (3.12)).

For constant ρ, G and no distributed friction (F_d = 0) the Riemann invariants

    w± = v ± c s,        v = φ_t,  s = φ_ξ,  c² = G/ρ,

of the wave equation ρ φ_tt = G φ_ξξ are transported exactly:  w⁺_t = c w⁺_ξ (w⁺ travels
towards the top ξ = 0) and w⁻_t = −c w⁻_ξ (w⁻ travels towards the bit ξ = ℓ), each taking
ω = ℓ/c to cross the string.  In the sign convention of (1.1) (G φ_ξ(0,t) = u,
J φ_tt(ℓ) ∈ −ΓGφ_ξ(ℓ) − F_e(φ_t(ℓ)), F_e monotone increasing):

* top, s(0,t) = u/G:   z(t) = w⁺(0,t) − (c/G) u(t),    w⁻(0,t) = w⁺(0,t) − 2 (c/G) u(t);
  with a top-drive rotor (``model.top_inertia`` J_t > 0: J_t z' = G φ_ξ(0⁺) − u, the model of the
  PDE plant) G φ_ξ(0⁺) = (G/c)(w⁺(0,t) − z), solved with the rotor's implicit Euler step,
  z_k = (J_t/h z_{k−1} + (G/c) w⁺(0,t_k) − u_k)/(J_t/h + G/c), w⁻(0,t_k) = 2 z_k − w⁺(0,t_k),
  z_0 = v0(0); ½ J_t z² is stored energy (the top is then first order in h, both schemes);
* bit, v(ℓ,t) = y(t), w_in(t) := w⁻(ℓ,t) = w⁻(0, t−ω),  s(ℓ,t) = (y − w_in)/c:

      J y'(t) ∈ −(ΓG/c) (y(t) − w_in(t)) − F_e(y(t)),                                 (*)

  and the reflected invariant w⁺(ℓ,t) = 2 y(t) − w_in(t) arrives at the top at t + ω;
* initial data (strain τ0 = φ0', velocity v0, bit velocity y0) give, for 0 <= t < ω,
  w_in(t) = v0(ℓ − ct) − c τ0(ℓ − ct) and w⁺(0,t) = v0(ct) + c τ0(ct).

Eliminating the invariants with z and u gives the delay form of the bit dynamics, the
dimensional version of the paper's (3.12) in the convention of (1.1), for t >= ω:

    J y'(t) ∈ −(ΓG/c) ( y(t) − z(t−ω) + (c/G) u(t−ω) ) − F_e(y(t)).                 (3.12')

The paper's (3.12) writes ``+F_e`` (its F_e is the negative of ours, §5) and ``c u`` for
``(c/G) u`` (its u is φ_ξ(0,t), i.e. G = 1).

Contents
--------
* :class:`CharacteristicsLoop` -- the solver step by step (for closed loops): it exposes the
  invariant arriving at the top, w⁺(0, t_k), and at the bit, w_in(t_k), *before* the torque
  u(t_k) has to be chosen.
* :func:`simulate` -- open loop, returns a :class:`drill.result.SimulationResult`.
* :func:`dalembert` -- the d'Alembert formula (3.6) of Thm 3.5 by quadrature (for checking).
* :func:`delay_residual` -- the residual of (3.12') on any computed solution (for checking,
  e.g. of the PDE solver).

Time discretisation of (*)
--------------------------
Uniform steps h = dt, t_k = k h.  The default scheme ``"midpoint"`` is the implicit midpoint
rule on the linear part with F_e evaluated implicitly at the midpoint, one resolvent per step:

    m = (I + λ F_e)⁻¹( λ (2J/h y_{k−1} + (ΓG/c)(w_in(t_{k−1}) + w_in(t_k))/2) ),
    λ = 1/(2J/h + ΓG/c),     y_k = 2m − y_{k−1}.

It is second order while the bit slides.  At a point where F_e is set-valued (the bit sticks
exactly, e.g. Coulomb at v = 0) the midpoint step would reflect y to −y; therefore each step
also computes the implicit Euler candidate

    y_E = (I + λ_E F_e)⁻¹( λ_E (J/h y_{k−1} + (ΓG/c) w_in(t_k)) ),   λ_E = 1/(J/h + ΓG/c),

and uses it whenever y_E or m lies where F_e is set-valued.  Such a step (and a midpoint step
whose end crosses a known set-valued point of F_e, e.g. the reversal of a sliding bit
through v = 0) is then refined by *event location*: the time τ at which y reaches the
set-valued point p is found from the midpoint rule on the branch between y_{k−1} and p (a
quadratic in τ), and the rest of the step, h − τ, restarts from p with the same pair of
candidates.  So the bit sticks at exactly zero velocity (no creep), and stick, slip and
reversal events cost O(h³) or at worst O(h²) locally.  Jumps of the data (u(0) != Gτ0(0),
y0 != v0(ℓ)) travel along characteristics and reach the ends at multiples of ω; the history
stores left and right limits at every sample so that each step integrates the invariant on
the correct side of such a jump.  Measured global orders (tests): 2.0 against an
independent delay-equation reference (linear law), 2.0 on the issue's Coulomb case, 2.1 through
repeated stick-slip with a torque jump at t = 0; the issue's case with 20 000 steps
(dt = 5e-4) is accurate to 9e-8 in sup_t |y| and takes about 0.04 s.
``scheme="euler"`` is implicit Euler throughout (order 1), for comparison.

Delays: when dt divides ω (ω/dt an integer up to 1e-9) the delayed invariants are read from
the stored history exactly; otherwise they are interpolated linearly between the two
neighbouring samples.  That keeps second order for the bit velocity y (measured 1.9), with an
error constant that depends on the fractional part of ω/dt; z may carry an O(h) error at
isolated samples near kinks of the history.  dt <= ω is required.  Jumps of rough (L²)
initial data that do not fall on samples are integrated as if linear over one step, so
solutions from such data converge at first order.

Non-monotone bit laws (``monotone = False`` with defect γ, F_e + γI monotone) run while both
resolvents are single-valued, i.e. under the step condition J/dt + ΓG/c > γ (a ValueError
naming dt and γ otherwise).
"""
from __future__ import annotations

import math
from typing import Callable, Mapping

import numpy as np

from drill.model.drill_string import DrillString
from drill.numerics.plant import Plant, Record
from drill.result import EnergyBalance, SimulationResult, sticking_intervals
from drill.numerics.timegrid import TimeGrid
from drill.numerics.uniform import DelayResidual, dalembert, delay_residual, initial_functions, uniform_parameters

__all__ = ["CharacteristicsLoop", "CharacteristicsPlant", "simulate", "dalembert", "delay_residual",
           "DelayResidual", "SCHEMES"]

SCHEMES = ("midpoint", "euler")


def _smallest_root(a2: float, a1: float, a0: float, hmax: float) -> float | None:
    """Smallest root of a2 τ² + a1 τ + a0 in (0, hmax], or None."""
    roots = []
    if abs(a2) * hmax <= 1e-14 * (abs(a1) + abs(a0) / hmax):
        if a1 != 0.0:
            roots = [-a0 / a1]
    else:
        disc = a1 * a1 - 4.0 * a2 * a0
        if disc < 0.0:
            return None
        sq = math.sqrt(disc)
        qq = -0.5 * (a1 + math.copysign(sq, a1))
        if qq != 0.0:
            roots = [qq / a2, a0 / qq]
        else:
            roots = [-a1 / (2.0 * a2)]
    good = [r for r in roots if 0.0 < r <= hmax * (1.0 + 1e-12)]
    return min(min(good), hmax) if good else None


#: the solver stores the initial data at every sample t_k < ω (python lists, ~0.1 s per 1e6)
MAX_DELAY_SAMPLES = 1_000_000


# ----------------------------------------------------------------------------------------------
# the step-by-step solver
# ----------------------------------------------------------------------------------------------
class CharacteristicsLoop:
    """The exact characteristics solution of the uniform drill string, one sample at a time.

    Samples are taken at t_k = k·dt, k = 0, 1, 2, ...  Before sample k is computed, the two
    invariants that arrive at the ends at t_k are already determined by the past (dt <= ω):

    * :meth:`arriving_at_top` -- w⁺(0, t_k), the invariant reflected by the bit at t_k − ω;
    * :meth:`arriving_at_bit` -- w_in(t_k) = w⁻(ℓ, t_k), which left the top at t_k − ω.

    :meth:`step` ``(u)`` then takes the torque u(t_k) and computes z(t_k) = w⁺(0,t_k) − (c/G) u,
    w⁻(0, t_k) = w⁺(0,t_k) − 2(c/G) u, and the bit velocity y(t_k) from the inclusion
    J y' ∈ −(ΓG/c)(y − w_in) − F_e(y) (scheme as in the module docstring; the first call,
    k = 0, only sets y(0) = y0).

    Closed loop: a controller of the form u(t) = κ z(t) + v(t) with z = w⁺(0,t) − (c/G) u has
    the algebraic-loop solution ``u = (κ * loop.arriving_at_top() + v) / (1 + κ c/G)``, exactly;
    for κ = G/c (:attr:`impedance`) the top is non-reflecting and the bit sees
    w_in(t) = −(c/G) v(t − ω), i.e. J y' ∈ −(ΓG/c) y − Γ v(t−ω) − F_e(y).

    The history is available as arrays (:attr:`t`, :attr:`y`, :attr:`z`, :attr:`u`,
    :attr:`w_top` = w⁺(0,·), :attr:`w_in`); :meth:`result` packs it into a
    :class:`~drill.result.SimulationResult` with the energy balance.

    Parameters
    ----------
    model: a uniform :class:`~drill.model.drill_string.DrillString` without distributed friction.
    dt: step size, 0 < dt <= ω = ℓ/c.
    initial: None (the model's initial data) or a mapping with keys ``strain`` (τ0 = φ0'),
        ``velocity`` (v0), ``bit_velocity`` (y0), floats or vectorised callables of ξ.
    scheme: ``"midpoint"`` (default, second order, exact sticking) or ``"euler"``.
    """

    def __init__(self, model: DrillString, dt: float, *, initial: Mapping | None = None,
                 scheme: str = "midpoint"):
        rho, G = uniform_parameters(model, rotor=True)
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        # the step against the delay (h <= ω; exact index shifts iff ω/h is an integer; at most
        # MAX_DELAY_SAMPLES samples of the initial data are traced back): drill.numerics.timegrid
        delay = TimeGrid.delay_of(dt, model.delay, max_samples=MAX_DELAY_SAMPLES)
        h = delay.h
        self.model, self.dt, self.scheme = model, h, scheme
        self.rho, self.G = rho, G
        self.c = model.wave_speed
        self.omega = model.delay
        self.impedance = model.impedance
        J, Gam = model.bit_inertia, model.Gamma
        self.J, self.Gamma = J, Gam
        self.a = Gam * G / self.c                      # ΓG/c
        self._cG = self.c / G                          # c/G
        gamma = float(model.bit_gamma)
        if gamma > 0 and not (J / h + self.a > gamma):
            raise ValueError(f"dt = {h:g} violates the step condition J/dt + ΓG/c > γ = {gamma:g} of the "
                             f"non-monotone bit friction (J/dt + ΓG/c = {J / h + self.a:g}); "
                             f"use dt < {J / max(gamma - self.a, 1e-300):g}")
        # the bit law's own float kernels (its hooks): resolvent, set-valued points, minimal section
        law = model.bit_friction
        self._res = law.scalar_resolver()
        self._points = tuple(float(q) for q in law.multivalued_points())
        self._mv = self._points.__contains__          # F_e(v) is an interval exactly there
        self._fmin = lambda v: float(law.minimal_section(v))

        # delays: exact index shift if dt divides ω
        q = delay.ratio
        D = round(q)
        self.delay_exact = delay.exact
        self._q = float(D) if self.delay_exact else q
        self._D = int(D) if self.delay_exact else None
        kdata = int(D) if self.delay_exact else int(math.floor(q)) + 1   # samples with t_k < ω

        # initial data traced back along characteristics, at the sample times t_k < ω
        tau0, v0, y0 = initial_functions(model, initial)
        self._tau0, self._v0, self.y0 = tau0, v0, float(y0)
        tk = np.arange(kdata) * h
        ell, c = model.length, self.c
        xb = np.clip(ell - c * tk, 0.0, ell)           # w⁻ at t = 0 reaching the bit at t_k
        xt = np.clip(c * tk, 0.0, ell)                 # w⁺ at t = 0 reaching the top at t_k
        win0 = np.asarray(v0(xb), float) - c * np.asarray(tau0(xb), float)
        wtop0 = np.asarray(v0(xt), float) + c * np.asarray(tau0(xt), float)
        if not (np.all(np.isfinite(win0)) and np.all(np.isfinite(wtop0))):
            raise ValueError("initial strain and velocity must be finite on [0, ℓ]")
        self._win_data = [float(x) for x in win0]
        self._wtop_data = [float(x) for x in wtop0]
        # one-sided limits at s -> 0⁻ of the invariants leaving the top / the bit (data at ξ = 0, ℓ)
        e0, el = np.array([0.0]), np.array([ell])
        self._wm_before = float(v0(e0)[0] - c * tau0(e0)[0])
        self._wp_before = float(v0(el)[0] + c * tau0(el)[0])
        self._kdata = kdata
        # the top-drive rotor J_t z' = G φ_ξ(0⁺) − u (implicit Euler; module docstring), z_0 = v0(0)
        self.Jt = float(model.top_inertia)
        self._Jt_h = self.Jt / h
        self._z_data = float(v0(e0)[0])

        # history (python lists: fast scalar access in the time loop)
        self._u: list[float] = []
        self._z: list[float] = []
        self._y: list[float] = []
        # invariants at the samples: right limits (the values at t_k) and left limits (t_k⁻);
        # they differ where a jump of the data (e.g. u(0) != Gτ0(0), y0 != v0(ℓ)) passes.
        self._win: list[float] = []     # w_in(t_k) = w⁻(ℓ, t_k)
        self._wtop: list[float] = []    # w⁺(0, t_k)
        self._wm: list[float] = []      # w⁻(0, t_k), leaving the top
        self._wp: list[float] = []      # w⁺(ℓ, t_k) = 2y − w_in, leaving the bit
        self._winL: list[float] = []
        self._zL: list[float] = []
        self._wtopL: list[float] = []
        self._wmL: list[float] = []
        self._wpL: list[float] = []
        self._pow: list[float] = []     # y·f at the selection point of the step ending at t_k
        self._method: list[int] = []    # 0: initial, 1: midpoint, 2: implicit Euler, 3: event

    # -- invariants known from the past ---------------------------------------------------------
    @property
    def k(self) -> int:
        """Index of the next sample to be computed."""
        return len(self._y)

    @property
    def next_time(self) -> float:
        """t_k of the next sample."""
        return self.k * self.dt

    def _delayed(self, histL: list[float], histR: list[float], data: list[float], k: int) -> tuple[float, float]:
        """(left limit, value) at t_k of a history delayed by ω."""
        if k < self._kdata:
            d = data[k]
            return d, d
        if self._D is not None:
            j = k - self._D
            return histL[j], histR[j]
        p = k - self._q
        i = int(p)
        th = p - i
        v = (1.0 - th) * histR[i] + th * histL[i + 1]
        return v, v

    def arriving_at_top(self) -> float:
        """w⁺(0, t_k) for the next sample k: known before u(t_k) is chosen."""
        return self._delayed(self._wpL, self._wp, self._wtop_data, self.k)[1]

    def arriving_at_bit(self) -> float:
        """w_in(t_k) = w⁻(ℓ, t_k) for the next sample k: known before u(t_k) is chosen."""
        return self._delayed(self._wmL, self._wm, self._win_data, self.k)[1]

    # -- one sample --------------------------------------------------------------------------------
    def _hybrid(self, y0: float, w0: float, w1: float, h: float):
        """Midpoint step with the implicit Euler fallback, step size h, no event location.

        Returns (y1, work, method, p): work = ∫ y f dt over the step (quadrature of the
        scheme), method 1 (midpoint) or 2 (implicit Euler), and p = a point where F_e is
        set-valued that the step ran into (y_E or m landing on it), else None.
        """
        J, a = self.J, self.a
        lamE = 1.0 / (J / h + a)
        xE = lamE * (J / h * y0 + a * w1)
        yE = self._res(xE, lamE)
        if self.scheme == "euler":
            return yE, h * yE * (xE - yE) / lamE, 2, None
        if self._mv(yE):
            return yE, h * yE * (xE - yE) / lamE, 2, yE
        lamM = 1.0 / (2.0 * J / h + a)
        xM = lamM * (2.0 * J / h * y0 + 0.5 * a * (w0 + w1))
        m = self._res(xM, lamM)
        if self._mv(m):
            return yE, h * yE * (xE - yE) / lamE, 2, m
        return 2.0 * m - y0, h * m * (xM - m) / lamM, 1, None

    def _bit_step(self, y0: float, w0: float, w1: float) -> tuple[float, float, int]:
        """One step of J y' ∈ −a(y − w) − F_e(y) from (t_{k−1}, y0) with w linear from w0 to w1.

        If the step runs into a point p where F_e is set-valued (y_E or the midpoint stage lands
        on p, or y crosses one of the known set-valued points of F_e), the time τ at which y
        reaches p is located (midpoint rule on the branch between y0 and p, a quadratic in τ),
        and the rest of the step restarts from p: the bit then sticks exactly if the remaining
        implicit Euler step says so, or leaves p on the correct branch.  Returns
        (y1, work = ∫ y f dt, method: 1 midpoint, 2 implicit Euler, 3 located event).
        """
        h = self.dt
        y1, work, meth, p = self._hybrid(y0, w0, w1, h)
        if meth == 2 and p is None or self._mv(y0):
            return y1, work, meth
        if p is None:
            for q in self._points:
                if (y0 - q) * (y1 - q) < 0.0:
                    p = q
                    break
            else:
                return y1, work, meth
        # locate the time y reaches p: J (p − y0) = τ (A + B τ) with the midpoint stage m
        J, a = self.J, self.a
        mid = 0.5 * (y0 + p)
        A = a * (w0 - mid) - self._fmin(mid)
        B = a * (w1 - w0) / (2.0 * h)
        C = J * (p - y0)
        tau = _smallest_root(B, A, -C, h)
        if tau is None:
            if (y0 - p) * (y1 - p) < 0.0:      # the step crosses p although the estimate does not:
                tau = h                        # land on p at t_k
            else:
                return y1, work, meth
        work = tau * mid * self._fmin(mid)
        r = h - tau
        if r <= 1e-12 * h:
            return p, work, 3
        wt = w0 + (tau / h) * (w1 - w0)
        y1, work2, _, _ = self._hybrid(p, wt, w1, r)
        return y1, work + work2, 3

    def step(self, u: float) -> tuple[float, float]:
        """Take the torque u(t_k) of the next sample k; return (y(t_k), z(t_k))."""
        u = float(u)
        if not math.isfinite(u):
            raise ValueError(f"torque u(t) must be finite, got u={u} at t={self.next_time:g}")
        k = self.k
        wtopL, wtop = self._delayed(self._wpL, self._wp, self._wtop_data, k)
        winL, win = self._delayed(self._wmL, self._wm, self._win_data, k)
        if self.Jt:
            # rotor: σ(0⁺) = (G/c)(w⁺(0) − z), J_t (z − z_{k−1})/h = σ(0⁺) − u (implicit Euler);
            # z is continuous (no jump passes the rotor), w⁻(0) = 2z − w⁺(0) on both sides
            Zt = self.impedance
            z = self._z_data if k == 0 else (self._Jt_h * self._z[-1] + Zt * wtop - u) / (self._Jt_h + Zt)
            zL, wm, wmL = z, 2.0 * z - wtop, 2.0 * z - wtopL
        else:
            z = wtop - self._cG * u
            two_cG_u = 2.0 * self._cG * u
            zL, wm, wmL = wtopL - self._cG * u, wtop - two_cG_u, wtopL - two_cG_u
        if k == 0:
            y, p, meth = self.y0, 0.0, 0
            wmL, wpL = self._wm_before, self._wp_before
        else:
            y, work, meth = self._bit_step(self._y[-1], self._win[-1], winL)
            p = work / self.dt
            wpL = 2.0 * y - winL
        self._u.append(u)
        self._z.append(z)
        self._y.append(y)
        self._win.append(win)
        self._wtop.append(wtop)
        self._wm.append(wm)
        self._wp.append(2.0 * y - win)
        self._winL.append(winL)
        self._zL.append(zL)
        self._wtopL.append(wtopL)
        self._wmL.append(wmL)
        self._wpL.append(wpL)
        self._pow.append(p)
        self._method.append(meth)
        return y, z

    # -- history ---------------------------------------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        """The sample times t_k = k dt so far."""
        return np.arange(self.k) * self.dt

    @property
    def y(self) -> np.ndarray:
        """The bit velocities y(t_k) so far."""
        return np.array(self._y)

    @property
    def z(self) -> np.ndarray:
        """The top velocities z(t_k) so far."""
        return np.array(self._z)

    @property
    def u(self) -> np.ndarray:
        """The top torques u(t_k) = G φ_ξ(0, t_k) so far."""
        return np.array(self._u)

    @property
    def w_top(self) -> np.ndarray:
        """w⁺(0, t_k), the invariant that arrived at the top."""
        return np.array(self._wtop)

    @property
    def w_in(self) -> np.ndarray:
        """w_in(t_k) = w⁻(ℓ, t_k), the invariant that arrived at the bit."""
        return np.array(self._win)

    def _invariant_histories(self) -> tuple[np.ndarray, ...]:
        """(w⁻ leaving the top, w⁺ leaving the bit) on the data times s_k = t_k − ω < 0 and the
        samples, right and left limits, and y: everything that determines the state x(t_k)."""
        wd, pd = np.array(self._win_data), np.array(self._wtop_data)
        return (np.concatenate([wd, self._wm]), np.concatenate([wd, self._wmL]),
                np.concatenate([pd, self._wp]), np.concatenate([pd, self._wpL]), np.array(self._y),
                np.array(self._z))

    def _half_norm_squared(self, hist) -> np.ndarray:
        """½‖x(t_k)‖²_X (norm (3.3), + ½ J_t z² with a rotor) from invariant histories, for every sample k."""
        wmR, wmL, wpR, wpL, y, z = hist
        n, h, kd = self.k, self.dt, self._kdata
        S = np.concatenate([np.arange(kd) * h - self.omega, np.arange(n) * h])
        gR = wmR * wmR + wpR * wpR
        gL = wmL * wmL + wpL * wpL
        dS = np.diff(S)
        C = np.concatenate([[0.0], np.cumsum(0.5 * dS * (gR[:-1] + gL[1:]))])
        lower = np.arange(n) * h - self.omega
        i = np.clip(np.searchsorted(S, lower, side="right") - 1, 0, S.size - 2)
        th = np.clip((lower - S[i]) / dS[i], 0.0, 1.0)
        C_low = C[i] + dS[i] * (th * gR[i] + 0.5 * th * th * (gL[i + 1] - gR[i]))
        return (self.rho * self.c / 4.0 * (C[kd:] - C_low) + self.J * y * y / (2.0 * self.Gamma)
                + 0.5 * self.Jt * z * z)

    def distance(self, other: "CharacteristicsLoop") -> np.ndarray:
        """‖x(t_k) − x'(t_k)‖_X (norm (3.3)) between this solution and ``other`` (same model
        coefficients and step, equally many samples), computed from the invariant histories.
        For a maximal monotone F_e two generalised solutions driven by the same torque do not
        move apart (the evolution is a contraction, the uniqueness argument behind Thm 3.4)."""
        if not isinstance(other, CharacteristicsLoop):
            raise ValueError(f"other must be a CharacteristicsLoop, got {type(other).__name__}")
        if other.k != self.k or other.dt != self.dt or other._kdata != self._kdata or \
                (other.rho, other.G, other.J, other.Gamma, other.model.length, other.Jt) != \
                (self.rho, self.G, self.J, self.Gamma, self.model.length, self.Jt):
            raise ValueError("other must have the same coefficients, step dt and number of samples")
        diff = tuple(a - b for a, b in zip(self._invariant_histories(), other._invariant_histories()))
        return np.sqrt(np.maximum(2.0 * self._half_norm_squared(diff), 0.0))

    def energy(self) -> EnergyBalance:
        """Energy balance of the computed samples.

        stored(t) = ½‖x(t)‖² (norm (3.3)) = (ρ/4)∫_0^ℓ (w⁺² + w⁻²) dξ + J y²/(2Γ)
                  = (ρc/4) ∫_{t−ω}^{t} (w⁻(0,s)² + w⁺(ℓ,s)²) ds + J y(t)²/(2Γ),
        evaluated from the transported invariants (trapezoidal rule; the part with s < 0 from
        the initial data).  supplied = −∫ u z dt (trapezoidal), dissipated_friction =
        Γ⁻¹ ∫ y f dt with the friction selected by each step.  The exact solution satisfies
        d/dt stored = −u z − Γ⁻¹ y f, so numerical_dissipation (the remainder) measures the
        time-discretisation error only.
        """
        n, h = self.k, self.dt
        if n == 0:
            raise ValueError("energy: no samples computed yet")
        stored = self._half_norm_squared(self._invariant_histories())
        uz = np.array(self._u) * np.array(self._z)
        uzL = np.array(self._u) * np.array(self._zL)
        supplied = np.concatenate([[0.0], np.cumsum(-0.5 * h * (uz[:-1] + uzL[1:]))])
        diss = np.cumsum(h * np.array(self._pow)) / self.Gamma
        numerical = supplied - diss - (stored - stored[0])
        return EnergyBalance(stored=stored, supplied=supplied, dissipated_friction=diss,
                             numerical_dissipation=numerical)

    def result(self, stick_tol: float = 1e-12, **params) -> SimulationResult:
        """The samples so far as a :class:`SimulationResult` (same fields as the PDE solver)."""
        t, y = self.t, self.y
        p = dict(self.model.parameters())
        p.update(solver="characteristics", scheme=self.scheme, dt=self.dt, T=float(t[-1]) if t.size else 0.0,
                 omega=self.omega, delay_exact=self.delay_exact, wave_speed=self.c,
                 impedance=self.impedance, initial_bit_velocity=self.y0,
                 implicit_euler_steps=int(sum(1 for m in self._method if m == 2)),
                 located_events=int(sum(1 for m in self._method if m == 3)))
        p.update(params)
        return SimulationResult(t=t, y=y, z=self.z, u=self.u, energy=self.energy(),
                                sticking_intervals=sticking_intervals(t, y, stick_tol), stick_tol=stick_tol,
                                params=p)


# ----------------------------------------------------------------------------------------------
# open loop
# ----------------------------------------------------------------------------------------------
def simulate(model: DrillString, torque: Callable[[float], float] | float | np.ndarray | None = None, T: float = 10.0,
             dt: float = 1e-3, initial: Mapping | None = None, scheme: str | None = None,
             stick_tol: float = 1e-12, progress: bool | None = None) -> SimulationResult:
    """Open-loop simulation of the uniform drill string (1.1) by characteristics (Thm 3.5): an alias
    of ``drill.simulate(model, torque, T=T, dt=dt, solver="characteristics", ...)`` (the one run
    pipeline, :mod:`drill.numerics.pipeline`: the same inputs, checks and result).

    Solves the bit inclusion J y' ∈ −(ΓG/c)(y − w_in(t)) − F_e(y) with the exactly transported
    invariant w_in (module docstring), for any scalar maximal monotone F_e (through its
    resolvent; exact sticking), non-monotone laws under J/dt + ΓG/c > γ, any torque input.

    Parameters
    ----------
    model: uniform :class:`~drill.model.drill_string.DrillString` (with distributed friction the
        characteristic-grid plant :class:`drill.numerics.layered.CharacteristicGridPlant`, dt = ω/m).
    torque: u(t) = G φ_ξ(0,t): a callable of t (called once per sample with a float), a number,
        an array of n + 1 samples (n = ceil(T/dt)), or None (zero).
    T: final time.
    dt: maximal step: the samples are t_k = k T/n, n = ceil(T/dt), as in ``drill.simulate``;
        the step must be <= ω = ℓ/c; exact delays when ω/step is an integer, else linear
        interpolation.
    initial: None (the model's data) or a mapping {strain, velocity, bit_velocity}.
    scheme: ``"midpoint"`` (default: second order, exact sticking) or ``"euler"`` (implicit Euler).
    progress: the bar over the steps, as ``drill.simulate``'s (:mod:`drill.numerics.progress`).

    Returns a :class:`~drill.result.SimulationResult` with t, y, z, u, the energy balance
    (:meth:`CharacteristicsLoop.energy`), sticking intervals (|y| <= stick_tol) and params.
    """
    from drill.numerics.pipeline import run

    return run(model, torque, T=T, dt=dt, solver="characteristics", initial=initial, scheme=scheme,
               stick_tol=stick_tol, progress=progress)


class CharacteristicsPlant(Plant):
    """The exact characteristics solver :class:`CharacteristicsLoop` (uniform string, F_d = 0) as
    a :class:`drill.numerics.plant.Plant`: the top condition u = κ z + v with z = w⁺(0,t) − (c/G)u is
    solved exactly, z_k = (w⁺(0,t_k) − (c/G) v_k)/(1 + cκ/G) (:meth:`top_response`); κ = 0 is the
    open loop, κ = G/c the exactly non-reflecting top.  Options: ``scheme`` ("midpoint" |
    "euler", at the bit) and ``initial`` (as :class:`CharacteristicsLoop`)."""

    name = "characteristics"
    options = ("scheme", "initial")
    with_distributed_friction = "drill.numerics.layered:CharacteristicGridPlant"   # the plant for F_d != 0
    bytes_per_step = 1000   # its histories: 590-630 B/step measured (tracemalloc, 2e4-8e4 steps; 460-510 in closed loop)

    @classmethod
    def size(cls, model, h: float, options: dict, *, closed_loop: bool = False) -> int:
        """Before allocation: a uniform string and the step against ω (h <= ω, at most
        MAX_DELAY_SAMPLES samples of the data); the budget's cells are ω/h."""
        uniform_parameters(model, rotor=True)
        TimeGrid.delay_of(h, model.delay, max_samples=MAX_DELAY_SAMPLES)
        return super().size(model, h, options, closed_loop=closed_loop)

    def __init__(self, model, grid: TimeGrid, *, impedance: float = 0.0, scheme: str = "midpoint",
                 initial: Mapping | None = None):
        super().__init__(model, grid, impedance=impedance)
        self.loop = CharacteristicsLoop(model, grid.h, initial=initial, scheme=scheme)
        self.cG = self.loop.c / self.loop.G
        self.den = 1.0 + self.loop.c * self.kappa / self.loop.G

    def top_response(self, k: int | None = None) -> tuple[float, float]:
        """(z0, s) with z_k = z0 + s v_k (exact); with a rotor z_k = (J_t/h z_{k−1} + (G/c) w⁺(0) − v_k)
        /(J_t/h + G/c + κ), z_0 = v0(0)."""
        loop = self.loop
        if loop.Jt:
            if loop.k == 0:
                return loop._z_data, 0.0
            den = loop._Jt_h + loop.impedance + self.kappa
            return (loop._Jt_h * loop._z[-1] + loop.impedance * loop.arriving_at_top()) / den, -1.0 / den
        return loop.arriving_at_top() / self.den, -self.cG / self.den

    def _advance(self, v: float) -> tuple[float, float, float]:
        z0, s = self.top_response()
        z = z0 + s * v
        u = self.kappa * z + v
        y, _ = self.loop.step(u)
        return y, z, u

    def start(self, v0: float) -> tuple[float, float, float]:
        out = self._advance(v0)
        self.k = 0
        return out

    def _step_impl(self, k: int, v: float) -> tuple[float, float, float]:
        return self._advance(v)

    def run(self, u_fn, rec: Record) -> int:
        """The open loop, chunk by chunk (:meth:`drill.numerics.plant.Record.chunks`: the bar moves after each)."""
        t, adv = rec.t, self._advance
        y, z, u = rec.y, rec.z, rec.u
        for a, b in rec.chunks():
            for k in range(a, b):
                y[k], z[k], u[k] = adv(float(u_fn(t[k])))
            self.k = b - 1
        return 0

    def energy_balance(self, rec: Record) -> EnergyBalance:
        return self.loop.energy()

    def params(self) -> dict:
        L = self.loop
        return {"scheme": L.scheme, "delay_exact": L.delay_exact, "omega": L.omega, "wave_speed": L.c,
                "impedance": L.impedance, "initial_bit_velocity": L.y0,
                "implicit_euler_steps": L._method.count(2), "located_events": L._method.count(3)}

