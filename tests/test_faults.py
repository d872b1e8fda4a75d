"""Injected faults (issue 8, "Faults"): every failure is raised, never returned as a number.

monotone layer
    clarabel statuses other than Solved (injected by replacing ``clarabel.DefaultSolver`` with a
    wrapper that reports MaxIterations / NumericalError / a NaN solution), the Douglas--Rachford
    iteration cap and a NaN from B's resolvent inside the splitting, and in ``implicit_euler``
    the step k and time t_k of a solver failure and of the first non-finite value (resolvent
    value, f, resolvent argument), with the component index.

sweeps (``drill/sweep.py``)
    a worker process that really dies (SIGKILL from inside the case, SIGKILL from outside while
    it sleeps, ``os._exit``) loses only its running case; ``resume=True`` completes it.

``FAULTS`` below lists the distinct injected faults; the note of issue 8 quotes its length.
"""
from __future__ import annotations

import os
import signal
import time
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp

import monotone as mt
from monotone.errors import NonFiniteError
from monotone.evolution import implicit_euler
from monotone.operators import MaximalMonotone, ResolventResult
from monotone.solvers import ConicResolvent, SplittingResolvent, prox_clarabel, resolve_sum
from monotone.operators import Point

clarabel = pytest.importorskip("clarabel")

RNG = np.random.default_rng(88)

# the distinct faults injected by the tests of this file (one entry per fault, see the tests)
FAULTS = [
    "clarabel MaxIterations in prox_clarabel",
    "clarabel NumericalError in prox_clarabel",
    "clarabel NumericalError in the two-block ConicResolvent (resolve_sum)",
    "clarabel MaxIterations in the gap-form ConicResolvent",
    "clarabel 'Solved' with a NaN solution vector",
    "clarabel AlmostSolved without polish",
    "Douglas-Rachford iteration cap",
    "NaN from B's resolvent inside Douglas-Rachford",
    "clarabel failure at step k of implicit_euler (status, t_k)",
    "clarabel's own iteration cap (max_iter=1) inside implicit_euler",
    "resolvent returns NaN after t* in implicit_euler",
    "f returns NaN after t* in implicit_euler",
    "overflow of the resolvent argument x + h f in implicit_euler",
    "sweep worker SIGKILLs itself (pool backend)",
    "sweep worker SIGKILLed from outside while running",
    "sweep worker exits with os._exit(3)",
]


# ------------------------------------------------------------------------------------------------
# clarabel injection
# ------------------------------------------------------------------------------------------------
class _Injected:
    """Wraps a real clarabel solver; from solve number ``after`` on, reports ``status``."""

    def __init__(self, real, status: str, after: int, nan: bool):
        self._real, self._status, self._after, self._nan, self.calls = real, status, after, nan, 0

    def __getattr__(self, name):
        return getattr(self._real, name)

    def solve(self):
        sol = self._real.solve()
        self.calls += 1
        if self.calls <= self._after:
            return sol
        x = np.asarray(sol.x, float).copy()
        if self._nan:
            x[len(x) // 2] = np.nan
        return SimpleNamespace(status=getattr(clarabel.SolverStatus, self._status), x=x, z=sol.z, s=sol.s,
                               iterations=sol.iterations, r_prim=sol.r_prim, r_dual=sol.r_dual,
                               obj_val=sol.obj_val, obj_val_dual=sol.obj_val_dual, solve_time=sol.solve_time)


def inject(monkeypatch, status: str, *, after: int = 0, nan: bool = False) -> None:
    """Every clarabel solver built from now on reports ``status`` from solve ``after + 1`` on."""
    real = clarabel.DefaultSolver
    monkeypatch.setattr(clarabel, "DefaultSolver",
                        lambda *a, **k: _Injected(real(*a, **k), status, after, nan))


def _nemytskii(n=12):
    # a fresh operator per test: the solver cache is keyed by the operator
    return mt.Nemytskii(mt.Space(RNG.uniform(0.5, 2.0, n)), mt.Coulomb(0.5, 0.1))


def _skew_sum(m=6, n=8):
    w1, w2 = RNG.uniform(0.5, 2.0, m), RNG.uniform(0.5, 2.0, n)
    X1, X2 = mt.Space(w1), mt.Space(w2)
    X = mt.ProductSpace(X1, X2)
    C = RNG.standard_normal((m, n))
    M = np.block([[np.zeros((m, m)), -C / w1[:, None]], [C.T / w2[:, None], np.zeros((n, n))]])
    D = mt.Linear(X, M)
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, [mt.Coulomb(0.4, 0.2)] * n))
    return X, D, B


