"""The funnel controller (FC) of §4 (paper eq. (4.1)) and the checks of Theorem 4.1.

(FC), with ω = ℓ/c the wave travel time:

    e(t) = (y(t−ω) − y_ref(t−ω) + I(t)) / ψ(t−ω),
    v(t) = k e/(1−e²) + (v̂ − k e(0)/(1−e(0)²)) p(t),
    İ(t) = −α I(t) − β (v(t) − v(t−2ω)),        I(t) = 0 for t ≤ 0,  v = v̂ on [−2ω, 0],
    u(t) = κ z(t) + v(t).

Gain forms
----------
With the sign convention of (1.1) (G φ_ξ(0,t) = u) and Riemann invariants w± = v ± c φ_ξ
(w+ travels up, w− down), the top feedback u = κ z + v makes the top non-reflecting iff
κ = G/c = √(Gρ) (the impedance); then w−(0,t) = −(c/G) v(t) and, for F_d = 0,

    J y' = −(ΓG/c) y − Γ v(t−ω) − F_e(y),

so d/dt[y(t−ω) + I(t)] loses the term v(t−2ω) iff β = Γ/J and becomes −α(y(t−ω)+I) − βv −
F_e/J iff α = GΓ/(cJ).  ``gains="dimensional"`` (default) uses κ = G/c, α* = GΓ/(cJ),
β* = Γ/J and reconstructs y(t−ω) with the factor c/G; ``gains="paper"`` uses the formulas as
printed in (FC) and Theorem 4.1 -- κ = 1/c, α* = GΓ/(cJ), β* = GΓ/J, factor c -- which are
the G = 1 case of the former.  α, β default to α*, β*; other values are accepted with a
warning naming Theorem 4.1 (the paper itself uses α = β = 1.2 for ℓ = 10).

Sign of the I equation: (FC) prints İ = −αI − β(v(t) − v(t−2ω)); the closed-loop display
(4.3) prints +β.  The derivation above (and the proof of Thm 4.1, step 4) needs −β: we use (FC).

Time discretisation: implicit
-----------------------------
On a grid t_k = k h the I equation is discretised by implicit Euler,
I_k = (I_{k−1} − hβ(v_k − v(t_k−2ω)))/(1 + hα), and e_k is solved *together* with v_k:

    ψ_k e_k + μ e_k/(1−e_k²) = R_k,   μ = hβk/(1+hα),
    R_k = y(t_k−ω) − y_ref(t_k−ω) + (I_{k−1} − hβ(p̂(t_k) − v(t_k−2ω)))/(1+hα),

i.e. e_k = J_{λB}(R_k/ψ_k) is the resolvent of the maximal monotone barrier
B(e) = e/(1−e²) (domain (−1, 1), the derivative of −½log(1−e²)) with λ = μ/ψ_k.  Hence
|e_k| < 1 for every step size.  ``update="explicit"`` (e_k from I_{k−1}, explicit Euler for I)
is offered only as the documented comparison that leaves the funnel for coarse steps.

Measured mode
-------------
The controller sees z and its own inputs only.  From the invariants (F_d = 0, exactly)
y(t−ω) = ½(z(t) + q u(t) + z(t−2ω) − q u(t−2ω)), q = c/G (dimensional) or c (paper).
Inserting v(t) gives the §4 equation F_t(e) = R(t) with
F_t(e) = ψ(t−ω) e − (qk/2) e/(1−e²) (plus the implicit-I term above); F_t is strictly
decreasing on (−1, 1) when k > 2‖ψ‖∞/q (= 2G‖ψ‖∞/c, paper 2‖ψ‖∞/c; ‖ψ‖∞ over [−ω, ∞)),
which :meth:`FunnelController.bind` checks.  With F_d ≠ 0 the reconstruction carries
|Δ| ≤ 2ωF_dmax/ρ (paper, ρ = 1; the invariants give the sharper ωF_dmax/ρ) and
|e − ẽ| ≤ 2ωF_dmax/(ρ(qk/2 − ‖ψ‖∞)), ẽ the root of F_t(ẽ) = R(t) + Δ(t) for the same z(t).
Note that the true normalised error of the loop is w/ψ = e + Δ/ψ (not ẽ): large k shrinks the
bound on |e − ẽ| but not Δ, so with damping the true w can leave the funnel once
ψ ≲ ωF_dmax/ρ (measured for Table 1 with k = 50: at t = 6).  The closed loop runs measured mode
on the (exactly transparent) characteristics solver; see :mod:`drill.control.closed_loop`.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Callable, Optional, Union

import numpy as np

from monotone.errors import ConvergenceError
from monotone.roots import scalar_root

from drill.errors import FunnelAssumptionError, FunnelViolation
from drill.model.drill_string import finite_number
from monotone.numbers import real_array
from drill.numerics.timegrid import TimeGrid

__all__ = ["Funnel", "FunnelController", "BoundFunnel", "FunnelViolation", "bump_unit", "bump_paper",
           "solve_error_equation", "FUNNEL_EDGE"]

#: |e_k| within this distance of 1 is treated as leaving the funnel (v blowing up).
FUNNEL_EDGE = 1e-12


# ----------------------------------------------------------------------------------------------
# funnel functions ψ ∈ Ψ
# ----------------------------------------------------------------------------------------------
def _finite(name: str, x) -> float:
    return finite_number(name, x)


def delay_time_grid(T: float, dt: float, omega: float) -> tuple[int, float, bool]:
    """The closed loop's time grid: (n, h, exact_delay) with n = ceil(T/dt) steps of size
    h = T/n ≤ dt; h ≤ ω is required (the delayed values y(t−ω), v(t−2ω) lie in the past of the
    step) and exact_delay says whether ω/h is an integer (to 1e-9).  Raises ValueError naming dt.
    The validation is :class:`drill.numerics.timegrid.TimeGrid`'s."""
    g = TimeGrid(T, dt, omega=omega, dt_above_T="one step")
    return g.n, g.h, g.exact_delay


