"""Friction laws of the drill string (paper §1, §5, Table 1), as scalar relations F : R ⇉ R.

All laws are *increasing* relations (they oppose motion through the minus sign in (1.1)):

* :class:`Coulomb` (level, viscous) — set-valued, F(0) = [−level, level]: exact sticking.
  (The closed-form soft-threshold law of :mod:`monotone`, re-exported.)
* :class:`ArctanFriction` — gain·arctan v (Table 1, distributed damping 0.3·arctan v).
* :class:`RegularisedCoulomb` — level·v/√(v²+ε²) (smooth, creeps instead of sticking).
* :class:`PaperBitFriction` — A v/√(v²+ε²)·(1 + h e^{−√(v²+ε²)/Δ}), the bit law of §5 (sign
  flipped to the increasing convention).  NOT monotone: ``monotone`` is False and ``gamma`` is
  the smallest γ with F + γI monotone, γ = −inf F' ≈ A h/Δ.
* :class:`LinearDrop` — μ_s Sgn v − (μ_s − μ_k) min(|v|, v_s)/v_s sgn v + viscous·v: the static level
  at rest, a linear ramp down to the kinetic level at |v| = v_s (a piecewise-linear Stribeck curve),
  γ = max(0, (μ_s − μ_k)/v_s − viscous), a closed-form resolvent.
* :class:`Stribeck` — μ_s Sgn v + (μ_k − μ_s)(1 − e^{−|v|/v_s}) sgn v + viscous·v: a Coulomb
  graph of static level μ_s plus a continuous, decreasing, Lipschitz part, so F + γI is maximal
  monotone with γ = max(0, (μ_s − μ_k)/v_s − viscous).

Every law implements the hooks of :class:`monotone.ScalarLaw` (the smooth ones through
:class:`monotone.SmoothLaw`): a vectorised ``resolvent(x, lam)`` = (I + lam F)⁻¹ x (closed form or
the safeguarded Newton root of :mod:`monotone.roots`), a float ``scalar_resolver()``,
``resolvent_slope``, ``image``, ``minimal_section``, ``gamma`` (0 for monotone laws) and, where
one exists, ``conic_potential`` (Coulomb, RegularisedCoulomb: ``solver="clarabel"``).  For a non-monotone law the resolvent equation v + lam F(v) ∋ x has a unique
solution for every x iff 1 − lam γ > 0 (then v ↦ v + lam F(v) is strictly increasing with
slope ≥ 1 − lam γ); otherwise ``resolvent`` raises a ``ValueError`` naming this step-size
condition.

:func:`resolvent_slope` (the law's hook) gives d/dx (I + lam F)⁻¹ x (an element of the Clarke
Jacobian), used by the semismooth Newton method of :mod:`drill.numerics.stepper`.
"""
from __future__ import annotations

import math

import numpy as np

from drill.model.drill_string import SCALE_MAX, SCALE_MIN
from monotone import Coulomb, ScalarLaw, SmoothLaw, check_lambda, roots
from monotone.errors import ConvergenceError
from monotone.laws import check_step, law_parameter

__all__ = ["Coulomb", "ArctanFriction", "RegularisedCoulomb", "PaperBitFriction", "Stribeck", "LinearDrop",
           "resolvent_slope", "resolvent_array", "law_gamma"]


def law_gamma(law) -> float:
    """Monotonicity defect γ of a scalar law (0 for monotone laws): the law's ``gamma`` hook."""
    return float(law.gamma) if not law.monotone else 0.0


#: the scales ε, Δ, v_s (> 0) must lie in [SCALE_MIN, SCALE_MAX] and the levels below SCALE_MAX:
#: the laws square and cube them (ε², (v² + ε²)^{3/2}), which underflows to 0 outside that range
#: (the one range of the model's parameters: drill.model.drill_string.SCALE_MIN / SCALE_MAX, imported above)


