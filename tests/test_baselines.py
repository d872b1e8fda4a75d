"""drill.bench.baselines.method_of_lines: the paper's §5 method as a peer.

It must reproduce DESIGN.md's measured open-loop errors, converge at first order in N (the
ghost point), run the paper's funnel case, and reject bad input with clear messages."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import drill
from drill import presets
from drill.numerics import characteristics
from drill.bench.baselines import MOLResult, method_of_lines, regularise
from drill.model.friction import ArctanFriction, Coulomb, PaperBitFriction, Stribeck
from monotone import NormalCone, Relay, Saturation


def torque(t):
    return -min(t, 1.0)


@pytest.fixture(scope="module")
def model():
    return drill.DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1))


@pytest.fixture(scope="module")
def reference(model):
    r = characteristics.simulate(model, torque=torque, T=10.0, dt=1e-3)  # accurate to ~3e-7
    return np.asarray(r.t), np.asarray(r.y)


@pytest.fixture(scope="module")
def open_loop_runs(model):
    return {N: method_of_lines(model, torque=torque, T=10.0, N=N) for N in (51, 101, 201)}


def _sig2(x):
    return float(f"{x:.1e}")


def test_reproduces_design_open_loop_errors_at_t10(open_loop_runs, reference):
    """DESIGN.md, "Measured peers": bit-velocity error at t = 10 of 4.5e-2 / 2.3e-2 / 1.3e-2 for
    N = 51 / 101 / 201 with solve_ivp's default tolerances and ε = 1e-3."""
    tr, yr = reference
    got = {N: abs(r.y[-1] - yr[-1]) for N, r in open_loop_runs.items()}
    assert all(r.completed and r.t[-1] == 10.0 for r in open_loop_runs.values())
    assert {N: _sig2(e) for N, e in got.items()} == {51: 4.5e-2, 101: 2.3e-2, 201: 1.3e-2}, got


def test_first_order_in_N(open_loop_runs, reference):
    """The ghost point φ_{−1} = φ_0 − (dx/G)u is a one-sided difference: the sup error over
    [0, 10] halves when N − 1 doubles."""
    tr, yr = reference
    errs = [float(np.max(np.abs(r.y - np.interp(r.t, tr, yr)))) for r in open_loop_runs.values()]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 0.8) & (orders < 1.2)), (errs, orders)


def test_output_at_accepted_steps_and_t_eval_agree(model, open_loop_runs):
    """t_eval samples the same integration (dense output) as the accepted-step output."""
    r = open_loop_runs[51]
    te = np.linspace(0.0, 10.0, 101)
    s = method_of_lines(model, torque=torque, T=10.0, N=51, t_eval=te)
    np.testing.assert_array_equal(s.t, te)
    assert s.steps == r.steps and s.nfev == r.nfev
    # accepted steps are ~1e-2 apart: linear interpolation of them is accurate to ~1e-4 here
    assert np.max(np.abs(s.y - np.interp(te, r.t, r.y))) < 1e-3
    assert np.all(np.diff(r.t) > 0) and r.t[0] == 0.0 and r.t[-1] == 10.0


def test_open_loop_result_is_plain(open_loop_runs):
    r = open_loop_runs[51]
    assert isinstance(r, MOLResult) and not r.closed_loop
    df = r.to_pandas()
    assert list(df.columns) == ["y", "z", "u"] and df.index.name == "t" and len(df) == r.t.size
    np.testing.assert_allclose(r.u, -np.minimum(r.t, 1.0))
    assert r.cpu_s > 0 and r.wall_s > 0 and r.nfev >= 3 * r.steps
    assert r.summary()["completed"] is True


def test_paper_funnel_case_at_the_papers_settings():
    """§5, ℓ = 1, Table 1, N = 51 (dξ = 0.02), RK23 at default tolerances: reaches T = 10 with
    the error inside the funnel at every accepted step.

    How close y(10) comes to the toolkit's converged answer 4.8935 (benchmarks/README.md) at
    rtol 1e-3 is set by the adaptive step sequence, which the last bits of rounding decide:
    perturbing atol by 1e-12 (relative) moves y(10) between 4.828 and 4.842 on an AMD EPYC,
    and an Intel Xeon gave a value within 0.06 of 4.8935 where the EPYC gives 4.8326. So the
    closeness is asserted where it is a property of the method, not of the CPU: at rtol 1e-4
    y(10) = 4.8958-4.8961 under the same perturbations (2.5e-3 from the converged answer, the
    N = 51 space error)."""
    m, c, _ = presets.paper(1.0)
    r = method_of_lines(m, controller=c, T=10.0, N=51, max_cpu_s=60)
    assert r.completed, r.message
    assert r.closed_loop and not r.left_funnel and r.first_exit is None
    assert r.max_abs_e < 1.0 and np.all(np.abs(r.e) < 1.0)
    tight = method_of_lines(m, controller=c, T=10.0, N=51, rtol=1e-4, atol=1e-7, max_cpu_s=60)
    assert tight.completed and not tight.left_funnel, tight.message
    assert abs(tight.y[-1] - 4.8935) < 0.01
    # (FC): u = z/c + v (paper gains), v = k e/(1−e²) + p̂(t), and e uses ψ(t−ω)
    np.testing.assert_allclose(r.u, r.z + r.v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.psi, 8.0 * np.exp(-(r.t - 1.0)) + 0.1, rtol=1e-14)
    assert set(r.to_pandas().columns) == {"y", "z", "u", "e", "I", "v", "psi"}


