"""Stick-slip metrics, one home for every study: the regime of a bit-speed record and its stuck
fraction (:func:`classify_regime`), the period of a limit cycle (:func:`cycle_period`), the
stick-slip severity (max − min)/mean of the bit speed (:func:`severity`), the peak and RMS top
torque and the energy supplied at the top (:func:`stickslip_metrics`, all in one record); the
field measures of a run over a window (:func:`measure_stick_slip`: the motor torque's band and
period by :func:`autocorrelation_period`, the bit's slip onsets and stuck fraction) with their
per-cycle statistics and sampling uncertainty (:func:`cycle_statistics`: the stuck time of each
cycle between consecutive slip onsets, the standard errors of the stuck fraction and of the period).

Sign convention (paper (1.1)): the top traction u = G φ_ξ(0, t), the power supplied −u z; the
energy supplied over a window is ∫ −u z dt (trapezoidal rule on the samples).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

__all__ = ["classify_regime", "cycle_period", "severity", "stuck_fraction", "energy_supplied", "StickSlipMetrics",
           "stickslip_metrics", "CycleStatistics", "cycle_statistics", "StickSlipMeasures", "measure_stick_slip",
           "autocorrelation_period"]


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


@dataclass
class CycleStatistics:
    """Per-cycle statistics of a stick-slip record, a cycle running from one slip onset of the bit to
    the next (:func:`cycle_statistics`): the stuck time ``stuck_durations[i]`` and the length
    ``cycle_lengths[i]`` of each of the ``n_cycles`` whole cycles [s], the stuck fraction over the whole
    cycles Σ sᵢ / Σ Tᵢ with its standard error, and the mean onset spacing (the period) with its
    sample standard deviation and standard error, the lag-1 autocorrelation of the residuals
    sᵢ − f̂ Tᵢ (a check of the errors' independence assumption) and both errors by batch means (which
    allow for correlated cycles); None where there are too few cycles."""

    stuck_durations: np.ndarray
    cycle_lengths: np.ndarray
    n_cycles: int
    cycle_stuck_fraction: float | None
    stuck_fraction_se: float | None
    onset_period: float | None
    onset_period_std: float | None
    onset_period_se: float | None
    stuck_lag1_correlation: float | None = None
    stuck_fraction_se_batch: float | None = None
    onset_period_se_batch: float | None = None


def _ratio_se(s: np.ndarray, T: np.ndarray) -> float:
    """The ratio estimator's standard error √(Σ (sᵢ − f̂ Tᵢ)² / (n (n − 1))) / T̄, f̂ = Σ s / Σ T (n ≥ 2)."""
    n = s.size
    f = float(np.sum(s) / np.sum(T))
    return float(math.sqrt(np.sum((s - f * T) ** 2) / (n * (n - 1))) / np.mean(T))