class Funnel:
    """A funnel boundary ψ ∈ Ψ = {ψ ∈ W^{1,∞}([−ω, ∞)) : inf_{t≥−ω} ψ(t) > 0} (§4).

    ``Funnel(a, b, d)`` is ψ(t) = a e^{−bt} + d with a ≥ 0, b ≥ 0, d > 0 (the paper's choice,
    §1.1 and Table 1: a = 8, b = 1, d = 0.1); its inf, sup and Lipschitz constant on [−ω, ∞)
    are exact: d, a e^{bω} + d, ab e^{bω}.  Note ψ is evaluated on [−ω, ∞): e(t) uses ψ(t−ω).
    User functions: :meth:`from_callable`.
    """

    def __init__(self, a: float, b: float, d: float):
        a, b, d = _finite("Funnel a", a), _finite("Funnel b", b), _finite("Funnel d", d)
        if a < 0:
            raise ValueError(f"Funnel a must be >= 0 (ψ = a e^(-bt) + d), got {a}")
        if b < 0:
            raise ValueError(f"Funnel b must be >= 0 (ψ must stay bounded on [-ω, ∞)), got {b}")
        if d <= 0:
            raise ValueError(f"Funnel d must be > 0 (ψ bounded away from zero, ψ ∈ Ψ), got {d}")
        self.a, self.b, self.d = a, b, d
        self._f: Optional[Callable] = None
        self._df: Optional[Callable] = None

    @classmethod
    def from_callable(cls, f: Callable, df: Optional[Callable] = None) -> "Funnel":
        """A user funnel boundary t ↦ f(t) (vectorised, defined on [−ω, ∞)), optional derivative.

        It is validated by sampling when the controller is bound to a model (on [−ω, T], the
        simulated interval): finite, positive, bounded away from zero, Lipschitz.
        """
        if not callable(f):
            raise ValueError(f"Funnel.from_callable: f must be callable, got {type(f).__name__}")
        if df is not None and not callable(df):
            raise ValueError("Funnel.from_callable: df must be callable or None")
        obj = cls.__new__(cls)
        obj.a = obj.b = obj.d = None
        obj._f, obj._df = f, df
        return obj

    @property
    def is_exponential(self) -> bool:
        return self._f is None

    def __call__(self, t):
        t_arr = np.asarray(t, float)
        if self._f is None:
            out = self.a * np.exp(-self.b * t_arr) + self.d
        else:
            out = real_array("psi(t)", self._f(t_arr))
            if out.shape != t_arr.shape:
                out = np.broadcast_to(out, t_arr.shape).astype(float)
        return float(out) if np.ndim(t) == 0 else out

    def derivative(self, t):
        """ψ'(t) (exact for the exponential form and when ``df`` was given, else central differences)."""
        t_arr = np.asarray(t, float)
        if self._f is None:
            out = -self.a * self.b * np.exp(-self.b * t_arr)
        elif self._df is not None:
            out = real_array("psi'(t)", self._df(t_arr)) * np.ones_like(t_arr)
        else:
            hh = 1e-6 * np.maximum(1.0, np.abs(t_arr))
            out = (self(t_arr + hh) - self(t_arr - hh)) / (2 * hh)
        return float(out) if np.ndim(t) == 0 else out

    def bounds(self, omega: float, T: float) -> tuple[float, float, float]:
        """(inf ψ, sup ψ, Lipschitz constant) on [−ω, ∞) (exponential form, exact) or on the
        sampled interval [−ω, T] (user functions); raises ValueError if ψ ∉ Ψ there."""
        omega = float(omega)
        if self._f is None:
            if self.a > 0 and self.b * omega + math.log(self.a * max(self.b, 1.0)) > 700.0:
                raise ValueError(f"Funnel a, b: ψ(-ω) = a e^(bω) + d = {self.a:g}·e^({self.b * omega:.4g}) + "
                                 f"{self.d:g} overflows (ψ must be bounded on [-ω, ∞)); need a·max(b, 1)·e^(bω) "
                                 f"<= e^700 with ω = {omega:.6g}")
            e = math.exp(self.b * omega)
            return self.d, self.a * e + self.d, self.a * self.b * e
        n = 4001
        t = np.linspace(-omega, max(float(T), 0.0) + 1e-12, n)
        vals = self(t)
        if not np.all(np.isfinite(vals)):
            bad = t[~np.isfinite(vals)][0]
            raise ValueError(f"psi: the funnel ψ must be finite on [-ω, T]; ψ({bad:.4g}) = {self(bad)}")
        lo = float(vals.min())
        if lo <= 0:
            raise ValueError(f"psi: the funnel ψ must be positive and bounded away from zero on [-ω, ∞) (ψ ∈ Ψ); "
                             f"min ψ = {lo:.3g} at t = {t[np.argmin(vals)]:.4g}")
        fine = self(np.linspace(-omega, max(float(T), 0.0) + 1e-12, 16 * n - 15))
        lo2 = float(np.min(fine)) if np.all(np.isfinite(fine)) else -np.inf
        if lo2 <= 0 or lo2 < 0.5 * lo or lo2 < 1e-10 * float(vals.max()):
            raise ValueError(f"psi: the funnel ψ must be bounded away from zero (ψ ∈ Ψ); sampled min ψ = {lo:.3g} "
                             f"drops to {lo2:.3g} under refinement (ψ approaches 0)")
        lo = min(lo, lo2)
        # Lipschitz: sampled difference quotients must not grow under refinement
        def slope(m):
            tt = np.linspace(-omega, max(float(T), 0.0) + 1e-12, m)
            if self._df is not None:
                return float(np.max(np.abs(self.derivative(tt))))
            return float(np.max(np.abs(np.diff(self(tt)) / np.diff(tt))))
        s1, s2 = slope(n), slope(16 * n)
        if not (math.isfinite(s1) and math.isfinite(s2)) or s2 > 2.0 * s1 + 1e-9 * (1 + s1):
            raise ValueError(f"psi: the funnel ψ must be Lipschitz on [-ω, T] (ψ ∈ W^{{1,∞}}); sampled slopes grow "
                             f"under refinement ({s1:.3g} -> {s2:.3g})")
        return lo, float(vals.max()), max(s1, s2)

    def __repr__(self) -> str:
        if self._f is None:
            return f"Funnel(a={self.a}, b={self.b}, d={self.d})"
        return f"Funnel.from_callable({getattr(self._f, '__name__', 'f')})"


