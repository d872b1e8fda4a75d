"""The funnel boundary ψ ∈ Ψ of the funnel controller (FC) (4.1) and the bump p̂ of its
feed-forward: :class:`Funnel` (ψ, its sup, Lipschitz data, callable forms) and the bumps
:func:`bump_unit`, :func:`bump_paper` (§4, §5)."""
from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np

from monotone.numbers import real_array, real_number

__all__ = ["Funnel", "bump_unit", "bump_paper"]


class Funnel:
    """A funnel boundary ψ ∈ Ψ = {ψ ∈ W^{1,∞}([−ω, ∞)) : inf_{t≥−ω} ψ(t) > 0} (§4).

    ``Funnel(a, b, d)`` is ψ(t) = a e^{−bt} + d with a ≥ 0, b ≥ 0, d > 0 (the paper's choice,
    §1.1 and Table 1: a = 8, b = 1, d = 0.1); its inf, sup and Lipschitz constant on [−ω, ∞)
    are exact: d, a e^{bω} + d, ab e^{bω}.  Note ψ is evaluated on [−ω, ∞): e(t) uses ψ(t−ω).
    User functions: :meth:`from_callable`.
    """

    def __init__(self, a: float, b: float, d: float):
        a, b, d = real_number("Funnel a", a), real_number("Funnel b", b), real_number("Funnel d", d)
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
        """True for the exponential funnel ψ(t) = a e^(−bt) + d given by its parameters (not from a callable)."""
        return self._f is None

    def __call__(self, t):
        if self._f is None and isinstance(t, float):      # one time per controller step: no arrays
            return float(self.a * np.exp(-self.b * t) + self.d)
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
    if isinstance(t, (float, int)):                 # one time per controller step: plain floats
        tau = t / shaping_time
        return float(np.exp(1.0 - 1.0 / (1.0 - tau * tau))) if 0.0 <= tau < 1.0 else 0.0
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
    if isinstance(t, (float, int)):
        tau = t / shaping_time
        return float(np.exp(-1.0 / (tau * (1.0 - tau)))) if 0.0 < tau < 1.0 else 0.0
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
