"""A run that fails is never reported as a success (GUIDE; issue 24 item 6, issue 28): the verdict
of :func:`drill.studies.verdict.run_verdict`, the studies that count cases, the commands whose point
is the run, and the cause of the field-scale divergence (docs/numerical_notes.md §5)."""
from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from drill.cli import main
from drill.control.closed_loop import simulate_closed_loop
from drill.model.drill_string import DrillString, Section
from drill.result import SimulationResult
from drill.studies.fieldscale import SPEED_BOUND, sectioned_funnel_case
from drill.studies.verdict import RunVerdict, run_verdict


def _result(y, **kw):
    t = np.linspace(0.0, 1.0, len(y))
    return SimulationResult(t=t, y=np.asarray(y, float), z=np.zeros(len(y)), u=np.zeros(len(y)), **kw)


def test_verdict_names_the_first_failure():
    assert run_verdict(_result([0.0, 1.0, 2.0]), speed_bound=5.0) == RunVerdict(False, "")
    v = run_verdict(_result([0.0, np.nan, 2.0]))
    assert v.failed and v.reason == "non-finite y at t = 0.5"
    v = run_verdict(_result([0.0, 1.0, 7.0, 9.0]), speed_bound=5.0, speed_unit="rad/s")
    assert v.failed and "bit speed |y| = 7 rad/s exceeds the study's bound 5 rad/s at t = 0.666667" in v.reason
    assert "max |y| = 9 rad/s" in v.reason
    # a closed loop: w leaves ψ at t = 1/3, before |y| passes the bound at t = 2/3: the earlier one is named
    n = 4
    cl = dict(e=np.zeros(n), w=np.array([0.0, 0.3, 0.1, 0.1]), psi=np.full(n, 0.2), v=np.zeros(n), I=np.zeros(n))
    v = run_verdict(_result([0.0, 1.0, 7.0, 9.0], **cl), speed_bound=5.0)
    assert v.failed and v.reason.startswith("left the funnel at t = 0.333333: |w| = 0.3 >= ψ(t-ω) = 0.2")
    with pytest.raises(ValueError, match="speed_bound"):
        run_verdict(_result([0.0]), speed_bound=-1.0)
    with pytest.raises(ValueError, match="torque_bound"):
        run_verdict(_result([0.0]), torque_bound=True)


# -- the field-scale funnel loop on the sections: why it diverges (numerical_notes §5) --------------------
def _loop(model, solver="layered", q=100, cells=None, scheme="euler", T=30.0):
    _, ctrl = sectioned_funnel_case()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        om = ctrl.bind(model, T=T).omega
        kw = {} if solver == "layered" else dict(cells=cells, scheme=scheme)
        return simulate_closed_loop(model, ctrl, T=T, dt=om / q, solver=solver, warn=False, **kw)


def _variant(kind):
    m, _ = sectioned_funnel_case()
    p, c = m.sections
    if kind == "uniform":       # the joint removed: the pipe all the way (the same top impedance)
        secs = [Section(length=p.length + c.length, density=p.density, shear_modulus=p.shear_modulus)]
    else:                       # the joint impedance-matched: the collars' travel time, the pipe's impedance
        Zp, cc = math.sqrt(p.density * p.shear_modulus), math.sqrt(c.shear_modulus / c.density)
        secs = [p, Section(length=c.length, density=Zp / cc, shear_modulus=Zp * cc)]
    return DrillString.from_sections(secs, bit_inertia=m.bit_inertia, Gamma=m.Gamma, bit_friction=m.bit_friction)


def test_sectioned_funnel_loop_diverges_by_the_joint_not_by_a_plant_defect():
    """Exact transport diverges; with the joint's reflection removed (impedance-matched joint, the
    same travel times) the same plant holds and tracks, and equals the one-section string exactly
    (a matched joint transmits every packet unchanged)."""
    m, _ = sectioned_funnel_case()
    bad = _loop(m)
    v = run_verdict(bad, speed_bound=SPEED_BOUND)
    assert v.failed and "diverged: the bit speed" in v.reason
    assert np.max(np.abs(bad.y)) > 100 * SPEED_BOUND         # 2.8e4 rad/s at q = 100
    matched, uniform = _loop(_variant("matched")), _loop(_variant("uniform"))
    for r in (matched, uniform):
        assert run_verdict(r, speed_bound=SPEED_BOUND).ok
        late = r.t >= 15.0
        assert np.all(np.abs(r.y[late] - 4.88) < 0.05)       # tracks y_ref = 5 up to the funnel's width
    assert np.max(np.abs(matched.y - uniform.y)) < 1e-9 * np.max(np.abs(uniform.y))