# ----------------------------------------------------------------------------------------------
# bump functions p (the shaping term of (FC))
# ----------------------------------------------------------------------------------------------
def bump_unit(t, shaping_time: float = 0.5):
    """Default bump: p(t) = exp(1 − 1/(1−τ²)), τ = t/T_s on [0, T_s), 0 after.

    Smooth (C^∞ at τ = 1), p(0) = 1, p'(0) = 0 -- the properties (FC) asks for ("p smooth with
    compact support and p(0) = 1").
    """
    t = np.asarray(t, float)
    tau = t / shaping_time
    inside = (tau >= 0) & (tau < 1)
    out = np.zeros_like(tau)
    ti = tau[inside]
    out[inside] = np.exp(1.0 - 1.0 / (1.0 - ti * ti))
    return float(out) if out.ndim == 0 else out


def bump_paper(t, shaping_time: float = 0.5):
    """The bump printed in §5: p(t) = exp(−1/(τ(1−τ))), τ = t/T_s on (0, T_s), 0 otherwise.

    Note: p(0) = 0 and max p = p(T_s/2) = e^{−4} ≈ 0.018, contradicting "p(0) = 1" in §4; it
    is reproduced by the paper preset only.
    """
    t = np.asarray(t, float)
    tau = t / shaping_time
    inside = (tau > 0) & (tau < 1)
    out = np.zeros_like(tau)
    ti = tau[inside]
    out[inside] = np.exp(-1.0 / (ti * (1.0 - ti)))
    return float(out) if out.ndim == 0 else out


# ----------------------------------------------------------------------------------------------
# the scalar equation ψ e + μ e/(1−e²) = R on (−1, 1)
# ----------------------------------------------------------------------------------------------
def solve_error_equation(psi: float, mu: float, R: float, e_guess: float = 0.0,
                         tol: float = 1e-15, maxiter: int = 200) -> tuple[float, int]:
    """Solve ψ e + μ e/(1−e²) = R for e ∈ (−1, 1) by a safeguarded Newton method.

    Multiplying by 1 − e² gives the cubic g(e) = (1−e)(1+e)(ψe − R) + μe (evaluated in this
    factored form) with g(−1) = −μ and g(1) = μ.  For μ > 0 (the implicit oracle update: e = J_{(μ/ψ)B}(R/ψ), B(e) = e/(1−e²))
    the root in (−1, 1) is unique.  For μ < 0 (the measured-mode form F_t(e) = ψe − |μ|e/(1−e²)
    of §4) it is unique when |μ| > ψ (the threshold k > 2‖ψ‖∞/q); otherwise the root nearest
    to ``e_guess`` reached by the bracketed Newton iteration is returned.  μ = 0: e = R/ψ
    (may lie outside (−1, 1); the caller checks).  Returns (e, iterations).
    """
    if not (psi > 0 and math.isfinite(psi)):
        raise ValueError(f"psi must be positive and finite, got {psi}")
    if not (math.isfinite(mu) and math.isfinite(R)):
        raise ValueError(f"solve_error_equation: non-finite data mu={mu}, R={R}")
    if mu == 0.0:
        return R / psi, 0

    def g(e):  # factored form: (1 − e) is exact near e = 1 (Sterbenz), so roots near ±1 are accurate
        return (1.0 - e) * (1.0 + e) * (psi * e - R) + mu * e

    def dg(e):
        return -2.0 * e * (psi * e - R) + (1.0 - e) * (1.0 + e) * psi + mu

    lo, hi = -1.0, 1.0
    e = min(max(float(e_guess), -1.0 + 1e-3), 1.0 - 1e-3) if abs(e_guess) < 1 else 0.0
    if mu < 0:
        # several roots are possible: bracket the sign change nearest to the guess
        ge = g(e)
        if ge == 0.0:
            return e, 0
        found = False
        d = 1e-6
        while d < 2.0:
            a, b = max(-1.0, e - d), min(1.0, e + d)
            ga, gb = g(a), g(b)
            if (ga > 0) != (ge > 0) or ga == 0.0:
                lo, hi, found = a, e, True
                break
            if (gb > 0) != (ge > 0) or gb == 0.0:
                lo, hi, found = e, b, True
                break
            d *= 2.0
        if not found:  # pragma: no cover - g(-1) = -mu > 0 > mu = g(1) always brackets
            lo, hi = -1.0, 1.0
        e = 0.5 * (lo + hi)
    # orient g to increase on the bracket (g(lo) < 0), then the one safeguarded Newton of monotone
    sgn = 1.0 if (g(lo) if lo > -1.0 else -mu) < 0 else -1.0

    def fun(v):
        return sgn * g(v), sgn * dg(v)

    def tol_at(v):  # |g| at rounding level of its terms: e is exact to a few ulps of the bracketed root
        return 2e-16 * ((1.0 - v * v) * (abs(psi * v) + abs(R)) + abs(mu * v))

    try:
        return scalar_root(fun, lo, hi, e if lo < e < hi else None, tol=tol_at, width=4e-16, xtol=tol,
                           maxit=maxiter, name="solve_error_equation")
    except ConvergenceError:
        raise ValueError(f"solve_error_equation did not converge in {maxiter} iterations "
                         f"(psi={psi}, mu={mu}, R={R}, bracket=[{lo}, {hi}])") from None


