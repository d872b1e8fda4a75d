"""drill.bench.harness: the benchmark harness of issue 7 at a seconds-long "smoke" scale.

The numbers at this scale mean nothing; what is checked is the schema of bench.json, that the
recorded toolkit settings reproduce the recorded error through the public API exactly, that
the PASS/FALL SHORT verdicts follow the targets, and the CLI wiring."""
from __future__ import annotations

import json

import numpy as np
import pytest

import drill
from drill.bench import harness as bench
from drill.numerics import characteristics
from drill.bench.harness import run_bench
from drill.bench.cases import TARGETS, openloop_error, openloop_model, openloop_torque

KEYS = ("openloop_error", "openloop_cpu_s", "openloop_ratio_vs_mol", "openloop_settings", "funnel_l1_s",
        "funnel_l10_s", "funnel_l1_mol_s", "ns_per_cell_step_1e5", "scaling_slope",
        "ns_per_cell_step_distributed_coulomb_1e5", "clarabel_over_fast", "siconos_ratio")


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    rep = run_bench(out, scale="smoke", log=lambda m: None)
    return rep, json.loads((out / "bench.json").read_text())


def test_json_schema(smoke):
    rep, d = smoke
    assert rep.json_path.exists() and rep.md_path.exists()
    for k in KEYS:
        assert k in d, k
    assert d["errors"] == {}
    assert d["sections_done"] == ["openloop", "funnel", "per_step", "resolvent_paths", "siconos"]
    assert set(d["openloop_settings"]) >= {"dt", "cells", "scheme", "solver"}
    assert d["machine"]["nproc"] >= 1 and d["machine"]["cpu_model"]
    for name in ("mol_ladder", "toolkit_ladder", "characteristics", "reference"):
        assert d["openloop"][name]
    assert d["siconos_ratio"] is None and d["siconos"]["reason"]  # not run at smoke scale
    assert rep.markdown() == rep.md_path.read_text()
    assert "| # | figure | target | measured | status |" in rep.markdown()


def _reference(d):
    ref = d["openloop"]["reference"]
    r = characteristics.simulate(openloop_model(), torque=openloop_torque, T=10.0, dt=ref["dt"],
                                 scheme=ref["scheme"])
    return np.asarray(r.t), np.asarray(r.y)


def test_openloop_settings_reproduce_the_error_exactly(smoke):
    """The figure is reproducible through the public API: drill.simulate(model, torque=u,
    T=10.0, **openloop_settings) gives exactly the recorded error (same reference)."""
    _, d = smoke
    rt, ry = _reference(d)
    r = drill.simulate(openloop_model(), torque=openloop_torque, T=10.0, **d["openloop_settings"])
    assert openloop_error(r.t, r.y, rt, ry) == d["openloop_error"]
    tk = d["openloop"]["vs_mol"]["toolkit"]
    r = drill.simulate(openloop_model(), torque=openloop_torque, T=10.0, **tk["settings"])
    assert openloop_error(r.t, r.y, rt, ry) == tk["error"]
    # the ratio is toolkit CPU over the peer's CPU at the peer's smallest error
    mol = d["openloop"]["vs_mol"]["mol"]
    assert tk["error"] <= mol["error"]
    assert d["openloop_ratio_vs_mol"] == pytest.approx(tk["cpu_s"] / mol["cpu_s"], rel=1e-12)
    assert mol["error"] == min(r["error"] for r in d["openloop"]["mol_ladder"] if r["completed"])


def test_verdicts_follow_targets(smoke):
    _, d = smoke
    figs = {f["name"]: f for f in d["figures"]}
    f1 = next(f for f in d["figures"] if f["id"] == "1a")
    ok = d["openloop_error"] <= TARGETS["openloop_error"] and d["openloop_cpu_s"] <= TARGETS["openloop_cpu_s"]
    assert f1["status"] == ("PASS" if ok else "FALL SHORT")
    short = {s["figure"] for s in d["shortfalls"]}
    for f in d["figures"]:
        assert f["status"] in ("PASS", "FALL SHORT", "n/a")
        assert (f"{f['id']}: {f['name']}" in short) == (f["status"] == "FALL SHORT"), f
    assert figs  # non-empty