def _scale_param(cls: str, name: str, val, positive: bool):
    """A parameter of a law: finite, > 0 (scales) or >= 0 (levels), within the scale range; a
    number or a 1-D array (one value per entry, :func:`monotone.laws.law_parameter`)."""
    cond = "> 0" if positive else ">= 0"
    v = law_parameter(cls, name, val, cond)
    a = np.asarray(v)
    out = (a > SCALE_MAX) | ((a < SCALE_MIN) if positive else False)
    if np.any(out):
        rng = f"[{SCALE_MIN:g}, {SCALE_MAX:g}]" if positive else f"<= {SCALE_MAX:g}"
        got = a.flat[int(np.argmax(out))]
        raise ValueError(f"{cls}: {name} must be finite and {cond}, within {rng} (squares and cubes of it must "
                         f"stay normal floats), got {got}")
    return v


def _one_size(law) -> None:
    sizes = {np.size(getattr(law, p)) for p in type(law)._params if np.ndim(getattr(law, p)) == 1}
    if len(sizes) > 1:
        raise ValueError(f"{type(law).__name__}: array parameters must have one length (one value per entry), "
                         f"got lengths {sorted(sizes)}")


class ArctanFriction(SmoothLaw):
    """F(v) = gain·arctan(v) (Table 1: distributed damping 0.3·arctan v); maximal monotone,
    globally Lipschitz with constant ``gain``, dom F = R.  ``gain``: a number or a 1-D array (one
    value per entry)."""

    _params = ("gain",)  # array parameters: monotone.laws.batch_laws merges a family
    proven_monotone = True      # the constructor checks the parameters (Stribeck: F + γI)

    def __init__(self, gain=0.3):
        self.gain = _scale_param("ArctanFriction", "gain", gain, positive=False)

    @property
    def lipschitz(self) -> float:
        """Global Lipschitz constant of F (sup F' = gain)."""
        return self.gain

    def value(self, v):
        return self.gain * np.arctan(v)

    def derivative(self, v):
        return self.gain / (1.0 + np.asarray(v, float) ** 2)

    def potential(self, v):
        """Φ(v) = gain (v arctan v − ½ log(1 + v²)), with Φ' = F."""
        v = np.asarray(v, float)
        return self._out(self.gain * (v * np.arctan(v) - 0.5 * np.log1p(v * v)), v)

    def bracket(self, x, lam):
        # v + lam*gain*arctan v = x: |v| <= |x| and |v| >= |x|/(1 + lam*gain), same sign as x.
        a, b = x / (1.0 + lam * self.gain), x
        return np.minimum(a, b), np.maximum(a, b)

    def scalar_value(self, v: float) -> float:
        return self.gain * math.atan(v)

    def scalar_derivative(self, v: float) -> float:
        return self.gain / (1.0 + v * v)

    def scalar_bracket(self, x: float, lam: float) -> tuple[float, float]:
        a = x / (1.0 + lam * self.gain)
        return min(a, x), max(a, x)

    def __repr__(self) -> str:
        return f"ArctanFriction(gain={self.gain})"