def barrier(e, k: float = 1.0):
    """The barrier k e/(1−e²) of (FC) (maximal monotone on (−1, 1))."""
    e = np.asarray(e, float)
    out = k * e / ((1.0 - e) * (1.0 + e))
    return float(out) if out.ndim == 0 else out


# ----------------------------------------------------------------------------------------------
# model parameters needed by the controller
# ----------------------------------------------------------------------------------------------
def _law_sup(law) -> tuple[float, bool]:
    """(sup |F| sampled, whether F looks bounded)."""
    if law is None:
        return 0.0, True
    v = np.array([1e2, 1e4, 1e6, 1e8])
    vals = []
    for s in (1.0, -1.0):
        lo, hi = law.bounds(s * v)
        vals.append(np.maximum(np.abs(np.asarray(lo)), np.abs(np.asarray(hi))))
    vals = np.max(np.vstack(vals), axis=0)
    bounded = bool(np.all(np.isfinite(vals)) and vals[-1] <= 1.0001 * vals[1] + 1e-12)
    small = np.linspace(-10, 10, 2001)
    lo, hi = law.bounds(small)
    m = float(np.max(np.maximum(np.abs(np.asarray(lo)), np.abs(np.asarray(hi)))))
    return max(m, float(vals.max())) if bounded else float("inf"), bounded


@dataclass
class ModelConstants:
    """The constants of a drill string used by (FC): c, ω, G, ρ, J, Γ, F_dmax.

    For a uniform string (Assumption 4.1 (ii)) these are the constants of §4.  For a non-uniform
    string (only with ``allow_nonuniform``; outside Theorem 4.1) ρ, G, c are the values at the
    top ξ = 0 (they set the impedance gain κ = G/c of the top feedback), ``G_bit``, ``c_bit`` those
    at the bit (they set α = G_bit Γ/(c_bit J)), and ω = ∫_0^ℓ dξ/c(ξ) is the travel time.
    """

    length: float
    rho: float
    G: float
    c: float
    omega: float
    J: float
    Gamma: float
    Fd_max: float
    Fe_bounded: bool
    Fe_monotone: bool
    G_bit: float = float("nan")
    c_bit: float = float("nan")
    uniform: bool = True

    def __post_init__(self):
        if not math.isfinite(self.G_bit):
            self.G_bit, self.c_bit = self.G, self.c

    @classmethod
    def of(cls, model, allow_nonuniform: bool = False) -> "ModelConstants":
        uniform = bool(getattr(model, "is_uniform", False))
        if not uniform and not allow_nonuniform:
            raise ValueError("the funnel controller needs constant density and shear_modulus "
                             "(Assumption 4.1 (ii)); this drill string is not uniform (pass "
                             "allow_nonuniform=True to FunnelController to run it outside Theorem 4.1)")
        ell = float(model.length)
        rho = float(np.asarray(model.density(np.array([0.0])))[0])
        G = float(np.asarray(model.shear_modulus(np.array([0.0])))[0])
        if uniform:
            c = float(model.wave_speed)
            omega, G_bit, c_bit = ell / c, G, c
        else:
            c = math.sqrt(G / rho)
            G_bit = float(np.asarray(model.shear_modulus(np.array([ell])))[0])
            c_bit = math.sqrt(G_bit / float(np.asarray(model.density(np.array([ell])))[0]))
            # travel time ω = ∫ dξ / c(ξ): exact on each piece of a sectioned string (midpoint
            # values), composite midpoint rule on a fine grid inside pieces for variable ones
            bp = np.asarray(getattr(model, "breakpoints", np.array([0.0, ell])), float)
            omega = 0.0
            for a, b in zip(bp[:-1], bp[1:]):
                xm = a + (b - a) * (np.arange(400) + 0.5) / 400
                cm = np.sqrt(np.asarray(model.shear_modulus(xm), float) / np.asarray(model.density(xm), float))
                omega += float(np.sum((b - a) / 400 / cm))
        Fd = model.distributed_friction
        if Fd is not None and not hasattr(Fd, "bounds"):
            probes = [model.distributed_friction_at(x) for x in np.linspace(0, model.length, 5)]
            Fd_max = max(_law_sup(p)[0] for p in probes)
        else:
            Fd_max = _law_sup(Fd)[0]
        fe_sup, fe_bounded = _law_sup(model.bit_friction)
        fe_mono = bool(getattr(model.bit_friction, "monotone", True)) and float(
            getattr(model, "bit_gamma", 0.0)) == 0.0
        return cls(ell, rho, G, c, omega, float(model.bit_inertia), float(model.Gamma), Fd_max, fe_bounded,
                   fe_mono, G_bit, c_bit, uniform)


