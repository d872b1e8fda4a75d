"""drill.metrics: the per-cycle statistics of the stick-slip measures (cycle_statistics,
measure_stick_slip's stuck time per cycle between consecutive slip onsets, the standard errors of the
stuck fraction and the period) on synthetic records whose values are known: a square wave of known
duty cycle and period, irregular sequences of known stuck durations (the standard error against the
textbook formulas), a Monte Carlo check that the standard error is the spread of the estimator over
independent records, and the edge cases (fewer than two onsets: None, never NaN)."""
import json
import math

import numpy as np
import pytest

from drill.metrics import cycle_statistics, measure_stick_slip

H = 1e-3          # sample step [s]
SLIP = 8.0        # the bit's speed while slipping [rad/s] (above slip_speed = 10 × 0.5)


def _record(stuck, slipping, t_lead=1.0):
    """A bit speed record: a slip of ``t_lead`` s, then cycles i of ``stuck[i]`` s at rest followed by
    ``slipping[i]`` s at speed SLIP (every duration a whole number of samples); the motor torque a sine
    of the mean cycle length (its autocorrelation period, which decides the merging of onsets closer
    than a quarter of it, is then that length).  Returns t, torque, speed and the cycles' start times."""
    n_lead = round(t_lead / H)
    y, starts, k = [np.full(n_lead, SLIP)], [], n_lead
    for s, g in zip(stuck, slipping):
        ns, ng = round(s / H), round(g / H)
        starts.append(k * H)
        y += [np.zeros(ns), np.full(ng, SLIP)]
        k += ns + ng
    y = np.concatenate(y)
    t = H * np.arange(y.size)
    P = float(np.mean(np.add(stuck, slipping)))
    return t, 10.0 + 2.0 * np.sin(2 * np.pi * t / P), y, np.array(starts)


def test_square_wave_of_known_duty_cycle_and_period():
    """Stuck 2.0 s of every 5.8 s: each whole cycle's stuck time is 2.0 s, the fraction over whole
    cycles 2/5.8, the period 5.8 s, both standard errors 0 (no cycle-to-cycle variation); the window's
    stuck fraction (unchanged definition) is the duty cycle on a window of whole cycles."""
    n = 12
    t, M, y, starts = _record([2.0] * n, [3.8] * n)
    T_end = starts[-1] + 5.8
    m = measure_stick_slip(t, M, y, (0.0, T_end), stick_speed=0.5)
    assert m.n_cycles == n - 1 and m.onsets.size == n
    np.testing.assert_allclose(m.onsets, starts + 2.0 - H, atol=1e-9)      # the last stuck sample
    np.testing.assert_allclose(m.stuck_durations, 2.0, rtol=1e-9)
    assert m.cycle_stuck_fraction == pytest.approx(2.0 / 5.8, rel=1e-9)
    assert m.onset_period == pytest.approx(5.8, rel=1e-9)
    assert m.stuck_fraction_se == pytest.approx(0.0, abs=1e-12)
    assert m.onset_period_std == pytest.approx(0.0, abs=1e-9) and m.onset_period_se == pytest.approx(0.0, abs=1e-9)
    assert m.stuck_lag1_correlation is None          # no variation: no correlation to report
    w = measure_stick_slip(t, M, y, (starts[0], starts[0] + 6 * 5.8), stick_speed=0.5)
    assert w.stuck_fraction == pytest.approx(2.0 / 5.8, abs=H / 5.8)


def test_irregular_stuck_durations_equal_cycles_textbook_se():
    """Known stuck durations, cycles of one length P: the per-cycle stuck times are the durations and
    the standard error of the fraction is the textbook one of a mean, std(sᵢ/P)/√n (ddof 1)."""
    s = np.array([0.6, 2.8, 1.4, 2.2, 0.9, 1.7, 2.5, 1.1, 2.0, 0.7])
    P = 5.8
    t, M, y, starts = _record(s, P - s)
    m = measure_stick_slip(t, M, y, (0.0, t[-1]), stick_speed=0.5)
    # cycle i runs from the onset ending stuck phase i to the one ending stuck phase i + 1
    np.testing.assert_allclose(m.stuck_durations, s[1:], rtol=1e-9)
    np.testing.assert_allclose(np.diff(m.onsets), P + np.diff(s), rtol=1e-9)   # onset spacing shifts with the stick
    n = s.size - 1
    assert m.n_cycles == n
    cyc = cycle_statistics(s[1:], np.full(n, P))        # the cycles of one length, stuck times s
    assert cyc.stuck_fraction_se == pytest.approx(np.std(s[1:] / P, ddof=1) / math.sqrt(n), rel=1e-12)
    assert cyc.cycle_stuck_fraction == pytest.approx(np.mean(s[1:]) / P, rel=1e-12)