class RegularisedCoulomb(SmoothLaw):
    """F(v) = level·v/√(v² + ε²): a smooth monotone regularisation of Coulomb friction, which
    does not stick (a torque below ``level`` makes the bit creep).  ``level``, ``eps``: numbers or
    1-D arrays (one value per entry)."""

    _params = ("level", "eps")  # array parameters: monotone.laws.batch_laws merges a family
    proven_monotone = True      # the constructor checks the parameters (Stribeck: F + γI)

    def __init__(self, level=1.0, eps=1e-3):
        level = _scale_param("RegularisedCoulomb", "level", level, positive=False)
        eps = _scale_param("RegularisedCoulomb", "eps", eps, positive=True)
        self.level, self.eps = level, eps
        _one_size(self)

    @property
    def lipschitz(self) -> float:
        """Global Lipschitz constant of F (sup F' = F'(0) = level/ε)."""
        return self.level / self.eps

    def value(self, v):
        v = np.asarray(v, float)
        return self.level * v / np.sqrt(v * v + self.eps ** 2)

    def derivative(self, v):
        v = np.asarray(v, float)
        return self.level * self.eps ** 2 / (v * v + self.eps ** 2) ** 1.5

    def potential(self, v):
        """Φ(v) = level (√(v²+ε²) − ε), with Φ' = F."""
        v = np.asarray(v, float)
        return self._out(self.level * (np.sqrt(v * v + self.eps ** 2) - self.eps), v)

    def bracket(self, x, lam):
        a = np.where(x >= 0, np.maximum(x / (1 + lam * self.level / self.eps), x - lam * self.level),
                     np.minimum(x / (1 + lam * self.level / self.eps), x + lam * self.level))
        return np.minimum(a, x), np.maximum(a, x)

    def scalar_value(self, v: float) -> float:
        return self.level * v / math.sqrt(v * v + self.eps * self.eps)

    def scalar_derivative(self, v: float) -> float:
        e2 = self.eps * self.eps
        return self.level * e2 / (v * v + e2) ** 1.5

    def scalar_bracket(self, x: float, lam: float) -> tuple[float, float]:
        L = self.level
        if x >= 0:
            a = max(x / (1 + lam * L / self.eps), x - lam * L)
        else:
            a = min(x / (1 + lam * L / self.eps), x + lam * L)
        return min(a, x), max(a, x)

    def conic_potential(self, B, cols, s, c):
        """level·√(u² + ε²) (u = s y): t >= ||(u, ε)|| in a second-order cone, cost c·level·t."""
        m = cols.size
        t = B.new_vars(m)
        B.lin(t, c * self.level)
        base = 3 * np.arange(m)
        B.rows_("soc", 3 * m, np.concatenate([base, base + 1]), np.concatenate([t, cols]),
                np.concatenate([-np.ones(m), -np.asarray(s, float) * np.ones(m)]),
                np.tile([0.0, 0.0, self.eps], m))

    def __repr__(self) -> str:
        return f"RegularisedCoulomb(level={self.level}, eps={self.eps})"


class PaperBitFriction(SmoothLaw):
    """The bit law of §5, F(v) = A v/√(v²+ε²)·(1 + h e^{−√(v²+ε²)/Δ}), in the increasing sign
    convention (the paper writes +F_e with the opposite sign).

    It has a Stribeck dip and is not monotone: ``monotone`` is False and ``gamma`` = −inf F'
    (≈ A h/Δ) is the smallest γ with F + γI monotone (computed on construction).  The paper's
    theory does not cover it; the resolvent exists and is unique only while 1 − lam γ > 0.
    """

    monotone = False

    def __init__(self, A: float = 1.0, eps: float = 1e-3, h: float = 0.1, Delta: float = 0.1):
        self.A, self.eps, self.h, self.Delta = (
            _scale_param("PaperBitFriction", k, val, positive=k in ("eps", "Delta"))
            for k, val in (("A", A), ("eps", eps), ("h", h), ("Delta", Delta)))
        self.gamma = self._compute_gamma()
        if not np.isfinite(self.gamma):
            raise ValueError(f"PaperBitFriction: the monotonicity defect gamma = -inf F' is not finite for "
                             f"A={self.A}, eps={self.eps}, h={self.h}, Delta={self.Delta}; eps and Delta must keep "
                             f"F' bounded")
        self.monotone = self.gamma == 0.0

    def value(self, v):
        v = np.asarray(v, float)
        s = np.sqrt(v * v + self.eps ** 2)
        return self.A * v / s * (1.0 + self.h * np.exp(-s / self.Delta))

    def derivative(self, v):
        v = np.asarray(v, float)
        s2 = v * v + self.eps ** 2
        s = np.sqrt(s2)
        ex = np.exp(-s / self.Delta)
        return self.A * (self.eps ** 2 / (s2 * s) * (1.0 + self.h * ex) - self.h * v * v / (self.Delta * s2) * ex)

    def _compute_gamma(self) -> float:
        # F' is even; its minimum over v > 0 is found on a log grid and refined.
        lo, hi = min(self.eps, self.Delta), max(self.eps, self.Delta)
        v = np.logspace(np.log10(lo) - 3, np.log10(hi) + 3, 4000)
        d = self.derivative(v)
        i = int(np.argmin(d))
        a, b = v[max(i - 1, 0)], v[min(i + 1, v.size - 1)]
        from scipy.optimize import minimize_scalar   # only for this law's γ (import cost 0.3 s)

        r = minimize_scalar(lambda t: float(self.derivative(t)), bounds=(a, b), method="bounded",
                            options={"xatol": 1e-14 * b})
        dmin = min(float(r.fun), float(d[i]))
        if not (np.all(np.isfinite(d)) and np.isfinite(dmin)):
            return float("nan")  # F' not finite on the grid: rejected by the constructor
        return max(0.0, -dmin)

    def bracket(self, x, lam):
        m = lam * self.A * (1 + self.h)
        return x - m, x + m

    def scalar_value(self, v: float) -> float:
        s = math.sqrt(v * v + self.eps * self.eps)
        return self.A * v / s * (1.0 + self.h * math.exp(-s / self.Delta))

    def scalar_derivative(self, v: float) -> float:
        e2 = self.eps * self.eps
        s2 = v * v + e2
        s = math.sqrt(s2)
        ex = math.exp(-s / self.Delta)
        return self.A * (e2 / (s2 * s) * (1.0 + self.h * ex) - self.h * v * v / (self.Delta * s2) * ex)

    def scalar_bracket(self, x: float, lam: float) -> tuple[float, float]:
        m = lam * self.A * (1 + self.h)
        return x - m, x + m

    def __repr__(self) -> str:
        return f"PaperBitFriction(A={self.A}, eps={self.eps}, h={self.h}, Delta={self.Delta})"


