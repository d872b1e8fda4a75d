"""The off-bottom start-up analytics of Aarsnes & Shor (2018) and the stick-slip measures of a run.

U. J. F. Aarsnes, R. J. Shor, "Torsional vibrations with bit off bottom: modeling, characterization
and field data validation", J. Petroleum Sci. Eng. 163 (2018) 712–721, §4 (eqs. 27–35).  For a string
with Coulomb friction torque F_c(ξ) per metre (static level), kinetic/static ratio f_rat and torsional
stiffness (J G)(ξ) (the model's ``shear_modulus``, G J_p in the field convention of
:mod:`drill.model.wellbore`), started from rest by a top drive at speed ω_TD:

* break-off torque (eq. 27)          τ_m = ∫₀ᴸ F_c dξ;
* torque band (eq. 30)               τ_m (1 − 2(1 − f_rat)) … τ_m  (the factor 2: the torque drop
  (1 − f_rat)τ_m at release travels up and is reflected negatively by the stiff top drive);
* top twist change (eqs. 31–33)      Δφ(0) = 2(1 − f_rat) ∫₀ᴸ τ(ξ)/(J G)(ξ) dξ,  τ(ξ) = ∫_ξᴸ F_c,
  computed as 2(1 − f_rat) ∫₀ᴸ F_c(s) C(s) ds with the compliance C(s) = ∫₀ˢ dξ/(J G) (Fubini;
  C is exact, piecewise linear, on sectioned strings);
* build-up time (eq. 34)             t_bu = Δφ(0)/ω_TD;
* period estimate (eq. 35)           t_bu + t_fp, t_fp the fundamental period of the string clamped at
  the top (a stiff top drive) and free at the bit (off bottom; the lumped bit inertia J kept): the
  lowest root of the sections' transfer matrix, 4 × the travel time Σ lᵢ/cᵢ for a uniform string
  with J → 0 (both are reported).

:func:`measure_stick_slip` gives the same quantities measured on a run (band, period, stuck fraction,
their per-cycle statistics); it lives in :mod:`drill.metrics`, the home of the stick-slip measures, and
is re-exported here.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from drill.metrics import StickSlipMeasures, autocorrelation_period, measure_stick_slip

__all__ = ["StartupAnalytics", "startup_analytics", "fixed_free_period", "travel_time", "StickSlipMeasures",
           "measure_stick_slip", "autocorrelation_period"]


def _sections(model):
    if model.sections is not None:
        return [(s.length, s.density, s.shear_modulus) for s in model.sections]
    if model.is_uniform:
        return [(model.length, float(model.density(0.0)), float(model.shear_modulus(0.0)))]
    raise ValueError("the start-up analytics need a piecewise-constant string (DrillString.from_sections) "
                     "or a uniform one")


def travel_time(model) -> float:
    """Σ lᵢ/cᵢ, cᵢ = √(Gᵢ/ρᵢ): the torsional wave's travel time from the top to the bit [s]."""
    return float(sum(l / math.sqrt(G / rho) for l, rho, G in _sections(model)))


def fixed_free_period(model) -> float:
    """The fundamental period [s] of the string clamped at ξ = 0 and free at the bit (with the bit inertia
    J and Γ of (1.1): J φ_tt(ℓ) = −Γ G φ_ξ(ℓ)).  Transfer matrix of section i (impedance Zᵢ = √(ρᵢGᵢ),
    kᵢ = ω/cᵢ) on (φ, M = G φ_ξ): φ⁺ = φ cos kl + M sin kl/(ωZ), M⁺ = −ωZ φ sin kl + M cos kl; from
    (φ, M)(0) = (0, 1) the lowest ω > 0 with M(ℓ) = (J/Γ) ω² φ(ℓ)."""
    secs = _sections(model)
    J = model.bit_inertia / model.Gamma

    def g(om: float) -> float:
        phi, M = 0.0, 1.0
        for l, rho, G in secs:
            Z, k = math.sqrt(rho * G), om / math.sqrt(G / rho)
            c, s = math.cos(k * l), math.sin(k * l)
            phi, M = phi * c + M * s / (om * Z), -om * Z * phi * s + M * c
        return M - J * om * om * phi

    from scipy.optimize import brentq

    om_guess = math.pi / (2.0 * travel_time(model))
    grid = np.linspace(1e-6 * om_guess, 4.0 * om_guess, 4001)
    vals = np.array([g(w) for w in grid])
    idx = np.flatnonzero(np.sign(vals[1:]) != np.sign(vals[:-1]))
    if idx.size == 0:
        raise ValueError("fixed_free_period: no mode below 4 × the uniform estimate (check the sections)")
    i = int(idx[0])
    om = brentq(g, grid[i], grid[i + 1], xtol=1e-14 * grid[i + 1], rtol=1e-14)
    return 2.0 * math.pi / om