def test_irregular_cycles_ratio_estimator_se():
    """Stuck and slipping durations both irregular: the standard error equals the ratio estimator's
    in its covariance form √((S_ss − 2f S_sT + f² S_TT)/n)/T̄ (Cochran 1977, eq. 6.9), the period's
    error S_T/√n, both with the sample (co)variances of ``np.cov``."""
    rng = np.random.default_rng(7)
    k = 16
    stuck = np.round(rng.uniform(0.6, 2.8, k), 3)
    slipping = np.round(rng.uniform(3.0, 4.5, k), 3)
    t, M, y, starts = _record(stuck, slipping)
    m = measure_stick_slip(t, M, y, (0.0, t[-1]), stick_speed=0.5)
    s, T = stuck[1:], np.diff(starts + stuck)           # cycle i: slip i then stick i + 1
    np.testing.assert_allclose(m.stuck_durations, s, rtol=1e-9)
    n = k - 1
    C = np.cov(np.vstack([s, T]))                       # ddof 1
    f = s.sum() / T.sum()
    se = math.sqrt((C[0, 0] - 2 * f * C[0, 1] + f * f * C[1, 1]) / n) / T.mean()
    assert m.cycle_stuck_fraction == pytest.approx(f, rel=1e-9)
    assert m.stuck_fraction_se == pytest.approx(se, rel=1e-6)
    assert m.onset_period_std == pytest.approx(math.sqrt(C[1, 1]), rel=1e-6)
    assert m.onset_period_se == pytest.approx(math.sqrt(C[1, 1] / n), rel=1e-6)
    d = s - f * T
    assert m.stuck_lag1_correlation == pytest.approx(np.sum(d[:-1] * d[1:]) / np.sum(d * d), rel=1e-6)
    # batch means: 15 cycles -> 5 batches of 3, the same covariance form on the batch sums
    sb, Tb = s.reshape(5, 3).sum(axis=1), T.reshape(5, 3).sum(axis=1)
    Cb, fb = np.cov(np.vstack([sb, Tb])), sb.sum() / Tb.sum()
    assert m.stuck_fraction_se_batch == pytest.approx(
        math.sqrt((Cb[0, 0] - 2 * fb * Cb[0, 1] + fb * fb * Cb[1, 1]) / 5) / Tb.mean(), rel=1e-6)
    assert m.onset_period_se_batch == pytest.approx(math.sqrt(Cb[1, 1] / 5) / 3, rel=1e-6)
    # 11 cycles: 3 batches of 3, the trailing 2 left out and the error scaled by √(9/11)
    c11 = cycle_statistics(s[:11], T[:11])
    sb, Tb = s[:9].reshape(3, 3).sum(axis=1), T[:9].reshape(3, 3).sum(axis=1)
    fb = sb.sum() / Tb.sum()
    assert c11.stuck_fraction_se_batch == pytest.approx(
        math.sqrt(np.sum((sb - fb * Tb) ** 2) / 6) / Tb.mean() * math.sqrt(9 / 11), rel=1e-12)


def test_standard_error_is_the_estimators_spread_over_independent_records():
    """4000 independent records of 40 i.i.d. cycles (stuck U(0.6, 2.8) s, slipping 3.5 s + 0.3 × stuck
    + U(−0.5, 0.5) s, so stuck time and length are correlated): the RMS of the reported standard
    errors equals the standard deviation of the estimates over the records to within 5 % (the
    Monte Carlo spread is 1.1 %, the ratio estimator's O(1/n) bias 2.5 %), for the fraction and the
    period; and the estimates centre on the true ratio E[s]/E[T]."""
    rng = np.random.default_rng(2026)
    R, n = 4000, 40
    s = rng.uniform(0.6, 2.8, (R, n))
    T = s + 3.5 + 0.3 * s + rng.uniform(-0.5, 0.5, (R, n))
    stats = [cycle_statistics(s[r], T[r]) for r in range(R)]
    f = np.array([c.cycle_stuck_fraction for c in stats])
    se = np.array([c.stuck_fraction_se for c in stats])
    per = np.array([c.onset_period for c in stats])
    se_p = np.array([c.onset_period_se for c in stats])
    assert math.sqrt(np.mean(se ** 2)) == pytest.approx(np.std(f, ddof=1), rel=0.05)
    assert math.sqrt(np.mean(se_p ** 2)) == pytest.approx(np.std(per, ddof=1), rel=0.05)
    assert np.mean(f) == pytest.approx(1.7 / (3.5 + 1.3 * 1.7), abs=3 * np.std(f) / math.sqrt(R) + 1e-3)
    se_b = np.array([c.stuck_fraction_se_batch for c in stats])       # independent cycles: batches agree
    assert math.sqrt(np.mean(se_b ** 2)) == pytest.approx(np.std(f, ddof=1), rel=0.05)