# ----------------------------------------------------------------------------------------------
# the controller
# ----------------------------------------------------------------------------------------------
class FunnelController:
    """The funnel controller (FC) (paper (4.1)) with the design parameters of §4.

    Parameters
    ----------
    psi: the funnel boundary ψ ∈ Ψ (:class:`Funnel`).
    yref: reference y_ref (a float or a vectorised callable t ↦ y_ref(t), on [−ω, ∞)).
    k: barrier gain k > 0.
    alpha, beta: gains of the I equation; default (None) the values of Theorem 4.1 for the
        bound model (dimensional forms GΓ/(cJ), Γ/J; ``gains="paper"``: GΓ/(cJ), GΓ/J).
    v_hat: v̂; default (None) from v̂ = Gφ_ξ(0,0) − κ v₀(0) (§4; = 0 for zero data).
    mode: "oracle" (reads the true y(t−ω), as the paper's simulation) or "measured" (only z and
        its own past inputs; needs k > 2‖ψ‖∞/q).
    gains: "dimensional" (κ = G/c) or "paper" (κ = 1/c, the printed formulas, the G = 1 case).
    shaping_time: T_s of the bump p.
    bump: None/"unit" (p(0) = 1, :func:`bump_unit`), "paper" (§5, :func:`bump_paper`) or a
        callable t ↦ p(t).
    update: "implicit" (the resolvent update, default) or "explicit" (comparison only; it
        leaves the funnel for coarse steps).
    delays: "interpolate" (default: y(t−ω), v(t−2ω) by linear interpolation when the step does
        not divide ω) or "exact" (the delays must be exact index shifts: ω/Δt an integer, checked
        by :meth:`check_time_grid` before the closed loop runs).
    allow_nonuniform: run on a string with variable ρ, G (pipe + collars), outside Theorem 4.1
        (Assumption 4.1 (ii) fails; a warning says so): oracle mode and dimensional gains only,
        with κ = G(0)/c(0), α = G(ℓ)Γ/(c(ℓ)J), β = Γ/J and ω the travel time ∫ dξ/c.  The
        implicit update still keeps |e| < 1; whether v stays bounded is what such a run shows.
    """

    def __init__(self, psi: Funnel, yref: Union[float, Callable], k: float, alpha: Optional[float] = None,
                 beta: Optional[float] = None, v_hat: Optional[float] = None, mode: str = "oracle",
                 gains: str = "dimensional", shaping_time: float = 0.5,
                 bump: Union[None, str, Callable] = None, update: str = "implicit",
                 allow_nonuniform: bool = False, delays: str = "interpolate"):
        if not isinstance(psi, Funnel):
            raise ValueError(f"psi must be a drill.Funnel (use Funnel.from_callable for functions), got "
                             f"{type(psi).__name__}")
        self.psi = psi
        if callable(yref):
            self._yref = yref
            self.yref_value = None
        else:
            yv = _finite("yref", yref)
            self._yref = None
            self.yref_value = yv
        self.k = _finite("k", k)
        if self.k <= 0:
            raise ValueError(f"k must be > 0 (design parameter of (FC)), got {k}")
        for name, val in (("alpha", alpha), ("beta", beta)):
            if val is not None:
                vv = _finite(name, val)
                if vv <= 0:
                    raise ValueError(f"{name} must be > 0 (design parameter of (FC)), got {val}")
        self.alpha = None if alpha is None else float(alpha)
        self.beta = None if beta is None else float(beta)
        self.v_hat = None if v_hat is None else _finite("v_hat", v_hat)
        if mode not in ("oracle", "measured"):
            raise ValueError(f"mode must be 'oracle' or 'measured', got {mode!r}")
        self.mode = mode
        if gains not in ("dimensional", "paper"):
            raise ValueError(f"gains must be 'dimensional' or 'paper', got {gains!r}")
        self.gains = gains
        self.shaping_time = _finite("shaping_time", shaping_time)
        if self.shaping_time <= 0:
            raise ValueError(f"shaping_time must be > 0, got {shaping_time}")
        if bump is None or bump == "unit":
            self.bump_name = "unit"
            self._bump = lambda t: bump_unit(t, self.shaping_time)
        elif bump == "paper":
            self.bump_name = "paper"
            self._bump = lambda t: bump_paper(t, self.shaping_time)
        elif callable(bump):
            self.bump_name = getattr(bump, "__name__", "callable")
            self._bump = bump
        else:
            raise ValueError(f"bump must be None, 'unit', 'paper' or a callable, got {bump!r}")
        if update not in ("implicit", "explicit"):
            raise ValueError(f"update must be 'implicit' or 'explicit', got {update!r}")
        if update == "explicit" and mode != "oracle":
            raise ValueError("update='explicit' (the comparison update) is available in mode='oracle' only")
        self.update = update
        self.allow_nonuniform = bool(allow_nonuniform)
        if delays not in ("interpolate", "exact"):
            raise ValueError(f"delays must be 'interpolate' or 'exact', got {delays!r}")
        self.delays = delays

    def time_grid(self, omega: float, T: float, dt: float) -> TimeGrid:
        """The closed loop's :class:`~drill.numerics.timegrid.TimeGrid` t_k = k h, h = T/ceil(T/dt), checked
        to resolve the delay ω: h ≤ ω always, and with ``delays="exact"`` ω/h must be an integer
        (to 1e-9), so that y(t−ω) and v(t−2ω) are grid values.  Raises ValueError naming dt."""
        return TimeGrid(T, dt, omega=omega, delays=self.delays, dt_above_T="one step")

    def check_time_grid(self, omega: float, T: float, dt: float) -> tuple[int, float, bool]:
        """(n, h, exact_delay) of :meth:`time_grid` (the grid of :func:`delay_time_grid`)."""
        g = self.time_grid(omega, T, dt)
        return g.n, g.h, g.exact_delay

    def yref(self, t):
        """y_ref(t), vectorised."""
        if self._yref is None:
            return self.yref_value if np.ndim(t) == 0 else np.full(np.shape(t), self.yref_value)
        out = real_array("yref(t)", self._yref(np.asarray(t, float)))
        if np.ndim(t) == 0:
            return float(out)
        return np.broadcast_to(out, np.shape(t)).astype(float)

    def bump(self, t):
        return self._bump(t)

    def _check_signals(self, omega: float, T: float) -> None:
        """y_ref on [−ω, T] and the bump p on [0, T] must be finite numbers (sampled)."""
        t = np.linspace(-omega, max(float(T), 0.0), 2001)
        for name, fn, tt in (("yref", self.yref, t), ("bump", self.bump, t[t >= 0])):
            try:
                vals = np.asarray(fn(tt), float)
                if vals.shape != tt.shape:
                    vals = np.broadcast_to(vals, tt.shape)
            except Exception as exc:  # noqa: BLE001 - report the user's callable failing
                raise ValueError(f"{name} must be a vectorised callable of t returning finite numbers on "
                                 f"[-ω, T]: {type(exc).__name__}: {exc}") from None
            if not np.all(np.isfinite(vals)):
                i = int(np.flatnonzero(~np.isfinite(vals))[0])
                raise ValueError(f"{name} must be finite on [-ω, T]; {name}({tt[i]:.4g}) = {vals[i]}")

    def bind(self, model, T: float = 10.0, warn: bool = True) -> "BoundFunnel":
        """Resolve the defaults for ``model`` and check Assumption 4.1 / Theorem 4.1.

        Raises ValueError for a non-uniform string (Assumption 4.1 (ii)), ψ ∉ Ψ, and in measured
        mode k ≤ 2‖ψ‖∞/q.  Warns (naming Theorem 4.1) when α, β depart from the theorem's values,
        when F_e is not monotone or not bounded (Assumption 4.1 (i)) and when F_d is not bounded
        (Assumption 4.1 (iii)).
        """
        mc = ModelConstants.of(model, self.allow_nonuniform)
        notes: list[str] = []
        if not mc.uniform:
            if self.mode != "oracle" or self.gains != "dimensional":
                raise ValueError("a non-uniform string (Assumption 4.1 (ii) fails) runs only with "
                                 "mode='oracle' and gains='dimensional': the measured-mode "
                                 "reconstruction of y(t-ω) and the paper's G = 1 forms assume constant ρ, G")
            notes.append("the string is not uniform: Assumption 4.1 (ii) fails, Theorem 4.1 does not cover "
                         f"this case (κ = G(0)/c(0), α from the bit-end impedance, ω = ∫dξ/c = {mc.omega:.6g})")
        psi_inf, psi_sup, psi_lip = self.psi.bounds(mc.omega, T)
        self._check_signals(mc.omega, T)
        if self.gains == "dimensional":
            kappa = mc.G / mc.c
            q = mc.c / mc.G
            alpha_th = mc.G_bit * mc.Gamma / (mc.c_bit * mc.J)
            beta_th = mc.Gamma / mc.J
        else:
            kappa = 1.0 / mc.c
            q = mc.c
            alpha_th = mc.G * mc.Gamma / (mc.c * mc.J)
            beta_th = mc.G * mc.Gamma / mc.J
        alpha = alpha_th if self.alpha is None else self.alpha
        beta = beta_th if self.beta is None else self.beta
        if not (math.isclose(alpha, alpha_th, rel_tol=1e-12) and math.isclose(beta, beta_th, rel_tol=1e-12)):
            notes.append(f"alpha={alpha:g}, beta={beta:g} differ from the values of Theorem 4.1 "
                         f"(alpha={alpha_th:.6g}, beta={beta_th:.6g}, {self.gains} form): the theorem's "
                         f"guarantee does not apply (the error stays in the funnel only if the barrier "
                         f"dominates)")
        if not mc.Fe_monotone:
            notes.append("bit friction F_e is not monotone: Assumption 4.1 (i) fails, Theorem 4.1 does "
                         "not cover this case")
        if not mc.Fe_bounded:
            notes.append("bit friction F_e is not bounded: Assumption 4.1 (i) (F_e ∈ L∞) fails, "
                         "Theorem 4.1 does not cover this case")
        if not math.isfinite(mc.Fd_max):
            notes.append("distributed friction F_d is not bounded: Assumption 4.1 (iii) fails, "
                         "Theorem 4.1 does not cover this case")
        threshold = 2.0 * psi_sup / q
        if self.mode == "measured" and not self.k > threshold:
            raise ValueError(f"measured mode needs k > 2‖ψ‖∞/q = {threshold:.6g} (§4: F_t strictly "
                             f"decreasing; ‖ψ‖∞ = {psi_sup:.6g} over [-ω, ∞), q = {q:.6g}, "
                             f"{self.gains} form); got k = {self.k:g}")
        if self.k > threshold and math.isfinite(mc.Fd_max):
            bound = 2.0 * mc.omega * mc.Fd_max / mc.rho / (q * self.k / 2.0 - psi_sup)
        else:
            bound = float("inf")
        if self.v_hat is not None:
            v_hat = self.v_hat
        else:
            tau00 = float(np.asarray(model.initial_strain(np.array([0.0])))[0])
            v00 = float(np.asarray(model.initial_velocity(np.array([0.0])))[0])
            v_hat = mc.G * tau00 - kappa * v00
        if warn:
            for n in notes:
                warnings.warn("Theorem 4.1: " + n, stacklevel=3)
        return BoundFunnel(ctrl=self, mc=mc, kappa=kappa, q=q, alpha=alpha, beta=beta, alpha_theorem=alpha_th,
                           beta_theorem=beta_th, v_hat=v_hat, psi_inf=psi_inf, psi_sup=psi_sup,
                           psi_lipschitz=psi_lip, threshold=threshold, error_bound=bound, notes=notes)

    def __repr__(self) -> str:
        yr = self.yref_value if self._yref is None else getattr(self._yref, "__name__", "callable")
        return (f"FunnelController(psi={self.psi!r}, yref={yr}, k={self.k}, alpha={self.alpha}, "
                f"beta={self.beta}, v_hat={self.v_hat}, mode={self.mode!r}, gains={self.gains!r}, "
                f"bump={self.bump_name!r}, update={self.update!r})")