def _velocity_weakening(law, cls: str, mu_s, mu_k, v_s, viscous) -> None:
    """The parameters of a law dropping from the static level μ_s to the kinetic μ_k over the
    velocity scale v_s, plus a viscous part (:class:`Stribeck`, :class:`LinearDrop`): validated and
    set on ``law``, with its defect γ = max(0, (μ_s − μ_k)/v_s − viscous) (both laws' initial slope
    of the drop; the largest entry's for array parameters) and ``monotone`` = (γ = 0)."""
    mu_s, mu_k, viscous = (_scale_param(cls, k, val, positive=False)
                           for k, val in (("mu_s", mu_s), ("mu_k", mu_k), ("viscous", viscous)))
    v_s = _scale_param(cls, "v_s", v_s, positive=True)
    law.mu_s, law.mu_k, law.v_s, law.viscous = mu_s, mu_k, v_s, viscous
    _one_size(law)
    _derived(law, mu_s, mu_k, v_s, viscous)


def _derived(law, mu_s, mu_k, v_s, viscous) -> None:
    """The attributes of a velocity-weakening law computed from its (validated) parameters."""
    law._ramp = (mu_s - mu_k) / v_s - viscous            # the drop's slope less the viscous part
    law._convex = np.asarray(mu_k <= mu_s)               # δ >= 0 at each entry (LinearDrop: min of the pieces)
    law._all_convex = bool(np.all(law._convex))
    d = np.maximum(0.0, law._ramp)
    law._defects = d if np.ndim(d) == 1 and np.any(d != d.flat[0]) else float(np.max(d))
    law.gamma = float(np.max(d))
    law.monotone = law.gamma == 0.0


def _take(law, idx):
    """:meth:`monotone.laws.ScalarLaw.take` without validating again: the entries of a validated law
    (the banded engine's local passes take the laws of their windows at every pass)."""
    n = law.size
    if n is None:
        return law
    new = object.__new__(type(law))
    vals = [np.ascontiguousarray(np.broadcast_to(getattr(law, p), (n,))[idx]) for p in ("mu_s", "mu_k", "v_s", "viscous")]
    new.mu_s, new.mu_k, new.v_s, new.viscous = vals
    _derived(new, *vals)
    return new


def _defects(law):
    """γ_i of each entry (:meth:`monotone.laws.ScalarLaw.defects`): (μ_s − μ_k)/v_s − viscous, >= 0."""
    return law._defects