def cycle_statistics(stuck_durations, cycle_lengths) -> CycleStatistics:
    """The stuck fraction and period of n whole stick-slip cycles (stuck times sᵢ, lengths Tᵢ) and their
    sampling uncertainty.

    Stuck fraction: the ratio estimator f̂ = Σ sᵢ / Σ Tᵢ.  Its standard error is that of a ratio
    estimator (Cochran, *Sampling Techniques*, 3rd ed. 1977, §6.3, eq. 6.9 without the finite-population
    factor; the regenerative method of simulation output analysis, Crane & Iglehart 1975, Asmussen &
    Glynn, *Stochastic Simulation* 2007, §IV.4): if the cycles are independent and identically
    distributed, √n (f̂ − f) → N(0, Var(s − f T)/E[T]²), estimated by

        SE(f̂) = √( Σ (sᵢ − f̂ Tᵢ)² / (n (n − 1)) ) / T̄,   T̄ = (1/n) Σ Tᵢ;

    for cycles of equal length T it is the textbook standard error of the mean of the per-cycle
    fractions sᵢ/T, std(sᵢ/T)/√n (std with n − 1).  Period: the mean spacing T̄ of the slip onsets, its
    standard deviation S_T (n − 1) and standard error S_T/√n.  Both need n ≥ 2 cycles (None below);
    f̂ and T̄ need n ≥ 1.  ``stuck_lag1_correlation``: r₁ = Σ dᵢ dᵢ₊₁ / Σ dᵢ², dᵢ = sᵢ − f̂ Tᵢ (n ≥ 3), a check of
    the independence: for an AR(1)-like dependence the variance of f̂ is about (1 + r₁)/(1 − r₁) times
    the one the standard error assumes.

    Batch means (``stuck_fraction_se_batch``, ``onset_period_se_batch``; n ≥ 9): the same errors from
    the m = ⌊n/b⌋ consecutive batches of b = ⌊√n⌋ cycles (their stuck-time and length sums; the
    trailing n − m b cycles left out, the error scaled by √(m b / n) to that of all n; Schmeiser, Oper. Res. 30 (1982) 556–568; b = √n as in Flegal &
    Jones, Ann. Statist. 38 (2010) 1034–1070): correlation within a batch is kept in its sums, so
    these stay honest for cycles correlated over a few cycles, where the plain ones understate.

    What the errors assume: the cycles are a sample of a stationary motion (no start-up transient in
    the window) that is independent from cycle to cycle, or weakly dependent (correlations dying out
    within a few cycles).  Positively correlated cycles make the true error larger than the one
    reported, negatively correlated ones smaller (jitter in locating the onsets alone makes successive
    spacings negatively correlated, so S_T/√n then overstates the period's error).  With few cycles
    the standard error is itself uncertain (relative error about 1/√(2(n − 1))) and ± 2 SE is narrower
    than a 95 % interval (Student's t with n − 1 degrees of freedom: 2.78 for n = 5)."""
    s = np.asarray(stuck_durations, float)
    T = np.asarray(cycle_lengths, float)
    if s.ndim != 1 or s.shape != T.shape:
        raise ValueError(f"stuck_durations and cycle_lengths must be 1-D of one length, got shapes {s.shape}, {T.shape}")
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(T))):
        raise ValueError("stuck_durations and cycle_lengths must be finite")
    if np.any(T <= 0):
        raise ValueError("cycle_lengths must be > 0")
    if np.any(s < 0) or np.any(s > T * (1.0 + 1e-9)):
        raise ValueError("stuck_durations must satisfy 0 <= stuck_durations[i] <= cycle_lengths[i]")
    n = int(s.size)
    frac = se_f = per = std_T = se_T = None
    if n >= 1:
        frac = float(np.sum(s) / np.sum(T))
        per = float(np.mean(T))
    if n >= 2:
        se_f = _ratio_se(s, T)
        std_T = float(np.std(T, ddof=1))
        se_T = std_T / math.sqrt(n)
    se_fb = se_Tb = None
    if n >= 9:
        b = math.isqrt(n)
        m = n // b
        sb, Tb = s[:m * b].reshape(m, b).sum(axis=1), T[:m * b].reshape(m, b).sum(axis=1)
        scale = math.sqrt(m * b / n)        # the batches' error, of m b cycles, for the estimate from all n
        se_fb = _ratio_se(sb, Tb) * scale
        se_Tb = float(np.std(Tb / b, ddof=1)) / math.sqrt(m) * scale
    r1 = None
    if n >= 3:
        d = s - frac * T
        dd = float(np.sum(d * d))
        r1 = float(np.sum(d[:-1] * d[1:]) / dd) if dd > 1e-24 * float(np.sum(T * T)) else None
    return CycleStatistics(stuck_durations=s, cycle_lengths=T, n_cycles=n, cycle_stuck_fraction=frac,
                           stuck_fraction_se=se_f, onset_period=per, onset_period_std=std_T, onset_period_se=se_T,
                           stuck_lag1_correlation=r1, stuck_fraction_se_batch=se_fb, onset_period_se_batch=se_Tb)