@pytest.mark.parametrize("status", ["MaxIterations", "NumericalError"])
def test_prox_clarabel_failure_raises_with_status(monkeypatch, status):
    B = _nemytskii()
    x = RNG.standard_normal(12)
    ok = prox_clarabel(B, x, 0.7)  # the unpatched solve works (and is cached for B)
    assert ok.info["status"] == "Solved"
    inject(monkeypatch, status)
    B2 = _nemytskii()
    with pytest.raises(mt.ConvergenceError, match=f"status {status}") as ei:
        prox_clarabel(B2, x, 0.7)
    assert ei.value.status == status and ei.value.method == "clarabel prox"


def test_two_block_failure_raises_with_status(monkeypatch):
    X, D, B = _skew_sum()
    inject(monkeypatch, "NumericalError")
    with pytest.raises(mt.ConvergenceError, match="clarabel two-block.*status NumericalError") as ei:
        resolve_sum(D + B, RNG.standard_normal(X.dim), 0.5, method="clarabel", polish=False)
    assert ei.value.status == "NumericalError"


def test_gap_form_failure_raises_with_status(monkeypatch):
    X, D, B = _skew_sum()
    inject(monkeypatch, "MaxIterations")
    solver = ConicResolvent(B, 0.5, D, form="gap")
    assert solver.method.startswith("clarabel gap")
    with pytest.raises(mt.ConvergenceError, match="status MaxIterations") as ei:
        solver.solve(RNG.standard_normal(X.dim), polish=True)
    assert ei.value.status == "MaxIterations"


def test_solved_status_with_nan_solution_is_a_failure(monkeypatch):
    inject(monkeypatch, "Solved", nan=True)
    with pytest.raises(mt.ConvergenceError, match="NonFiniteSolution") as ei:
        prox_clarabel(_nemytskii(), RNG.standard_normal(12), 1.0)
    assert ei.value.status == "NonFiniteSolution"


def test_almost_solved_needs_a_verified_polish(monkeypatch):
    inject(monkeypatch, "AlmostSolved")
    B = _nemytskii()
    x = RNG.standard_normal(12)
    with pytest.raises(mt.ConvergenceError, match="AlmostSolved"):
        prox_clarabel(B, x, 1.0)
    # with polish the active-set step verifies the inclusion independently of clarabel: exact
    res = prox_clarabel(B, x, 1.0, polish=True)
    assert res.exact
    np.testing.assert_allclose(res.value, B.resolve(x, 1.0).value, rtol=0, atol=1e-12)


def test_douglas_rachford_cap_raises_with_status():
    X, D, B = _skew_sum()
    with pytest.raises(mt.ConvergenceError, match=r"max_iter=3 .*status MaxIterations") as ei:
        SplittingResolvent(D, B, 5.0, max_iter=3, polish=False).solve(RNG.standard_normal(X.dim))
    assert ei.value.status == "MaxIterations" and ei.value.iterations == 3


class _NaNAfter(MaximalMonotone):
    """A Nemytskii Coulomb law whose resolvent returns NaN in component ``comp`` once the step time
    passed t* (the time is set by the time-dependent family ``A(t)`` below)."""

    def __init__(self, n: int, t_star: float, comp: int):
        self.space = mt.Space(n)
        self.inner = mt.Nemytskii(self.space, mt.Coulomb(0.3))
        self.t_star, self.comp, self.t = t_star, comp, 0.0

    def resolve(self, x, lam):
        r = self.inner.resolve(x, lam)
        v = np.array(r.value, float)
        if self.t > self.t_star:
            v[self.comp] = np.nan
        return ResolventResult(v, r.exact, r.tol, "nan-after-t*")

    def image(self, x):
        return self.inner.image(x)


def test_nan_inside_douglas_rachford_is_reported_at_once():
    X, D, _ = _skew_sum()
    bad = _NaNAfter(X.dim, -1.0, 9)
    bad.space = X
    with pytest.raises(mt.ConvergenceError, match="iteration 1: .*non-finite value in component 9") as ei:
        SplittingResolvent(D, bad, 1.0, polish=False).solve(RNG.standard_normal(X.dim))
    assert ei.value.status == "NonFinite"


class _ClarabelOp(MaximalMonotone):
    """B, but its resolvent taken through clarabel (the solver-based path of implicit_euler)."""

    def __init__(self, B, max_iter: int = 200):
        self.B, self.space, self.max_iter = B, B.space, max_iter

    def resolve(self, x, lam):
        return prox_clarabel(self.B, x, lam, max_iter=self.max_iter)

    def image(self, x):
        return self.B.image(x)


