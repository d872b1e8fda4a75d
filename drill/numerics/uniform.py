"""The uniform drill string's data and two independent checks of computed solutions (paper §3.3):

* :func:`uniform_parameters`, :func:`initial_functions` -- the constant (ρ, G) of a uniform string
  and its initial data (τ0, v0, y0), as the characteristics solver (:mod:`drill.numerics.characteristics`)
  and the checks read them;
* :func:`dalembert` -- the d'Alembert formula (3.6) of Thm 3.5 by quadrature;
* :func:`delay_residual` -- the residual of the delay form (3.12') of the bit dynamics on any
  computed solution (of ``drill.simulate`` or the characteristics solver).

All are re-exported by :mod:`drill.numerics.characteristics` (``drill.numerics.characteristics.delay_residual``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from drill.model.drill_string import DrillString, finite_number
from drill.result import SimulationResult

__all__ = ["uniform_parameters", "initial_functions", "dalembert", "delay_residual", "DelayResidual"]


def uniform_parameters(model: DrillString, rotor: bool = False) -> tuple[float, float]:
    """(ρ, G) of a uniform string without distributed friction; ``rotor``: a top-drive rotor
    (``model.top_inertia`` > 0) is accepted (the characteristics solver carries it; the exact
    formulas (3.6), (3.12') of this module are for the paper's model without it)."""
    if not isinstance(model, DrillString):
        raise ValueError(f"model must be a drill.DrillString, got {type(model).__name__}")
    if not model.is_uniform:
        raise ValueError("model must have constant density and shear_modulus for the characteristics "
                         "solution (Thm 3.5); use drill.simulate for variable coefficients")
    if model.distributed_friction is not None:
        raise ValueError("model.distributed_friction must be None (F_d = 0) for the characteristics "
                         "solution; use drill.simulate with distributed friction")
    if model.top_inertia and not rotor:
        raise ValueError("model.top_inertia must be 0 for the d'Alembert formula (3.6) and the delay form (3.12') "
                         "of the paper's model (1.1), which has no top rotor")
    rho = float(model.density(np.array([0.0]))[0])
    G = float(model.shear_modulus(np.array([0.0]))[0])
    return rho, G


def initial_functions(model: DrillString, initial):
    """(τ0, v0, y0) from the model, overridden by ``initial`` (mapping with keys strain,
    velocity, bit_velocity; floats or vectorised callables of ξ)."""
    tau0, v0, y0 = model.initial_strain, model.initial_velocity, model.initial_bit_velocity
    if initial is None:
        return tau0, v0, y0
    if not isinstance(initial, Mapping):
        raise ValueError("initial must be None or a mapping with keys 'strain', 'velocity', "
                         f"'bit_velocity', got {type(initial).__name__}")
    bad = set(initial) - {"strain", "velocity", "bit_velocity"}
    if bad:
        raise ValueError(f"initial has unknown keys {sorted(bad)}; allowed: strain, velocity, bit_velocity")

    def fn(name, p):
        if callable(p):
            return lambda x, _p=p: np.broadcast_to(np.asarray(_p(np.asarray(x, float)), float),
                                                   np.shape(x)).astype(float)
        val = finite_number(f"initial['{name}']", p, "a number or a callable of ξ")
        return lambda x, _v=val: np.full(np.shape(x), _v)

    if "strain" in initial:
        tau0 = fn("strain", initial["strain"])
    if "velocity" in initial:
        v0 = fn("velocity", initial["velocity"])
        if "bit_velocity" not in initial:
            y0 = float(v0(np.array([model.length]))[0])
    if "bit_velocity" in initial:
        try:
            y0 = float(initial["bit_velocity"])
        except (TypeError, ValueError):
            raise ValueError(f"initial['bit_velocity'] must be a number, got {initial['bit_velocity']!r}") from None
    if not math.isfinite(y0):
        raise ValueError(f"initial bit_velocity must be finite, got {y0}")
    if not model.bit_friction.in_domain(y0):
        raise ValueError(f"initial bit_velocity must lie in dom F_e (Thm 3.4), got {y0}")
    return tau0, v0, y0


# ----------------------------------------------------------------------------------------------
# checks: d'Alembert (3.6) and the delay form (3.12)
# ----------------------------------------------------------------------------------------------
def dalembert(phi0: Callable[[float], float], v0: Callable[[float], float],
              h: Callable[[float, float], float] | None, c: float, xi, t, *, tol: float = 1e-10) -> np.ndarray:
    """The d'Alembert solution (3.6) of Thm 3.5 of φ_tt − c² φ_ξξ = h on the real line,

        φ(ξ,t) = ½(φ0(ξ−ct) + φ0(ξ+ct)) + (1/2c)∫_{ξ−ct}^{ξ+ct} v0(s) ds
                 + (1/2c)∫_0^t ∫_{ξ−c(t−τ)}^{ξ+c(t−τ)} h(s,τ) ds dτ,

    evaluated by adaptive quadrature (scipy ``quad``/``dblquad``) at the broadcast points
    (xi, t), t >= 0.  ``phi0``, ``v0`` are scalar functions on R (extend data given on [0, ℓ]
    yourself, e.g. evenly about ξ = 0 for a free end), ``h`` a scalar function of (s, τ) or None.
    A ValueError is raised if the quadrature error estimate exceeds ``tol`` (relative).
    """
    from scipy import integrate

    try:
        c = float(c)
    except (TypeError, ValueError):
        raise ValueError(f"c must be a positive number, got {c!r}") from None
    if not math.isfinite(c) or c <= 0:
        raise ValueError(f"c must be finite and > 0 (wave speed), got {c}")
    X, Tt = np.broadcast_arrays(np.asarray(xi, float), np.asarray(t, float))
    if np.any(Tt < 0) or not np.all(np.isfinite(Tt)) or not np.all(np.isfinite(X)):
        raise ValueError("t must be finite and >= 0 and xi finite")
    out = np.empty(X.shape)
    for idx in np.ndindex(X.shape):
        x, tt = float(X[idx]), float(Tt[idx])
        val = 0.5 * (float(phi0(x - c * tt)) + float(phi0(x + c * tt)))
        if tt > 0:
            iv, err = integrate.quad(lambda s: float(v0(s)), x - c * tt, x + c * tt, epsabs=tol, epsrel=tol,
                                     limit=200)
            if err > tol * max(1.0, abs(iv)) * 10:
                raise ValueError(f"dalembert: quadrature of v0 did not converge (error estimate {err:.2e})")
            val += iv / (2.0 * c)
            if h is not None:
                ih, err = integrate.dblquad(lambda s, tau: float(h(s, tau)), 0.0, tt,
                                            lambda tau: x - c * (tt - tau), lambda tau: x + c * (tt - tau),
                                            epsabs=tol, epsrel=tol)
                if err > tol * max(1.0, abs(ih)) * 10:
                    raise ValueError(f"dalembert: quadrature of h did not converge (error estimate {err:.2e})")
                val += ih / (2.0 * c)
        out[idx] = val
    return out if out.ndim else float(out)


@dataclass
class DelayResidual:
    """Per-step residual of the integrated delay equation (3.12') on a computed solution.

    ``t`` are the step midpoints, ``residual[k]`` the distance (a torque) of
    −J(y_{k+1} − y_k)/h − (ΓG/c)·mean(y − w_in) from the hull F_e(y_k) ∪ F_e(y_{k+1}),
    where w_in(t) = z(t−ω) − (c/G)u(t−ω) for t >= ω and the initial-data invariant before.
    ``max`` is its maximum, ``rms`` its root mean square.
    """

    t: np.ndarray
    residual: np.ndarray

    @property
    def max(self) -> float:
        """The largest per-step residual of the delay equation (3.12')."""
        return float(np.max(self.residual))

    @property
    def rms(self) -> float:
        """The root mean square of the per-step residuals of the delay equation (3.12')."""
        return float(np.sqrt(np.mean(self.residual ** 2)))


def delay_residual(result: SimulationResult, model: DrillString, initial: Mapping | None = None) -> DelayResidual:
    """Residual of the delay form (3.12) of the bit dynamics, in the convention of (1.1):

        J y'(t) ∈ −(ΓG/c)( y(t) − z(t−ω) + (c/G) u(t−ω) ) − F_e(y(t)),     t >= ω,

    and J y' ∈ −(ΓG/c)(y − v0(ℓ−ct) + cτ0(ℓ−ct)) − F_e(y) for t < ω, integrated over each step
    of ``result`` (trapezoidal rule for the linear part, the monotone hull of F_e at the two
    ends for the friction, so that sticking and stick/slip transitions are measured
    correctly).  Delayed samples are read exactly when ω/dt is an integer and interpolated
    linearly otherwise.  Works on the output of any solver (``drill.simulate`` or
    :func:`simulate`) on a uniform time grid; it is the check that y, z, u are consistent with
    the paper's delay equation.  For :func:`simulate` (midpoint scheme) the residual vanishes to
    rounding by construction of the step, except at steps where a jump of z or u passes (only
    the right limits are stored in a result), so there it checks the top/bit bookkeeping; for
    the PDE solver it is a discretisation error that decreases under refinement.
    """
    rho, G = uniform_parameters(model)
    c, omega = model.wave_speed, model.delay
    J, a = model.bit_inertia, model.Gamma * G / c
    t = np.asarray(result.t, float)
    y, z, u = np.asarray(result.y, float), np.asarray(result.z, float), np.asarray(result.u, float)
    if t.size < 2:
        raise ValueError("result must contain at least two samples")
    h = np.diff(t)
    if np.max(np.abs(h - h[0])) > 1e-9 * h[0]:
        raise ValueError("result.t must be a uniform grid")
    h0 = float(h[0])
    tau0, v0, _ = initial_functions(model, initial)
    win = np.empty(t.size)
    early = t < omega * (1 - 1e-12)
    xb = np.clip(model.length - c * t[early], 0.0, model.length)
    win[early] = np.asarray(v0(xb), float) - c * np.asarray(tau0(xb), float)
    late = ~early
    q = omega / h0
    D = round(q)
    winL = win.copy()
    if abs(q - D) <= 1e-9 * max(q, 1.0):
        idx = np.flatnonzero(late) - D
        win[late] = z[idx] - u[idx] * c / G
        winL[late] = win[late]
        if D < t.size:      # left limit at t = ω: the initial data at ξ = 0 (a jump if u(0) != Gτ0(0))
            e0 = np.array([0.0])
            winL[D] = float(v0(e0)[0] - c * tau0(e0)[0])
    else:
        ts = t[late] - omega
        win[late] = np.interp(ts, t, z) - np.interp(ts, t, u) * c / G
        winL[late] = win[late]
    lhs = -J * np.diff(y) / h0 - a * (0.5 * (y[1:] + y[:-1]) - 0.5 * (win[:-1] + winL[1:]))
    lo, hi = model.bit_friction.bounds(y)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if np.any(np.isnan(lo)):
        raise ValueError("result.y leaves dom F_e")
    L = np.minimum(lo[1:], lo[:-1])
    H = np.maximum(hi[1:], hi[:-1])
    r = np.maximum(0.0, np.maximum(L - lhs, lhs - H))
    return DelayResidual(t=0.5 * (t[1:] + t[:-1]), residual=r)