@dataclass
class StickSlipMeasures:
    """Measured on a run over the window [t0, t1]: the motor torque's band (min, max) and mean [N m],
    its period [s] (the first maximum of its autocorrelation after the first zero; None if the torque
    does not oscillate), the mean time between the bit's slip onsets ``onset_period`` (None without
    two onsets), the stuck fraction (share of the window with |bit speed| <= ``stick_speed``) and the
    onsets.

    Per cycle (a cycle: from one slip onset to the next, :func:`cycle_statistics`): the stuck time of
    each whole cycle ``stuck_durations`` [s] and their number ``n_cycles`` (0 without two onsets), the
    stuck fraction over the whole cycles ``cycle_stuck_fraction`` (first to last onset; the window's
    ``stuck_fraction`` differs from it by the two part cycles at the window's ends), the standard error
    ``stuck_fraction_se`` of the stuck fraction (the ratio estimator's over the cycles, the sampling
    uncertainty of both fractions, as the part cycles are of the same motion), the spread
    ``onset_period_std`` of the onset spacings and the standard error ``onset_period_se`` of
    ``onset_period``; None where too few cycles (fewer than 2 onsets for the fraction, 3 for the
    errors), and the lag-1 autocorrelation of the cycles' stuck-time residuals
    ``stuck_lag1_correlation`` (None below 3 cycles).  The errors assume cycles independent or weakly
    dependent (:func:`cycle_statistics`); a clearly positive ``stuck_lag1_correlation`` says they
    understate the uncertainty; the batch-means errors ``stuck_fraction_se_batch`` and
    ``onset_period_se_batch`` (9 cycles or more) allow for such correlation."""

    window: tuple
    torque_min: float
    torque_max: float
    torque_mean: float
    period: float | None
    stuck_fraction: float
    onsets: np.ndarray
    stick_speed: float
    onset_period: float | None = None
    stuck_durations: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_cycles: int = 0
    cycle_stuck_fraction: float | None = None
    stuck_fraction_se: float | None = None
    onset_period_std: float | None = None
    onset_period_se: float | None = None
    stuck_lag1_correlation: float | None = None
    stuck_fraction_se_batch: float | None = None
    onset_period_se_batch: float | None = None

    def to_dict(self) -> dict:
        """The measures as plain Python numbers, lists and None (JSON-safe)."""
        return {"window": [float(self.window[0]), float(self.window[1])], "torque_min": self.torque_min,
                "torque_max": self.torque_max, "torque_mean": self.torque_mean, "period": self.period,
                "onset_period": self.onset_period,
                "stuck_fraction": self.stuck_fraction, "slip_onsets": [float(v) for v in self.onsets],
                "stick_speed": self.stick_speed, "stuck_durations": [float(v) for v in self.stuck_durations],
                "n_cycles": int(self.n_cycles), "cycle_stuck_fraction": self.cycle_stuck_fraction,
                "stuck_fraction_se": self.stuck_fraction_se, "onset_period_std": self.onset_period_std,
                "onset_period_se": self.onset_period_se, "stuck_lag1_correlation": self.stuck_lag1_correlation,
                "stuck_fraction_se_batch": self.stuck_fraction_se_batch,
                "onset_period_se_batch": self.onset_period_se_batch}