@dataclass
class StartupAnalytics:
    """Aarsnes & Shor's start-up estimates (module docstring); SI units (N m, rad, s)."""

    tau_m: float
    f_rat: float
    band_low: float
    band_high: float
    twist_change: float
    omega_td: float
    build_up_time: float
    fundamental_period: float
    four_travel_times: float
    period: float

    def to_dict(self) -> dict:
        return {k: float(v) for k, v in asdict(self).items()}


def _gauss_pieces(points: np.ndarray, n_sub: int = 64, order: int = 8):
    gx, gw = np.polynomial.legendre.leggauss(order)
    xs, ws = [], []
    for a, b in zip(points[:-1], points[1:]):
        e = np.linspace(a, b, n_sub + 1)
        mid, half = 0.5 * (e[1:] + e[:-1]), 0.5 * np.diff(e)
        xs.append((mid[:, None] + half[:, None] * gx).ravel())
        ws.append((half[:, None] * gw).ravel())
    return np.concatenate(xs), np.concatenate(ws)


def startup_analytics(model, friction_torque: Callable[[np.ndarray], np.ndarray], *, f_rat: float,
                      omega_td: float, pieces=None) -> StartupAnalytics:
    """The estimates of eqs. 27–35 for ``model`` (a :class:`drill.DrillString`, piecewise constant)
    with the static friction torque per metre ``friction_torque`` (vectorised ξ ↦ F_c(ξ), e.g.
    :meth:`drill.model.wellbore.Wellbore.friction_torque`), kinetic/static ratio ``f_rat`` and the
    top-drive speed ``omega_td`` [rad/s].  ``pieces``: points where F_c is not smooth (the section
    boundaries are added); the integrals by composite Gauss–Legendre between them."""
    f_rat = float(f_rat)
    if not (0.0 < f_rat <= 1.0):
        raise ValueError(f"f_rat must be in (0, 1], got {f_rat}")
    omega_td = float(omega_td)
    if not (math.isfinite(omega_td) and omega_td > 0):
        raise ValueError(f"omega_td must be finite and > 0, got {omega_td}")
    secs = _sections(model)
    bps = np.concatenate([[0.0], np.cumsum([s[0] for s in secs])])
    pts = bps if pieces is None else np.unique(np.concatenate([bps, np.asarray(pieces, float)]))
    pts = pts[(pts >= 0) & (pts <= model.length)]
    x, w = _gauss_pieces(pts)
    F = np.asarray(friction_torque(x), float)
    if F.shape != x.shape or not np.all(np.isfinite(F)) or np.any(F < 0):
        raise ValueError("friction_torque(ξ) must return finite values >= 0 of the shape of ξ")
    # compliance C(s) = ∫_0^s dξ/(JG): exact on the sections
    Cb = np.concatenate([[0.0], np.cumsum([l / G for l, _, G in secs])])
    i = np.clip(np.searchsorted(bps, x, side="right") - 1, 0, len(secs) - 1)
    C = Cb[i] + (x - bps[i]) / np.array([G for _, _, G in secs])[i]
    tau_m = float(w @ F)
    dphi = 2.0 * (1.0 - f_rat) * float(w @ (F * C))
    t_bu = dphi / omega_td
    t_fp = fixed_free_period(model)
    return StartupAnalytics(tau_m=tau_m, f_rat=f_rat, band_low=tau_m * (1.0 - 2.0 * (1.0 - f_rat)), band_high=tau_m,
                            twist_change=dphi, omega_td=omega_td, build_up_time=t_bu, fundamental_period=t_fp,
                            four_travel_times=4.0 * travel_time(model), period=t_bu + t_fp)