def test_implicit_euler_reports_solver_status_and_step_time(monkeypatch):
    t = np.linspace(0.0, 1.0, 9)
    A = _ClarabelOp(_nemytskii(5))
    x0 = RNG.standard_normal(5)
    ref = implicit_euler(A, x0, t)  # uniform steps: one cached clarabel solver, re-solved
    A2 = _ClarabelOp(_nemytskii(5))
    inject(monkeypatch, "NumericalError", after=3)  # the 4th solve (step k=4) fails
    with pytest.raises(mt.ConvergenceError, match=r"step k=4 \(t=0.5, .*solver status NumericalError") as ei:
        implicit_euler(A2, x0, t)
    assert (ei.value.step, ei.value.t, ei.value.status) == (4, 0.5, "NumericalError")
    assert ref.shape == (9, 5) and np.all(np.isfinite(ref))


def test_implicit_euler_real_clarabel_iteration_cap():
    # not injected: clarabel itself stops after max_iter=1 interior-point iterations
    with pytest.raises(mt.ConvergenceError, match=r"step k=1 \(t=0.25, .*status MaxIterations") as ei:
        implicit_euler(_ClarabelOp(_nemytskii(6), max_iter=1), 3 * np.ones(6), np.linspace(0.0, 1.0, 5))
    assert (ei.value.step, ei.value.t, ei.value.status, ei.value.iterations) == (1, 0.25, "MaxIterations", 1)


def test_implicit_euler_nan_from_resolvent_reported_at_first_step_after_t_star():
    t = np.linspace(0.0, 1.0, 11)
    op = _NaNAfter(4, 0.62, 2)

    def A(s):
        op.t = s
        return op

    with pytest.raises(NonFiniteError, match=r"step k=7 \(t=0.7000000000000001\).*x_k\[2\] = nan") as ei:
        implicit_euler(A, np.ones(4), t)
    e = ei.value
    assert (e.step, e.component, e.source) == (7, 2, "resolvent") and e.t == t[7] and t[6] <= 0.62 < e.t


def test_implicit_euler_nan_in_f_reported_with_time_and_component():
    t = np.linspace(0.0, 1.0, 5)

    def f(s):
        return np.array([1.0, np.nan if s >= 0.5 else 0.0, 2.0])

    with pytest.raises(NonFiniteError, match=r"f_k\[1\] = nan at step k=2 \(t=0.5\)") as ei:
        implicit_euler(mt.Zero(mt.Space(3)), np.zeros(3), t, f)
    assert (ei.value.step, ei.value.t, ei.value.component, ei.value.source) == (2, 0.5, 1, "f")


def test_implicit_euler_overflow_of_the_argument_is_reported():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    f = np.array([[0.0, 1e308], [0.0, 1e308], [0.0, 1e308]])  # finite, but x + h f overflows at k=2
    with pytest.raises(NonFiniteError, match=r"component 1 .*step k=2 \(t=2.0\)") as ei:
        implicit_euler(mt.Zero(mt.Space(2)), np.zeros(2), t, f)
    assert ei.value.source == "argument"


# ------------------------------------------------------------------------------------------------
# sweeps: a worker process that really dies
# ------------------------------------------------------------------------------------------------
from drill.studies.sweep import SweepError, case_id, read_rows, run_sweep  # noqa: E402


def _first_time(p) -> bool:
    """True the first time case ``p`` runs (a marker file records that it started)."""
    mark = os.path.join(p["mark"], f"started-{p['x']}")
    first = not os.path.exists(mark)
    with open(mark, "w") as fh:
        fh.write(str(os.getpid()))
    return first


def die_on_three(p):
    if p["x"] == 3 and _first_time(p):
        os.kill(os.getpid(), signal.SIGKILL)  # a real death, as the OOM killer would do it
    time.sleep(0.02)
    return {"y": p["x"] * 0.1}


def exit_on_five(p):
    if p["x"] == 5 and _first_time(p):
        os._exit(3)
    return {"y": p["x"] * 0.1}


def sleep_on_two(p):
    if p["x"] == 2 and _first_time(p):
        time.sleep(60)  # killed from outside long before this ends
    return {"y": p["x"] * 0.1}


def _sweep_cases(mark, n=8):
    return [{"x": i, "mark": str(mark)} for i in range(n)]


def _check_complete(path, cases):
    header, rows = read_rows(path)  # raises on a duplicated case id
    assert [r["case_id"] for r in rows] == [case_id(c) for c in cases]  # all, once, in case order
    assert [r["y"] for r in rows] == [c["x"] * 0.1 for c in cases]  # bit for bit (repr floats)


def _assert_lost_only(ei, cases, x, reason):
    cid = case_id(cases[x])
    assert set(ei.value.failures) == {cid} and set(ei.value.lost) == {cid}
    assert ei.value.lost[cid]["params"] == cases[x]
    assert reason in ei.value.lost[cid]["reason"] and reason in str(ei.value)