def test_naive_rhs_call_history_leaves_the_funnel():
    """Filling the history buffer at every RHS call (stages of rejected steps included) corrupts
    the delayed y(t−ω); at the paper's settings the error then leaves the funnel late in the run."""
    m, c, _ = presets.paper(1.0)
    r = method_of_lines(m, controller=c, T=10.0, N=51, history="calls", max_cpu_s=60)
    assert not r.completed and r.left_funnel and 5.0 < r.first_exit < 10.0
    assert "left the funnel" in r.message and r.reached == pytest.approx(r.first_exit)


class _FakeClock:
    """A clock that advances ``tick`` seconds per reading: a budget then binds after a known
    number of accepted steps, whatever the machine's speed (issue 18)."""

    def __init__(self, tick):
        self.now, self.tick = 0.0, tick

    def __call__(self):
        self.now += self.tick
        return self.now


def test_budget_stops_and_reports_how_far(model, monkeypatch):
    import drill.bench.baselines as bl

    monkeypatch.setattr(bl, "_cpu_clock", _FakeClock(0.01))   # 0.01 "s" per accepted step
    r = method_of_lines(model, torque=torque, T=10.0, N=801, max_cpu_s=0.055)
    assert not r.completed and 0.0 < r.reached < 10.0
    assert "CPU budget" in r.message and r.t[-1] == pytest.approx(r.reached)
    assert r.steps == 6   # the reading after step 6 is 0.06 s past the start: deterministic


def test_wall_budget_stops_and_reports_how_far(model, monkeypatch):
    import drill.bench.baselines as bl

    monkeypatch.setattr(bl, "_wall_clock", _FakeClock(0.5))
    r = method_of_lines(model, torque=torque, T=10.0, N=51, max_wall_s=1.2)
    assert not r.completed and 0.0 < r.reached < 10.0 and r.steps == 3
    assert "wall-clock budget" in r.message


def test_regularise_laws():
    v = np.array([-1.0, -1e-5, 0.0, 1e-5, 1.0])
    eps = 1e-3
    f = regularise(Coulomb(0.5, 0.1), eps)
    np.testing.assert_allclose(f(v), 0.5 * v / np.sqrt(v * v + eps * eps) + 0.1 * v)
    assert f(0.0) == 0.0 and abs(f(1.0) - 0.6) < 1e-6
    g = regularise(Relay(-1.0, 3.0), eps)
    assert g(0.0) == 1.0 and abs(g(10.0) - 3.0) < 1e-6 and abs(g(-10.0) + 1.0) < 1e-6
    s = regularise(Stribeck(1.0, 0.5, 0.1, 0.2), eps)
    assert abs(s(5.0) - (0.5 + (1.0 - 0.5) * np.exp(-50.0) + 1.0)) < 1e-6
    p = PaperBitFriction()
    np.testing.assert_array_equal(regularise(p, eps)(v), p.value(v))   # smooth laws unchanged
    a = ArctanFriction(0.3)
    np.testing.assert_array_equal(regularise(a, eps)(v), a.value(v))
    sat = Saturation(2.0, 3.0)
    np.testing.assert_allclose(regularise(sat, eps)(v), np.clip(3.0 * v, -2.0, 2.0))


def test_input_validation(model):
    kw = dict(torque=torque, T=1.0)
    with pytest.raises(ValueError, match="N"):
        method_of_lines(model, N=2, **kw)
    with pytest.raises(ValueError, match="eps"):
        method_of_lines(model, N=11, eps=0.0, **kw)
    with pytest.raises(ValueError, match="method"):
        method_of_lines(model, N=11, method="Radau", **kw)
    with pytest.raises(ValueError, match="history"):
        method_of_lines(model, N=11, history="sometimes", **kw)
    with pytest.raises(ValueError, match="max_cpu_s"):
        method_of_lines(model, N=11, max_cpu_s=0.0, **kw)
    with pytest.raises(ValueError, match="rtol"):
        method_of_lines(model, N=11, rtol=-1.0, **kw)
    with pytest.raises(ValueError, match="T must"):
        method_of_lines(model, torque=torque, N=11, T=0.0)
    with pytest.raises(ValueError, match="t_eval"):
        method_of_lines(model, N=11, t_eval=[0.0, 2.0], **kw)
    with pytest.raises(ValueError, match="model"):
        method_of_lines("string", N=11, **kw)
    sections = drill.DrillString.from_sections([drill.Section(0.5, 1.0, 1.0), drill.Section(0.5, 2.0, 3.0)],
                                               bit_inertia=1.0, Gamma=1.0, bit_friction=Coulomb(0.5))
    with pytest.raises(ValueError, match="uniform"):
        method_of_lines(sections, N=11, **kw)
    cone = drill.DrillString(1.0, 1.0, 1.0, 1.0, 1.0, NormalCone(-1.0, 1.0))
    with pytest.raises(ValueError, match="bit_friction"):
        method_of_lines(cone, N=11, **kw)
    m, c, _ = presets.paper(1.0)
    with pytest.raises(ValueError, match="not both"):
        method_of_lines(m, torque=1.0, controller=c, T=1.0, N=11)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, cm, _ = presets.paper(1.0, mode="measured", k=50.0)
    with pytest.raises(ValueError, match="oracle"):
        method_of_lines(m, controller=cm, T=1.0, N=11)


def test_memory_does_not_grow_with_the_state_size(model):
    """Only the outputs are recorded per accepted step, not the 2N+1 state: with N = 801 over
    [0, 3] (~2800 steps, 12.8 kB of state each, 36 MB if kept) the peak stays a few MB."""
    import tracemalloc

    tracemalloc.start()
    try:
        r = method_of_lines(model, torque=torque, T=3.0, N=801)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert r.completed and r.steps > 2000
    assert peak < 10e6, peak