@dataclass
class BoundFunnel:
    """A :class:`FunnelController` bound to a model: resolved gains, thresholds and the
    per-step algebra of (FC) (implicit Euler for I, resolvent of the barrier for e)."""

    ctrl: FunnelController
    mc: ModelConstants
    kappa: float            # top feedback gain κ (u = κ z + v)
    q: float                # reconstruction factor (c/G dimensional, c paper)
    alpha: float
    beta: float
    alpha_theorem: float
    beta_theorem: float
    v_hat: float
    psi_inf: float
    psi_sup: float
    psi_lipschitz: float
    threshold: float        # 2‖ψ‖∞/q (measured mode needs k above it)
    error_bound: float      # 2ωF_dmax/(ρ(qk/2 − ‖ψ‖∞)) (inf if k ≤ threshold)
    notes: list = field(default_factory=list)
    p_hat_coef: float = 0.0

    @property
    def k(self) -> float:
        return self.ctrl.k

    @property
    def omega(self) -> float:
        return self.mc.omega

    def start(self, y_hist_minus_omega: float) -> float:
        """e(0) = (y(−ω) − y_ref(−ω))/ψ(−ω) (I(0) = 0), checked |e(0)| < 1 (Assumption 4.1 (iv));
        sets the coefficient of the bump term p̂(t) = (v̂ − k b(e(0))) p(t)."""
        w = self.mc.omega
        e0 = (y_hist_minus_omega - float(self.ctrl.yref(-w))) / float(self.ctrl.psi(-w))
        if not abs(e0) < 1.0:
            raise FunnelAssumptionError(f"Assumption 4.1 (iv) fails: |e(0)| = {abs(e0):.6g} >= 1 "
                                  f"(y(-ω) - y_ref(-ω) outside ±ψ(-ω))")
        self.p_hat_coef = self.v_hat - barrier(e0, self.k)
        return e0

    def check_history(self, y_hist: Callable, n: int = 401) -> None:
        """Assumption 4.1 (iv): |y_hist(t) − y_ref(t)| < ψ(t) on [−ω, 0]."""
        t = np.linspace(-self.mc.omega, 0.0, n)
        yh = np.asarray([float(y_hist(s)) for s in t])
        r = np.abs(yh - self.ctrl.yref(t)) / self.ctrl.psi(t)
        if np.any(r >= 1.0):
            i = int(np.argmax(r))
            raise FunnelAssumptionError(f"Assumption 4.1 (iv) fails: |y_hist - y_ref|/ψ = {r[i]:.4g} >= 1 at "
                                  f"t = {t[i]:.4g} (the initial history leaves the funnel)")

    def p_hat(self, t: float) -> float:
        return self.p_hat_coef * float(self.ctrl.bump(t))

    # -- one controller update ------------------------------------------------------------------
    def implicit_update(self, t: float, h: float, Y: float, I_prev: float, v_2w: float,
                        e_guess: float = 0.0) -> tuple[float, float, float]:
        """Oracle update at t_k = t: Y = y(t−ω) − y_ref(t−ω), I_prev = I_{k−1}, v_2w = v(t−2ω).
        Returns (e_k, v_k, I_k) with e_k = J_{λB}(R_k/ψ_k) the resolvent of
        :class:`monotone.FunnelBarrier` (k), λ = hβ/((1+hα)ψ_k), so |e_k| < 1."""
        a, b, k = self.alpha, self.beta, self.k
        P = self.p_hat(t)
        psi = float(self.ctrl.psi(t - self.mc.omega))
        R = Y + (I_prev - h * b * (P - v_2w)) / (1.0 + h * a)
        # e = J_{λB}(R/ψ), B = monotone.FunnelBarrier(k), λ = hβ/((1+hα)ψ): the same resolvent,
        # computed by the scalar safeguarded Newton method (tested against FunnelBarrier; ~50x faster
        # than the vectorised array path for one scalar per step)
        e, _ = solve_error_equation(psi, h * b * k / (1.0 + h * a), R, e_guess)
        self._check_edge(t, e)
        v = barrier(e, k) + P
        I = (I_prev - h * b * (v - v_2w)) / (1.0 + h * a)
        return e, v, I

    def explicit_update(self, t: float, h: float, Y: float, I_prev: float, v_prev: float,
                        v_2w_prev: float) -> tuple[float, float, float]:
        """Explicit comparison: I_k = I_{k−1} + h(−αI_{k−1} − β(v_{k−1} − v(t_{k−1}−2ω))),
        e_k = (Y + I_k)/ψ, v_k = k b(e_k) + p̂.  Raises FunnelViolation when |e_k| ≥ 1."""
        I = I_prev + h * (-self.alpha * I_prev - self.beta * (v_prev - v_2w_prev))
        psi = float(self.ctrl.psi(t - self.mc.omega))
        e = (Y + I) / psi
        if not abs(e) < 1.0 - FUNNEL_EDGE:
            raise FunnelViolation(f"explicit update left the funnel at t = {t:.6g}: |e| = {abs(e):.6g} >= 1 "
                                  f"(use update='implicit')")
        v = barrier(e, self.k) + self.p_hat(t)
        return e, v, I

    def measured_update(self, t: float, h: float, z0: float, s: float, zu_2w: float, I_prev: float,
                        v_2w: float, e_guess: float = 0.0) -> tuple[float, float, float, float]:
        """Measured update with the top velocity modelled as z_k = z0 + s v_k (affine in v_k).

        Reconstruction ŷ = ½(z_k + q u_k + zu_2w), u_k = κ z_k + v_k,
        zu_2w = z(t−2ω) − q u(t−2ω).  Returns (e_k, v_k, I_k, ŷ_k).  The scalar equation is
        the §4 equation F_t(e) = R(t) together with the implicit I update and the dependence of
        z_k on v_k, solved by the safeguarded Newton method of :func:`solve_error_equation`.
        """
        a, b, k = self.alpha, self.beta, self.k
        kap, q = self.kappa, self.q
        P = self.p_hat(t)
        psi = float(self.ctrl.psi(t - self.mc.omega))
        yr = float(self.ctrl.yref(t - self.mc.omega))
        # ŷ(v) = y0 + m v
        m = 0.5 * ((1.0 + q * kap) * s + q)
        y0 = 0.5 * ((1.0 + q * kap) * z0 + zu_2w)
        # ψe = y0 + m(kb + P) − yr + (I_prev − hb(kb + P − v_2w))/(1+ha)
        mu = k * (h * b / (1.0 + h * a) - m)
        R = y0 + m * P - yr + (I_prev - h * b * (P - v_2w)) / (1.0 + h * a)
        e, _ = solve_error_equation(psi, mu, R, e_guess)
        self._check_edge(t, e)
        v = barrier(e, k) + P
        I = (I_prev - h * b * (v - v_2w)) / (1.0 + h * a)
        return e, v, I, y0 + m * v

    def _check_edge(self, t: float, e: float) -> None:
        if not abs(e) < 1.0 - FUNNEL_EDGE:
            raise FunnelViolation(f"funnel infeasible at t = {t:.6g}: |e| = {abs(e):.16g} is within "
                                  f"{FUNNEL_EDGE:g} of 1, so v = k e/(1-e²) blows up")

    def summary(self) -> dict:
        """Resolved parameters as plain data."""
        return {"k": self.k, "alpha": self.alpha, "beta": self.beta, "alpha_theorem": self.alpha_theorem,
                "beta_theorem": self.beta_theorem, "v_hat": self.v_hat, "kappa": self.kappa, "q": self.q,
                "gains": self.ctrl.gains, "mode": self.ctrl.mode, "update": self.ctrl.update,
                "bump": self.ctrl.bump_name, "shaping_time": self.ctrl.shaping_time, "psi": repr(self.ctrl.psi),
                "psi_inf": self.psi_inf, "psi_sup": self.psi_sup, "measured_threshold": self.threshold,
                "measured_error_bound": self.error_bound, "omega": self.mc.omega, "notes": list(self.notes)}