def test_pde_plant_holds_by_its_numerical_dissipation():
    """The PDE plant on the same grid holds with implicit Euler (dissipative) and diverges with the
    θ = ½ scheme (energy-conserving on the wave part)."""
    m, _ = sectioned_funnel_case()
    euler = _loop(m, solver="pde", cells=100)
    assert run_verdict(euler, speed_bound=SPEED_BOUND).ok
    theta = _loop(m, solver="pde", cells=100, scheme="theta")
    v = run_verdict(theta, speed_bound=SPEED_BOUND)
    assert v.failed and "diverged" in v.reason


# -- studies and commands -------------------------------------------------------------------------------
def test_compare_controllers_counts_a_diverging_case_as_failed():
    from drill.studies.controllers import ControllerStudyResult, _case, speed_bound

    bad = _case({"string": "field", "controller": "FC", "target": 12.0, "mu_s": 4000.0, "T": 10.0})
    assert bad["regime"] == "failed" and bad["note"].startswith("diverged: the bit speed")
    assert f"{speed_bound('field', 12.0, 4000.0):g}" in bad["note"]
    good = _case({"string": "unit", "controller": "ZTorque", "target": 1.5, "mu_s": 0.3, "T": 20.0})
    assert good["regime"] != "failed" and good["note"] == ""
    rows = [dict(bad, string="field", controller="FC"), dict(good, string="unit", controller="ZTorque")]
    res = ControllerStudyResult(rows=rows, series={})
    assert res.failed() == [rows[0]]
    line = next(x for x in res.table().splitlines() if x.startswith("| field | FC |"))
    assert line.split("|")[7].strip() == "1"                    # the "failed" column


def test_fieldscale_command_exits_1_when_its_funnel_loop_diverges(tmp_path, capsys):
    """The full ``drill fieldscale``: the funnel loop on the sections diverges (|y| ~ 1e5 rad/s by T =
    30): the command names the run and exits 1; fieldscale.json says which run failed and why."""
    out = tmp_path / "fs"
    rc = main(["fieldscale", "--out", str(out), "--no-plots"])
    cap = capsys.readouterr()
    assert rc == 1
    assert "funnel_loop_sections: LayeredPlant, T = 30 s: FAILED: diverged" in cap.out
    assert "drill fieldscale: the run failed numerically: funnel_loop_sections: diverged" in cap.err
    s = json.loads((out / "fieldscale.json").read_text())
    assert set(s["failed_runs"]) == {"funnel_loop_sections"}
    assert s["funnel_loop_sections"]["failed"] is True and s["funnel_loop_sections"]["max_abs_y"] > 1e3
    assert s["open_loop"]["failed"] is False and s["funnel_loop"]["failed"] is False


def test_simulate_and_bench_exit_1_after_a_failed_run(tmp_path, capsys, monkeypatch):
    """The wiring of ``drill simulate``, ``drill sweep`` and ``drill bench``: a run whose verdict failed
    (here forced: a TOML config cannot express the sectioned funnel loop) or a bench section that
    failed exits 1, after writing its files."""
    import drill.bench.harness as harness
    import drill.studies.config_runs as config_runs
    from drill.bench.report import BenchReport

    cfg = tmp_path / "c.toml"
    cfg.write_text('[preset]\nname = "paper"\nlength = 1.0\n[numerics]\nT = 2.0\n')
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "ok"), "--no-plots"]) == 0
    s = json.loads((tmp_path / "ok" / "summary.json").read_text())
    assert s["failed"] is False and s["failure"] == "" and s["funnel_held"] is True
    monkeypatch.setattr(config_runs, "run_verdict", lambda r: RunVerdict(True, "left the funnel at t = 1"))
    capsys.readouterr()
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "bad"), "--no-plots"]) == 1
    assert "drill simulate: the run failed numerically: left the funnel at t = 1" in capsys.readouterr().err
    assert json.loads((tmp_path / "bad" / "summary.json").read_text())["failed"] is True

    # drill sweep: a case that ran but failed its verdict is a failed case (exit 1, its reason in the CSV)
    capsys.readouterr()
    rc = main(["sweep", str(cfg), "--set", "numerics.T=1.0,2.0", "--out", str(tmp_path / "sw"), "--workers", "1",
               "--no-progress"])
    assert rc == 1 and "2 sweep case(s) failed" in capsys.readouterr().err
    import csv

    with open(tmp_path / "sw" / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["failure"] for r in rows] == ["left the funnel at t = 1"] * 2

    def fake_bench(out, quick=False):
        return BenchReport(data={"errors": {"layered_funnel": "RunFailed: layered_funnel: pde, q = 4: diverged"}},
                           json_path=tmp_path / "bench.json", md_path=tmp_path / "bench.md", md_text="# bench")
    monkeypatch.setattr(harness, "run_bench", fake_bench)
    assert main(["bench", "--out", str(tmp_path / "b")]) == 1
    assert "1 section(s) failed: layered_funnel: RunFailed" in capsys.readouterr().err