def test_funnel_ladder_and_peer(smoke):
    _, d = smoke
    s = d["funnel"]["l1"]
    cells = [r["cells"] for r in s["ladder"]]
    assert cells == sorted(cells) and len(cells) >= 3
    assert all(0.0 < r["max_abs_e"] < 1.0 for r in s["ladder"])
    m = d["funnel"]["mol_l1"]
    # the smoke scale's cap cannot bind (a ~1 s run against 120 s), so the run must reach T;
    # the capped outcome is tested with a fake clock below (issue 18)
    assert m["message"] == "reached T", "the smoke-scale CPU cap bound: raise it, do not rely on speed"
    assert m["completed"] and m["held"] and d["funnel_l1_mol_s"] == m["cpu_s"]


def test_openloop_peer_ladder_is_fixed_at_smoke_scale(smoke):
    """No rung of the peer's ladder is chosen by CPU-time extrapolation at the smoke scale."""
    _, d = smoke
    assert [r["N"] for r in d["openloop"]["mol_ladder"]] == [11, 21, 41]
    assert all(r["completed"] for r in d["openloop"]["mol_ladder"]) and "mol_next" not in d["openloop"]


def test_capped_peer_is_reported_not_timed(tmp_path, monkeypatch):
    """When the peer's CPU cap binds (here by a fake clock: 1/16 s per accepted step, cap 120 s,
    so it binds after 1 921 steps, before T at about 2 300), the run is recorded as capped: no funnel_l1_mol_s,
    the reason in its message, and the figure row says how far it got."""
    import drill.bench.baselines as bl

    class Clock:
        now = 0.0

        def __call__(self):
            Clock.now += 0.0625
            return Clock.now
    monkeypatch.setattr(bl, "_cpu_clock", Clock())
    rep = run_bench(tmp_path, scale="smoke", sections=("funnel",), log=lambda m: None)
    d = json.loads(rep.json_path.read_text())
    m = d["funnel"]["mol_l1"]
    assert not m["completed"] and "CPU budget of 120 s exhausted" in m["message"]
    assert 0.0 < m["reached"] < 10.0 and m["steps"] == 1921
    assert d["funnel_l1_mol_s"] is None and m["y_T"] is None
    row = next(f for f in d["figures"] if f["name"].startswith("paper's method, funnel ℓ = 1"))
    assert f"reached t = {m['reached']:.4g} of 10" in row["measured"] and row["status"] == "n/a"


def test_per_step_rows(smoke):
    _, d = smoke
    rows = d["per_step"]["rows"]
    assert {r["distributed"] for r in rows} == {False, True}
    for r in rows:
        assert r["ns_per_cell_step"] == pytest.approx(1e9 * r["loop_cpu_s"] / (r["cells"] * r["steps"]))
    rp = d["resolvent_paths"]["rows"][0]
    assert rp["max_dy"] <= 1e-7 and d["clarabel_over_fast"] == rp["ratio"]


def test_a_failing_section_is_recorded_and_the_rest_runs(tmp_path, monkeypatch):
    def boom(self):
        raise RuntimeError("simulated failure")
    monkeypatch.setattr(bench.BenchRun, "per_step", boom)
    rep = run_bench(tmp_path, scale="smoke", sections=("per_step", "resolvent_paths"), log=lambda m: None)
    d = json.loads(rep.json_path.read_text())
    assert d["errors"] == {"per_step": "RuntimeError: simulated failure"}
    assert d["clarabel_over_fast"] is not None and "Errors" in rep.markdown()


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="scale"):
        run_bench(tmp_path, scale="huge")
    with pytest.raises(ValueError, match="sections"):
        run_bench(tmp_path, scale="smoke", sections=("everything",))


def test_cli_exit_code(tmp_path, monkeypatch, capsys):
    from drill.cli import main

    real = bench.run_bench
    seen = {}

    def small(out, quick=False):
        seen["quick"] = quick
        return real(out, scale="smoke", sections=("resolvent_paths",), log=lambda m: None)
    monkeypatch.setattr(bench, "run_bench", small)
    assert main(["bench", "--out", str(tmp_path), "--quick"]) == 0
    assert seen == {"quick": True}
    out = capsys.readouterr().out
    assert "clarabel vs fast" in out and "bench.json" in out
    assert json.loads((tmp_path / "bench.json").read_text())["clarabel_over_fast"] > 0