def measure_stick_slip(t, motor_torque, bit_speed, window: tuple, stick_speed: float,
                       slip_speed: float | None = None) -> StickSlipMeasures:
    """Band, period and stuck fraction of a run and their per-cycle statistics (see
    :class:`StickSlipMeasures`).  Slip onsets with hysteresis: after the bit was stuck (|bit speed| <=
    ``stick_speed``), the onset is the last stuck sample before |bit speed| first exceeds ``slip_speed``
    (default 10 × stick_speed), so a speed chattering about the sticking threshold counts once, and
    onsets closer than a quarter of the torque's period are one (a light bit ringing at the release);
    ``period`` is the motor torque's (:func:`autocorrelation_period`), ``onset_period`` the mean spacing
    of the onsets; the stuck fraction weights samples by their step (the step ending at a sample counts
    as stuck when the sample is), and so does each cycle's stuck time (the steps from one onset sample
    to the next)."""
    t, M, y = (np.asarray(a, float) for a in (t, motor_torque, bit_speed))
    t0, t1 = float(window[0]), float(window[1])
    if not (t0 < t1):
        raise ValueError(f"window must be (t0, t1) with t0 < t1, got {window}")
    slip = 10.0 * float(stick_speed) if slip_speed is None else float(slip_speed)
    if not slip > stick_speed:
        raise ValueError(f"slip_speed must be > stick_speed ({stick_speed}), got {slip_speed}")
    sel = (t >= t0) & (t <= t1)
    if np.count_nonzero(sel) < 2:
        raise ValueError(f"window {window} holds fewer than 2 samples of the run")
    ts, Ms, ys = t[sel], M[sel], np.abs(y[sel])
    stuck = ys <= stick_speed
    dt = np.diff(ts)
    frac = float(np.sum(dt * stuck[1:]) / np.sum(dt))
    idx, last_stuck = [], None
    for k in range(ts.size):
        if stuck[k]:
            last_stuck = k
        elif last_stuck is not None and ys[k] > slip:
            idx.append(last_stuck)
            last_stuck = None
    idx = np.array(idx, dtype=int)
    period = autocorrelation_period(ts, Ms)
    if period is not None and idx.size > 1:     # a light bit ringing at the release: one onset per cycle
        keep = [0]
        for i in range(1, idx.size):
            if ts[idx[i]] - ts[idx[keep[-1]]] >= 0.25 * period:
                keep.append(i)
        idx = idx[keep]
    onsets = ts[idx]
    # each cycle's stuck time: the stuck steps from one onset sample to the next
    cum = np.concatenate([[0.0], np.cumsum(dt * stuck[1:])])
    cyc = cycle_statistics(cum[idx[1:]] - cum[idx[:-1]], np.diff(onsets))
    onset_period = float(np.mean(np.diff(onsets))) if onsets.size >= 2 else None
    mean = float(np.sum(0.5 * (Ms[1:] + Ms[:-1]) * dt) / np.sum(dt))
    return StickSlipMeasures(window=(t0, t1), torque_min=float(Ms.min()), torque_max=float(Ms.max()),
                             torque_mean=mean, period=period, stuck_fraction=frac,
                             onsets=onsets, stick_speed=float(stick_speed), onset_period=onset_period,
                             stuck_durations=cyc.stuck_durations, n_cycles=cyc.n_cycles,
                             cycle_stuck_fraction=cyc.cycle_stuck_fraction, stuck_fraction_se=cyc.stuck_fraction_se,
                             onset_period_std=cyc.onset_period_std, onset_period_se=cyc.onset_period_se,
                             stuck_lag1_correlation=cyc.stuck_lag1_correlation,
                             stuck_fraction_se_batch=cyc.stuck_fraction_se_batch,
                             onset_period_se_batch=cyc.onset_period_se_batch)


def autocorrelation_period(t, x) -> float | None:
    """The period of an oscillating signal: the lag of the first maximum of its (unbiased) autocorrelation
    after its first negative value (lags up to half the record; the first local maximum within 80 % of
    the highest, since a periodic signal's unbiased autocorrelation peaks about equally at every
    multiple), refined by a parabola through the three samples around it; the
    signal is resampled onto a uniform grid of its mean step first.  None when the autocorrelation
    never turns negative (no oscillation) or the signal is constant."""
    t, x = np.asarray(t, float), np.asarray(x, float)
    h = (t[-1] - t[0]) / (t.size - 1)
    xu = np.interp(t[0] + h * np.arange(t.size), t, x)
    xu = xu - xu.mean()
    if not np.any(xu):
        return None
    n = xu.size
    f = np.fft.rfft(xu, 2 * n)
    r = np.fft.irfft(f * np.conj(f))[:n] / (n - np.arange(n))     # unbiased: no drift of the peak to shorter lags
    r /= r[0]
    neg = np.flatnonzero(r < 0)
    if neg.size == 0:
        return None
    i0 = int(neg[0])
    half = n // 2
    if i0 >= half:
        return None
    seg = r[i0:half]
    peaks = np.flatnonzero((seg[1:-1] >= seg[:-2]) & (seg[1:-1] > seg[2:])) + 1
    if peaks.size == 0 or seg[peaks].max() <= 0:
        return None
    k = i0 + int(peaks[np.flatnonzero(seg[peaks] >= 0.8 * seg[peaks].max())[0]])
    a, b, c = r[k - 1], r[k], r[k + 1]
    den = a - 2 * b + c
    shift = 0.5 * (a - c) / den if den != 0 else 0.0
    return float((k + shift) * h)