def test_batch_means_error_allows_for_correlated_cycles():
    """3000 records of 40 cycles whose stuck times follow an AR(1) sequence with correlation 0.4 (after
    a 200-cycle burn-in; lengths 5.8 + 0.3 x + independent noise): the plain standard error understates
    the estimator's spread (measured 0.68 of it; √((1 − ρ)/(1 + ρ)) = 0.65 for a pure AR(1)); the
    batch-means one (6 batches of 6) recovers it up to the known bias of short batches (for an AR(1)
    of a mean over b: variance factor 1 − 2ρ(1 − ρᵇ)/(b(1 − ρ)(1 + ρ)) = 0.84 at b = 6 against 0.98 at
    n = 40, so an error about 0.93 of the true one; measured 0.92 for the fraction, 0.95 for the period)."""
    rng = np.random.default_rng(11)
    R, n, rho = 3000, 40, 0.4
    e = rng.standard_normal((R, n + 200))
    x = np.zeros_like(e)
    for k in range(1, n + 200):
        x[:, k] = rho * x[:, k - 1] + math.sqrt(1 - rho ** 2) * e[:, k]
    x = x[:, 200:]
    s, T = 1.7 + 0.3 * x, 5.8 + 0.3 * x + 0.3 * rng.standard_normal((R, n))
    stats = [cycle_statistics(s[r], T[r]) for r in range(R)]
    true = np.std([c.cycle_stuck_fraction for c in stats], ddof=1)
    plain = math.sqrt(np.mean([c.stuck_fraction_se ** 2 for c in stats]))
    batch = math.sqrt(np.mean([c.stuck_fraction_se_batch ** 2 for c in stats]))
    assert plain < 0.75 * true
    assert 0.88 * true < batch < 1.02 * true
    true_p = np.std([c.onset_period for c in stats], ddof=1)
    batch_p = math.sqrt(np.mean([c.onset_period_se_batch ** 2 for c in stats]))
    assert 0.88 * true_p < batch_p < 1.02 * true_p


def test_fewer_than_two_onsets_give_none_and_json_safe():
    """No onset (slipping throughout) and one onset: no cycle, every per-cycle figure None (never NaN),
    and to_dict() passes a strict JSON encoder; two onsets: one cycle, its fraction and period, no
    errors (they need two cycles)."""
    t = H * np.arange(20001)
    steady = measure_stick_slip(t, np.full_like(t, 3.0), np.full_like(t, 4.0), (0.0, 20.0), 0.5)
    t1, M1, y1, _ = _record([2.0], [5.0])
    one = measure_stick_slip(t1, M1, y1, (0.0, t1[-1]), 0.5)
    assert one.onsets.size == 1
    for m in (steady, one):
        assert m.n_cycles == 0 and m.stuck_durations.size == 0
        for key in ("cycle_stuck_fraction", "stuck_fraction_se", "onset_period", "onset_period_std", "onset_period_se",
                    "stuck_lag1_correlation", "stuck_fraction_se_batch", "onset_period_se_batch"):
            assert getattr(m, key) is None, key
        d = m.to_dict()
        json.dumps(d, allow_nan=False)
        assert d["stuck_durations"] == [] and d["n_cycles"] == 0
    t2, M2, y2, _ = _record([2.0, 1.5], [3.8, 4.0])
    two = measure_stick_slip(t2, M2, y2, (0.0, t2[-1]), 0.5)
    assert two.n_cycles == 1 and two.stuck_durations == pytest.approx([1.5])
    assert two.cycle_stuck_fraction == pytest.approx(1.5 / 5.3) and two.onset_period == pytest.approx(5.3)
    assert two.stuck_fraction_se is None and two.onset_period_se is None and two.onset_period_std is None
    assert two.stuck_fraction_se_batch is None                  # batch means need 9 cycles
    json.dumps(two.to_dict(), allow_nan=False)


def test_chattering_counts_one_cycle_and_bad_input():
    """Chatter about the sticking threshold inside a stick: one onset per cycle, so each cycle's stuck
    time is its stick less the chattering samples above the threshold; bad per-cycle input is a
    ValueError naming the parameter."""
    t = np.linspace(0.0, 50.0, 50001)
    ph = np.mod(t, 5.0)
    y = np.where(ph < 3.0, 0.0, 8.0 * np.sin(math.pi * (ph - 3.0) / 2.0) + 1.0)
    chat = (ph > 1.0) & (ph < 1.2) & (np.sin(200 * t) > 0)
    yc = y + np.where(chat, 0.6, 0.0)
    m = measure_stick_slip(t, np.where(ph < 3.0, 10.0 + 2.0 * ph, 12.0), yc, (10.0, 50.0), 0.5, slip_speed=4.0)
    assert m.n_cycles == 7
    # cycle i ends with the stick of the period [5j, 5j + 3), j = 3 + i: its samples less the chatter's
    chatter = np.array([np.count_nonzero(chat & (t >= 5.0 * j) & (t < 5.0 * j + 3.0)) for j in range(3, 10)])
    np.testing.assert_allclose(m.stuck_durations, 1e-3 * (3000 - chatter), atol=1e-12)
    with pytest.raises(ValueError, match="cycle_lengths"):
        cycle_statistics([1.0, 2.0], [5.0, 0.0])
    with pytest.raises(ValueError, match="stuck_durations"):
        cycle_statistics([6.0], [5.0])
    with pytest.raises(ValueError, match="1-D of one length"):
        cycle_statistics([1.0, 2.0], [5.0])