def test_update_docs_splices_the_report_between_the_markers():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "update_docs.py"
    spec = importlib.util.spec_from_file_location("update_docs", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    doc = "intro\n<!-- bench:begin -->\nold\n<!-- bench:end -->\nnotes\n"
    new = mod.splice(doc, "# drill bench (quick)\n\n| a |\n## 1. Open loop\n")
    assert new == ("intro\n<!-- bench:begin -->\n### drill bench (quick)\n\n| a |\n#### 1. Open loop\n"
                   "<!-- bench:end -->\nnotes\n")
    with pytest.raises(ValueError, match="bench:begin"):
        mod.splice("no markers", "x")
    # the page in the repository carries the markers
    assert mod.BEGIN in mod.DOC.read_text() and mod.END in mod.DOC.read_text()


def test_resolvent_solves_section(tmp_path):
    """The resolvent-solve section: the polished clarabel and Douglas-Rachford values are the exact
    resolvent (to rounding), and every ratio is to the fast path of the same case and size."""
    rep = run_bench(tmp_path, scale="smoke", sections=("resolvent_solves",), log=lambda m: None)
    rows = rep.data["resolvent_solves"]["rows"]
    assert {r["case"] for r in rows} == {"nemytskii Coulomb", "two-block D+B", "general skew D+B"}
    for case in {r["case"] for r in rows}:
        mine = [r for r in rows if r["case"] == case]
        assert mine[-1]["ratio_to_fast"] == 1.0
        for r in mine:
            assert r["ratio_to_fast"] == pytest.approx(r["seconds"] / mine[-1]["seconds"], rel=1e-12)
    polished = [r for r in rows if "polish" in r["path"]]
    assert len(polished) == 4 and all(r["max_err"] <= 1e-12 for r in polished)
    assert "Resolvent solves" in rep.markdown()


def test_layered_funnel_section_at_smoke_scale(tmp_path):
    """Figure 6 (the field-scale funnel loop on sections): the layered plant converges at first
    order to its Richardson reference and reaches 1 % of max|y| on its ladder, the PDE plant's
    errors shrink; the verdict follows the recorded ratio (no assertion on the timing itself).
    The layered plant's friction in two half passes (cells and nodes, 361b723) halved its error
    and leaves 10-50 cells pre-asymptotic (orders 0.80, 0.75 against the q = 320 reference; 0.86,
    0.92, 0.96, 0.98 from 100 to 800 cells): the ladder runs to 400 cells, the orders rise and the
    last two pairs are first order."""
    rep = run_bench(tmp_path, scale="smoke", sections=("layered_funnel",), log=lambda m: None)
    d = json.loads(rep.json_path.read_text())
    assert d["errors"] == {} and d["sections_done"] == ["layered_funnel"]
    s = d["layered_funnel"]
    lay = s["ladders"]["layered"]["rows"]
    assert [r["cells"] for r in lay] == [10, 20, 50, 100, 200, 400]
    orders = [r["order"] for r in lay[1:]]
    assert all(0.7 < o < 1.2 for o in orders) and orders[-1] > orders[-2] > orders[-3]
    assert all(0.85 < o < 1.2 for o in orders[-2:])
    assert all(r["funnel_held"] for rows in s["ladders"].values() for r in rows["rows"])
    assert lay[0]["error"] > s["target_error"] >= lay[-1]["error"]          # bracketed: a CPU figure exists
    assert s["cpu_at_target"]["layered"] is not None
    pde = [r["error"] for r in s["ladders"]["pde"]["rows"]]
    assert pde[1] < pde[0]
    assert s["ratio"] == (None if s["cpu_at_target"]["pde"] is None
                          else pytest.approx(s["cpu_at_target"]["pde"] / s["cpu_at_target"]["layered"]))
    f = next(f for f in d["figures"] if f["id"] == "6")
    ok = s["ratio"] is not None and s["ratio"] >= TARGETS["layered_funnel_ratio"]
    assert f["status"] == ("PASS" if ok else "FALL SHORT")
    assert "## 6. Funnel loop on sections" in rep.markdown()


def test_interleaved_alternates_the_two_sides_and_takes_medians(monkeypatch):
    """drill.bench.timing.interleaved: A, B, A, B, ... (a load change hits both), the ratio of the
    medians and the spread of the pairwise ratios (issue 15); a fake clock makes it exact."""
    from drill.bench import timing

    order, cpu = [], {"a": iter([1.0, 3.0, 2.0]), "b": iter([2.0, 2.0, 4.0])}

    def once(fun):
        side = fun()
        order.append(side)
        return side, next(cpu[side]), 0.0
    monkeypatch.setattr(timing, "cpu_time", once)
    iv = timing.interleaved(lambda: "a", lambda: "b", repeats=3, keep=True)
    assert order == ["a", "b", "a", "b", "a", "b"]
    assert iv["a_cpu_s"] == 2.0 and iv["b_cpu_s"] == 2.0 and iv["ratio"] == 1.0
    assert iv["ratio_spread"] == [0.5, 1.5] and iv["results"] == ("a", "b")


def test_timed_is_the_median_of_three_short_runs(monkeypatch):
    from drill.bench import timing

    cpu = iter([0.3, 0.1, 0.2])
    monkeypatch.setattr(timing, "cpu_time", lambda fun: (fun(), next(cpu), 1.0))
    out, tm = timing.timed(lambda: 7, repeat_below=1.0)
    assert out == 7 and (tm.cpu, tm.runs, tm.spread) == (0.2, 3, [0.1, 0.3])


def test_timed_runs_a_long_call_once_and_counts_the_failures_it_is_told_to(monkeypatch):
    from drill.bench import timing

    cpu = iter([2.0, 0.5, 0.5])
    monkeypatch.setattr(timing, "cpu_time", lambda fun: (fun(), next(cpu), 1.0))
    assert timing.timed(lambda: 1, repeat_below=1.0)[1].runs == 1
    calls = iter([ZeroDivisionError, 5, ZeroDivisionError])

    def flaky():
        v = next(calls)
        if v is ZeroDivisionError:
            raise v
        return v
    monkeypatch.setattr(timing, "cpu_time", lambda fun: (fun(), 0.5, 1.0))
    out, tm = timing.timed(flaky, repeat_below=float("inf"), catch=(ZeroDivisionError,))
    assert out == 5 and (tm.runs, tm.failures, tm.cpu) == (1, 2, 0.5)
    with pytest.raises(ValueError, match="repeats"):
        timing.timed(lambda: 1, repeats=0)
    # alternating: a first round at or above repeat_below is not repeated
    monkeypatch.setattr(timing, "cpu_time", lambda fun: (fun(), 20.0, 1.0))
    cpu, first = timing.alternating({"a": lambda: 1, "b": lambda: 2}, 3, repeat_below=30.0)
    assert cpu == {"a": [20.0], "b": [20.0]} and first == {"a": 1, "b": 2}
    assert timing.interleaved(lambda: 1, lambda: 2, 3, repeat_below=50.0)["repeats"] == 3


def test_field_case_at_the_smoke_scale(tmp_path):
    """Issue 25's field case: the toolkit's plant and the explicit peer on the same grid in one run; the
    keys of bench.json, the two runs' measures agree (a deterministic figure), the verdicts follow the
    recorded numbers (no assertion on the timing itself)."""
    from drill.bench.field_case import FIELD_TARGETS

    rep = run_bench(tmp_path, scale="smoke", sections=("field_case",), log=lambda m: None, progress=False)
    d = rep.data
    assert d["errors"] == {} and d["sections_done"] == ["field_case"]
    s = d["field_case"]
    assert d["field_case_ratio_vs_explicit"] == pytest.approx(s["toolkit_cpu_s"] / s["peer_cpu_s"])
    assert d["field_case_realtime_factor"] == pytest.approx(s["T"] / s["toolkit_cpu_s"])
    assert s["cells_peer"] == 100 and abs(s["cells_toolkit"] - 100) <= 2
    # the layered plant (exact transport) and the peer on 100 cells agree on the band within 2 % with the
    # linear drop (the two schemes' O(Δξ) difference at its kink: 1.7 / 0.78 / 0.2 % at 100 / 200 / 400 cells,
    # tests/drill/test_explicit_peer.py::test_peer_converges_to_the_toolkit_with_the_linear_drop), within 1 %
    # with the exponential drop (asserted below)
    assert s["agreement"]["worst"] < 0.02 and s["max_abs_dz"] < 0.01
    assert s["law"] == "linear" and "linear" in s["case"]
    # the exponential Stribeck law of the same levels is the second case, reported beside it
    s2 = d["field_case_stribeck"]
    assert s2["law"] == "stribeck" and d["field_case_stribeck_ratio_vs_explicit"] == pytest.approx(
        s2["toolkit_cpu_s"] / s2["peer_cpu_s"])
    assert s2["agreement"]["worst"] < 0.01
    rows = [f for f in d["figures"] if f["id"] == "25"]
    # per law: CPU, real-time factor, agreement, and the sampling uncertainty (reported only)
    assert len(rows) == 8 and all(f["section"] == "field_case" for f in rows)
    assert [f["status"] for f in rows if "sampling uncertainty" in f["name"]] == ["n/a", "n/a"]
    agree = [f for f in rows if "band, period and stuck fraction" in f["name"]]
    assert all((f["status"] == "FALL SHORT") == f["measured"].startswith("fails") for f in agree)
    assert "field_case_long_agreement" not in d          # the long window: full scale only
    assert rows[0]["status"] == ("PASS" if d["field_case_ratio_vs_explicit"] <= FIELD_TARGETS[
        "field_case_ratio_vs_explicit"] else "FALL SHORT")
    assert "## 25. Field case" in rep.markdown()


def test_a_registered_figure_is_run_and_reported(tmp_path, monkeypatch):
    """One line in drill.bench.cases.FIGURES adds a section: its entries reach bench.json, its rows
    the figures table, its Markdown the report."""
    import sys
    import types

    from drill.bench import cases, harness, report

    mod = types.ModuleType("_fake_figure")
    mod.measure = lambda cfg, log: {"fake_ratio": 0.5, "fake": {"scale": cfg["ps_steps"]}}
    mod.rows = lambda d, add: add("99", "fake", "≤ 1", f"{d['fake_ratio']}", d["fake_ratio"] <= 1) if "fake" in d else None
    mod.markdown = lambda d, fmt: ["## 99. Fake\n"] if "fake" in d else []
    monkeypatch.setitem(sys.modules, "_fake_figure", mod)
    figs = cases.FIGURES + (cases.Figure("fake", "_fake_figure:measure", rows="_fake_figure:rows",
                                         markdown="_fake_figure:markdown"),)
    for m in (cases, harness, report):
        monkeypatch.setattr(m, "FIGURES", figs)
    monkeypatch.setattr(harness, "SECTIONS", cases.SECTIONS + ("fake",))
    rep = run_bench(tmp_path, scale="smoke", sections=("fake",), log=lambda m: None, progress=False)
    d = rep.data
    assert d["errors"] == {} and d["fake_ratio"] == 0.5 and d["fake"] == {"scale": cases.SCALES["smoke"]["ps_steps"]}
    assert [(f["id"], f["status"], f["section"]) for f in d["figures"]] == [("99", "PASS", "fake")]
    assert "## 99. Fake" in rep.markdown()


def test_bench_json_is_strict_json_with_the_nulls_listed(tmp_path):
    """bench.json goes through the toolkit's one JSON conversion (drill._io.strict_json, as
    summary.json): a non-finite figure (a peer that did not run, a ratio over 0 s) is null, never
    ``Infinity``/``NaN``, and listed in ``null_values`` with its path and value; numpy scalars and
    arrays are plain numbers and lists; other objects (a path) are their text."""
    from pathlib import Path

    def no_constants(name):
        raise AssertionError(f"not JSON: {name}")

    run = bench.BenchRun(tmp_path, "smoke", log=lambda m: None)
    run.d.update({"a_ratio": float("inf"), "a_peer_ratio": np.float64("nan"),
                  "scaling": {"slopes": np.array([1.0, -np.inf]), "n": np.int64(3), "ok": np.bool_(True)},
                  "where": Path("/x/y")})
    run.save()
    d = json.loads((tmp_path / "bench.json").read_text(), parse_constant=no_constants)
    assert d["a_ratio"] is None and d["a_peer_ratio"] is None
    assert d["scaling"] == {"slopes": [1.0, None], "n": 3, "ok": True} and d["where"] == "/x/y"
    assert d["null_values"]["entries"] == {"a_ratio": "inf", "a_peer_ratio": "nan",
                                           "scaling.slopes[1]": "-inf"}
    assert d["null_values"]["why"] == drill._io.NULL_WHY