def _rest_bounds(law, v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of a velocity-weakening law at v: the static interval [−μ_s, μ_s] at rest, the
    single value f (the sliding branch at v) elsewhere (:class:`Stribeck`, :class:`LinearDrop`)."""
    return np.where(v == 0, -law.mu_s, f), np.where(v == 0, law.mu_s, f)


class Stribeck(ScalarLaw):
    """Set-valued Stribeck friction
        F(v) = μ_s Sgn(v) + (μ_k − μ_s)(1 − e^{−|v|/v_s}) sgn(v) + viscous·v,
    static level μ_s at v = 0 (F(0) = [−μ_s, μ_s]) decaying to the kinetic level μ_k at speed
    v_s.  The smooth part is Lipschitz with slope ≥ viscous − (μ_s − μ_k)/v_s, so F + γI is
    maximal monotone with γ = max(0, (μ_s − μ_k)/v_s − viscous) (``gamma``; 0 and
    ``monotone`` True when μ_k ≥ μ_s).  Resolvent: 0 if |x| <= lam μ_s, else a scalar root,
    unique while 1 − lam γ > 0.

    The parameters may be 1-D arrays (one value per entry, e.g. μ_s and μ_k varying along the
    string); ``gamma`` is then the largest defect of the entries.
    """

    _params = ("mu_s", "mu_k", "v_s", "viscous")  # array parameters: batch_laws merges a family
    defects = _defects     # each entry's γ: a family of any γ merges into one law (batch_laws)
    take = _take
    proven_monotone = True      # the constructor checks the parameters (Stribeck: F + γI)
    exact_resolvent = False
    resolvent_tol = 1e-14

    def __init__(self, mu_s, mu_k, v_s, viscous=0.0):
        _velocity_weakening(self, "Stribeck", mu_s, mu_k, v_s, viscous)

    def _smooth_abs(self, w):
        """Value of F on v = w > 0 (odd extension)."""
        return self.mu_s + (self.mu_k - self.mu_s) * (1.0 - np.exp(-w / self.v_s)) + self.viscous * w

    def _smooth_abs_derivative(self, w):
        return (self.mu_k - self.mu_s) / self.v_s * np.exp(-w / self.v_s) + self.viscous

    def _bounds(self, v):
        v = np.asarray(v, float)
        w = np.abs(v)
        return _rest_bounds(self, v, np.sign(v) * self._smooth_abs(w))

    def _resolvent(self, x, lam):
        check_step(self, lam)
        x = np.asarray(x, float)
        # the compiled rule of monotone.roots, entry by entry (drill.model.friction_kernels)
        from drill.model.friction_kernels import stribeck_resolvent
        y, bad = stribeck_resolvent(x, lam, self.mu_s, self.mu_k, self.v_s, self.viscous)
        if bad >= 0:
            xb = float(x.reshape(-1)[bad])
            if xb != xb or not math.isfinite(xb):
                raise ValueError(f"Stribeck: resolvent argument is not finite ({xb})")
            raise ConvergenceError(f"Stribeck: root did not converge in 200 iterations (entry {bad}, x = {xb!r})")
        return y

    def _resolvent_numpy(self, x, lam):
        """The numpy path of :meth:`_resolvent` (:func:`monotone.roots.bracketed_roots`), kept as the
        reference of the compiled one (tests)."""
        check_step(self, lam)
        x = np.asarray(x, float)
        xs = np.atleast_1d(x)
        lam_a = np.broadcast_to(np.asarray(lam, float), xs.shape)
        ax = np.abs(xs)
        slide = ax > lam_a * self.mu_s
        out = np.zeros_like(xs)
        if np.any(slide):
            a = ax[slide]
            lam = lam_a[slide]
            if self.size is None:
                def fun(w, idx):
                    la = lam[idx]
                    return w + la * self._smooth_abs(w) - a[idx], 1.0 + la * self._smooth_abs_derivative(w)
            else:                                 # array parameters: those of the sliding entries
                ms, mk, vs, vi = (np.broadcast_to(q, xs.shape)[slide] for q in
                                  (self.mu_s, self.mu_k, self.v_s, self.viscous))

                def fun(w, idx):
                    la, s_, k_, v_ = lam[idx], ms[idx], mk[idx], vs[idx]
                    e = np.exp(-w / v_)
                    return (w + la * (s_ + (k_ - s_) * (1.0 - e) + vi[idx] * w) - a[idx],
                            1.0 + la * ((k_ - s_) / v_ * e + vi[idx]))

            sc = 1.0 + a
            w, _ = roots.bracketed_roots(fun, np.zeros_like(a), a.copy(), 0.5 * a, self.resolvent_tol * sc, 4e-16 * sc,
                                         name="Stribeck")
            out[slide] = np.sign(xs[slide]) * w
        return out.reshape(x.shape)

    def scalar_resolver(self):
        if self.size is not None:
            raise ValueError(f"Stribeck has array parameters ({self.size} entries): its float resolver is per "
                             "entry, use law.entry(i).scalar_resolver()")
        mu_s, mu_k, vs, visc, rtol = self.mu_s, self.mu_k, self.v_s, self.viscous, self.resolvent_tol
        exp, copysign = math.exp, math.copysign

        def stribeck(x: float, lam: float, v0: float | None = None) -> float:
            a = abs(x)
            if not a > lam * mu_s:
                if a != a:
                    raise ValueError(f"Stribeck: resolvent argument is not finite ({x})")
                return 0.0                       # sticking: |x| <= lam μ_s

            def fun(w):
                e = exp(-w / vs)
                return (w + lam * (mu_s + (mu_k - mu_s) * (1.0 - e) + visc * w) - a,
                        1.0 + lam * ((mu_k - mu_s) / vs * e + visc))
            sc = 1.0 + a
            w = roots.scalar_root(fun, 0.0, a, None if v0 is None else abs(v0), tol=rtol * sc, width=4e-16 * sc,
                                  name="Stribeck")[0]
            return copysign(w, x)
        return stribeck

    def slope(self, x, lam):
        """Alias of :meth:`resolvent_slope`."""
        return self.resolvent_slope(x, lam)

    def resolvent_slope(self, x, lam):
        """d/dx (I + lam F)⁻¹ x: 0 on the sticking set |x| <= lam μ_s, else 1/(1 + lam F'(v))."""
        x = np.asarray(x, float)
        v = self._resolvent(x, lam)
        d = 1.0 / (1.0 + lam * self._smooth_abs_derivative(np.abs(v)))
        return np.where(np.abs(x) > lam * self.mu_s, d, 0.0)

    def __repr__(self) -> str:
        return f"Stribeck(mu_s={self.mu_s}, mu_k={self.mu_k}, v_s={self.v_s}, viscous={self.viscous})"


class LinearDrop(ScalarLaw):
    """Velocity-weakening friction with a linear drop (a piecewise-linear Stribeck curve: Karnopp's
    static/kinetic levels joined by a linear ramp instead of a jump at a velocity threshold),

        F(v) = sgn(v)·(μ_s − (μ_s − μ_k)·min(|v|, v_s)/v_s) + viscous·v   (v ≠ 0),   F(0) = [−μ_s, μ_s]:

    the static level μ_s at rest, falling linearly to the kinetic level μ_k at |v| = v_s, then μ_k.
    On the ramp F' = viscous − (μ_s − μ_k)/v_s, beyond it F' = viscous, so F + γI is maximal monotone
    with γ = max(0, (μ_s − μ_k)/v_s − viscous) (``gamma``; ``monotone`` True when γ = 0, e.g. μ_k ≥
    μ_s).  It has the initial slope of :class:`Stribeck` with the same μ_s, μ_k, v_s (hence the same
    γ) and reaches μ_k at v_s instead of approaching it.

    Resolvent (closed form; ``lam`` λ with λγ < 1): J_λ x = y solves y + λF(y) ∋ x.  With a = |x|,
    δ = μ_s − μ_k, c = viscous:

    * a ≤ λμ_s: y = 0 (stick);
    * λμ_s < a ≤ a_k := v_s(1 + λc) + λμ_k: y = sgn(x) r_1, r_1 = (a − λμ_s)/(1 − λ(δ/v_s − c))   (the ramp);
    * a > a_k: y = sgn(x) r_2, r_2 = (a − λμ_k)/(1 + λc)   (the kinetic piece);

    computed without branches as y = sgn(x)·max(0, min(r_1, r_2)) for δ ≥ 0 (max(r_1, r_2) for δ < 0),
    the divisions as products with the reciprocal denominators (:meth:`pieces_at`).

    Proof of existence and uniqueness.  F is odd, so take x ≥ 0.  y = 0 solves the inclusion iff
    x ∈ λ[−μ_s, μ_s].  For y = w > 0 the inclusion is g(w) := w + λf(w) − a = 0 with f(w) =
    μ_s − δ min(w, v_s)/v_s + c w continuous and piecewise linear; g has slope 1 − λ(δ/v_s − c) ≥
    1 − λγ > 0 on (0, v_s) and 1 + λc > 0 beyond, so g is continuous and strictly increasing on
    (0, ∞), g(0⁺) = λμ_s − a, g → ∞.  Hence for a > λμ_s it has exactly one root w > 0 and y = 0 is
    not a solution; for a ≤ λμ_s it has none (g > g(0⁺) ≥ 0) and y = 0 is the one solution.  No
    y < 0 solves it: there F(y) = −f(|y|) with f ≥ min(μ_s, μ_k) ≥ 0, so y + λF(y) < 0 ≤ x.  The root lies on the ramp iff g(v_s) = v_s(1 + λc) + λμ_k − a ≥ 0,
    i.e. a ≤ a_k, where g is the linear function of the ramp piece: the two formulas above (they
    agree, y = v_s, at a = a_k).  The branch-free form: for δ ≥ 0, f is convex on (0, ∞) (its slope
    rises at v_s), so g is the maximum of the two affine functions l_1, l_2 extending its pieces, whose
    roots are r_1, r_2; g(w) ≤ 0 iff l_1(w) ≤ 0 and l_2(w) ≤ 0 iff w ≤ min(r_1, r_2), so the root is
    min(r_1, r_2) (and for a ≤ λμ_s, r_1 ≤ 0: max(0, ·) gives the stick); for δ < 0, g is concave, the
    minimum of l_1, l_2, and the root is max(r_1, r_2) (both ≤ 0 on the stick set).  So J_λ is single-valued and, I + λF being strongly monotone with
    modulus 1 − λγ, 1/(1 − λγ)-Lipschitz.  For λγ ≥ 1 the resolvent is refused (ValueError,
    :func:`monotone.laws.check_step`).

    The parameters may be 1-D arrays (one value per entry, e.g. μ_s and μ_k following the side force
    along the string); ``gamma`` is then the largest defect of the entries.
    """

    _params = ("mu_s", "mu_k", "v_s", "viscous")  # array parameters: batch_laws merges a family
    defects = _defects     # each entry's γ: a family of any γ merges into one law (batch_laws)
    take = _take
    proven_monotone = True      # the constructor checks the parameters (F + γI, the proof above)

    def __init__(self, mu_s, mu_k, v_s, viscous=0.0):
        _velocity_weakening(self, "LinearDrop", mu_s, mu_k, v_s, viscous)

    def pieces_at(self, lam):
        """(λμ_s, λμ_k, 1/(ramp denominator), 1/(kinetic denominator)) of the resolvent for the step
        ``lam`` (class docstring; the compiled layered loop uses the same expressions).  With array
        parameters and a scalar ``lam`` the last result is kept (a solver calls the resolvent with the same step many
        times, and with array parameters each call would recompute four arrays); callers must not
        modify the returned arrays."""
        keep = isinstance(self.mu_s, np.ndarray) and np.ndim(lam) == 0     # array parameters, one step
        if keep:
            kept = self.__dict__.get("_pieces")
            if kept is not None and kept[0] == lam:
                return kept[1]
        out = (lam * self.mu_s, lam * self.mu_k,
               1.0 / (1.0 - lam * self._ramp), 1.0 / (1.0 + lam * self.viscous))
        if keep:
            self._pieces = (float(lam), out)
        return out

    def _bounds(self, v):
        v = np.asarray(v, float)
        w = np.abs(v)
        f = np.sign(v) * (self.mu_s - (self.mu_s - self.mu_k) * (np.minimum(w, self.v_s) / self.v_s)) + self.viscous * v
        return _rest_bounds(self, v, f)

    def _resolvent(self, x, lam):
        check_step(self, lam)
        x = np.asarray(x, float)
        a = np.abs(x)
        ts, tk, ir, ik = self.pieces_at(lam)
        r1, r2 = (a - ts) * ir, (a - tk) * ik
        w = np.minimum(r1, r2) if self._all_convex else np.where(self._convex, np.minimum(r1, r2), np.maximum(r1, r2))
        return np.copysign(np.maximum(w, 0.0), x)

    def scalar_resolver(self):
        if self.size is not None:
            raise ValueError(f"LinearDrop has array parameters ({self.size} entries): its float resolver is per "
                             "entry, use law.entry(i).scalar_resolver()")
        mu_s, mu_k, vs, visc, g = self.mu_s, self.mu_k, self.v_s, self.viscous, self.gamma
        dv = (mu_s - mu_k) / vs - visc
        convex = mu_k <= mu_s
        copysign = math.copysign

        def linear_drop(x: float, lam: float, v0: float | None = None) -> float:
            a = abs(x)
            if not a > lam * mu_s:
                if a != a:
                    raise ValueError(f"LinearDrop: resolvent argument is not finite ({x})")
                return 0.0                                   # sticking: |x| <= λμ_s
            if g > 0 and not 1.0 - lam * g > 0:
                check_step(self, lam)
            r1 = (a - lam * mu_s) * (1.0 / (1.0 - lam * dv))
            r2 = (a - lam * mu_k) * (1.0 / (1.0 + lam * visc))
            w = min(r1, r2) if convex else max(r1, r2)
            return copysign(w, x) if w > 0.0 else 0.0
        return linear_drop

    def resolvent_slope(self, x, lam):
        """d/dx J_λ x: 0 on the stick set |x| <= λμ_s, 1/(1 − λ(δ/v_s − viscous)) on the ramp,
        1/(1 + λ viscous) on the kinetic piece."""
        x = np.asarray(x, float)
        a = np.abs(x)
        ts, tk, ir, ik = self.pieces_at(lam)
        ramp = ((a - ts) * ir <= (a - tk) * ik) == self._convex
        return np.where(a > ts, np.where(ramp, ir, ik), 0.0)

    def __repr__(self) -> str:
        return f"LinearDrop(mu_s={self.mu_s}, mu_k={self.mu_k}, v_s={self.v_s}, viscous={self.viscous})"


def resolvent_slope(law, x, lam) -> np.ndarray:
    """An element of the (Clarke) derivative of x ↦ (I + lam F)⁻¹ x, elementwise: the law's hook
    ``ScalarLaw.resolvent_slope`` (closed forms for Coulomb, the smooth laws and Stribeck; a
    central difference by default)."""
    lam = check_lambda(lam) if np.ndim(lam) == 0 else np.asarray(lam, float)
    return np.asarray(law.resolvent_slope(np.asarray(x, float), lam), float)


def resolvent_array(law, x, lam) -> np.ndarray:
    """(I + lam_i F)⁻¹ x_i elementwise with an array of parameters lam (all > 0): the law's
    ``resolvent_batch``."""
    x = np.asarray(x, float)
    lam = np.asarray(lam, float)
    if np.ndim(lam) == 0:
        return np.asarray(law.resolvent(x, float(lam)), float)
    return law.resolvent_batch(x, np.broadcast_to(lam, x.shape))
