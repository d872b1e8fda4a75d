"""Stick-slip metrics, one home for every study: the regime of a bit-speed record and its stuck
fraction (:func:`classify_regime`), the period of a limit cycle (:func:`cycle_period`), the
stick-slip severity (max − min)/mean of the bit speed (:func:`severity`), the peak and RMS top
torque and the energy supplied at the top (:func:`stickslip_metrics`, all in one record).

Sign convention (paper (1.1)): the top traction u = G φ_ξ(0, t), the power supplied −u z; the
energy supplied over a window is ∫ −u z dt (trapezoidal rule on the samples).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["classify_regime", "cycle_period", "severity", "stuck_fraction", "energy_supplied", "StickSlipMetrics",
           "stickslip_metrics"]


def cycle_period(t: np.ndarray, y: np.ndarray, tail: float = 0.5) -> float:
    """Mean period of an oscillation over the final fraction ``tail`` of a record (default the
    second half): spacing of the upward crossings of the mid level (max + min)/2 (nan if fewer
    than two crossings)."""
    if not (0.0 < tail <= 1.0):
        raise ValueError(f"tail must be in (0, 1], got {tail}")
    t, y = np.asarray(t), np.asarray(y)
    h = int(t.size * (1.0 - tail))
    tt, yy = t[h:], y[h:]
    mid = 0.5 * (yy.max() + yy.min())
    if yy.max() - yy.min() <= 1e-9 * max(1.0, abs(mid)):
        return float("nan")
    up = np.flatnonzero((yy[:-1] < mid) & (yy[1:] >= mid))
    if up.size < 2:
        return float("nan")
    tc = tt[up] + (mid - yy[up]) / (yy[up + 1] - yy[up]) * (tt[up + 1] - tt[up])
    return float(np.mean(np.diff(tc)))


def stuck_fraction(y: np.ndarray, stick_tol: float) -> float:
    """The fraction of the samples with |y| <= stick_tol."""
    return float(np.mean(np.abs(np.asarray(y)) <= stick_tol))


def classify_regime(y: np.ndarray, stick_tol: float) -> tuple[str, float]:
    """Regime of a bit-velocity record (use the final part of a run): "sticking" (|y| <= tol
    throughout), "pure slip" (never), "stick-slip" (both); and the stuck fraction."""
    stuck = np.abs(np.asarray(y)) <= stick_tol
    frac = float(np.mean(stuck))
    if stuck.all():
        return "sticking", frac
    if not stuck.any():
        return "pure slip", frac
    return "stick-slip", frac


def severity(y: np.ndarray) -> float:
    """Stick-slip severity (max − min)/mean of the bit speed over the record (inf for a zero mean:
    a stalled bit with any motion; 0 for a constant nonzero speed)."""
    y = np.asarray(y, float)
    mean = float(np.mean(y))
    spread = float(y.max() - y.min())
    if mean == 0.0:
        return 0.0 if spread == 0.0 else float("inf")
    return spread / abs(mean)


def energy_supplied(t: np.ndarray, z: np.ndarray, u: np.ndarray) -> float:
    """∫ −u z dt over the record (trapezoidal rule): the work of the top drive."""
    p = -np.asarray(u, float) * np.asarray(z, float)
    return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(np.asarray(t, float))))


@dataclass
class StickSlipMetrics:
    """The stick-slip metrics of one run over a window [t_from, T]: the regime ("sticking",
    "stick-slip", "steady" = pure slip with severity below ``steady_tol``, "oscillating" = pure
    slip above it), stuck fraction, severity, limit-cycle period (nan without a cycle), mean bit
    speed, peak |u| and RMS u at the top, and the energy supplied ∫ −u z dt."""

    regime: str
    stuck_fraction: float
    severity: float
    period: float
    y_mean: float
    peak_torque: float
    rms_torque: float
    energy_supplied: float

    def as_dict(self) -> dict:
        """The metrics as a plain dict."""
        return asdict(self)


def stickslip_metrics(t: np.ndarray, y: np.ndarray, z: np.ndarray, u: np.ndarray, *, t_from: float = 0.0,
                      stick_tol: float = 1e-10, steady_tol: float = 0.05) -> StickSlipMetrics:
    """The :class:`StickSlipMetrics` of a record (t, y, z, u) on the window t >= ``t_from``."""
    t = np.asarray(t, float)
    if not (np.isfinite(t_from) and t_from < t[-1]):
        raise ValueError(f"t_from must be finite and < T = {t[-1]:g}, got {t_from}")
    if not (np.isfinite(steady_tol) and steady_tol > 0):
        raise ValueError(f"steady_tol must be finite and > 0, got {steady_tol}")
    w = t >= t_from
    tw, yw, zw, uw = t[w], np.asarray(y, float)[w], np.asarray(z, float)[w], np.asarray(u, float)[w]
    regime, frac = classify_regime(yw, stick_tol)
    sev = severity(yw)
    if regime == "pure slip":
        regime = "steady" if sev < steady_tol else "oscillating"
    per = cycle_period(tw, yw, tail=1.0) if regime != "steady" else float("nan")
    return StickSlipMetrics(regime=regime, stuck_fraction=frac, severity=sev, period=per, y_mean=float(np.mean(yw)),
                            peak_torque=float(np.max(np.abs(uw))), rms_torque=float(np.sqrt(np.mean(uw * uw))),
                            energy_supplied=energy_supplied(tw, zw, uw))