def test_worker_killed_by_sigkill_loses_only_its_case_and_resume_completes(tmp_path):
    cases = _sweep_cases(tmp_path)
    path = str(tmp_path / "s.csv")
    with pytest.raises(SweepError) as ei:
        run_sweep(die_on_three, cases, path, workers=2, progress=False)
    _assert_lost_only(ei, cases, 3, "worker died with signal 9 (SIGKILL)")
    _, rows = read_rows(path)
    assert sorted(r["x"] for r in rows) == [0, 1, 2, 4, 5, 6, 7]  # every other case is on disk
    res = run_sweep(die_on_three, cases, path, workers=2, progress=False, resume=True)
    assert res.computed == [case_id(cases[3])] and len(res.reused) == 7
    _check_complete(path, cases)  # cases lost after resume: 0


def test_worker_exit_code_is_reported(tmp_path):
    cases = _sweep_cases(tmp_path)
    path = str(tmp_path / "e.csv")
    with pytest.raises(SweepError) as ei:
        run_sweep(exit_on_five, cases, path, workers=2, progress=False)
    _assert_lost_only(ei, cases, 5, "worker died with exit code 3")
    run_sweep(exit_on_five, cases, path, workers=2, progress=False, resume=True)
    _check_complete(path, cases)


def test_worker_killed_from_outside_while_running(tmp_path):
    import threading

    cases = _sweep_cases(tmp_path)
    path = str(tmp_path / "k.csv")
    killed = []

    def killer():
        mark = tmp_path / "started-2"
        deadline = time.time() + 30
        while time.time() < deadline:
            if mark.exists() and mark.read_text():
                pid = int(mark.read_text())
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                return
            time.sleep(0.01)

    th = threading.Thread(target=killer)
    th.start()
    t0 = time.perf_counter()
    with pytest.raises(SweepError) as ei:
        run_sweep(sleep_on_two, cases, path, workers=2, progress=False)
    th.join()
    assert killed and killed[0] != os.getpid()
    assert time.perf_counter() - t0 < 30  # noticed at once, not after the case's 60 s
    _assert_lost_only(ei, cases, 2, "worker died with signal 9 (SIGKILL)")
    run_sweep(sleep_on_two, cases, path, workers=2, progress=False, resume=True)
    _check_complete(path, cases)


def _cfg_case_dying_once(p):
    """drill.studies.config_runs.config_case, but the worker running (level 0.6, torque -2) is SIGKILLed the
    first time (as by the OOM killer)."""
    from drill.studies import config_runs

    if p["model.bit_friction.level"] == 0.6 and p["torque.value"] == -2:
        mark = os.path.join(os.environ["DRILL_FAULT_MARK"], "killed")
        if not os.path.exists(mark):
            open(mark, "w").close()
            os.kill(os.getpid(), signal.SIGKILL)
    return config_runs._ORIG_CFG_CASE(p)


def test_cli_sweep_reports_the_lost_case_exit_1_and_resume_completes(tmp_path, monkeypatch, capsys):
    import csv

    from drill.studies import config_runs
    from drill.cli import main

    monkeypatch.setenv("DRILL_FAULT_MARK", str(tmp_path))
    monkeypatch.setattr(config_runs, "_ORIG_CFG_CASE", config_runs.config_case, raising=False)
    monkeypatch.setattr(config_runs, "config_case", _cfg_case_dying_once)
    cfg = tmp_path / "tiny.toml"
    cfg.write_text("\n".join([
        "[model]", "length = 1.0", "density = 1.0", "shear_modulus = 1.0", "bit_inertia = 1.0", "Gamma = 1.0",
        "[model.bit_friction]", 'law = "coulomb"', "level = 0.5", "viscous = 0.1",
        "[torque]", 'form = "ramp"', "value = -1.0", "ramp_time = 1.0",
        "[numerics]", "T = 0.5", "dt = 0.01", "cells = 16", ""]))
    out = tmp_path / "sw"
    argv = ["sweep", str(cfg), "--set", "model.bit_friction.level=0.3,0.6", "--set", "torque.value=-1,-2",
            "--out", str(out), "--workers", "2", "--no-progress"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "1 lost with their worker process" in err and "worker died with signal 9 (SIGKILL)" in err
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 and (0.6, -2.0) not in {(float(r["model.bit_friction.level"]),
                                                   float(r["torque.value"])) for r in rows}
    assert main(argv + ["--resume"]) == 0
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 == len({r["case_id"] for r in rows})  # cases lost after resume: 0
