"""drill bench, section "banded" (issue 13) at the smoke scale: the keys of bench.json, and the
deterministic parts of the figures (no fallback, the discrete energy inequality at every step,
agreement with the clarabel path, the banded resolvent's inclusion residual); no timing asserted."""
import json

import numpy as np

import pytest

from drill.bench.harness import run_bench

KEYS = ("banded_resolvent_1e5_ms", "banded_resolvent_ratio_vs_general", "distributed_coulomb_long_steps",
        "distributed_coulomb_long_ratio", "distributed_coulomb_max_over_median", "distributed_coulomb_fallback_steps")


@pytest.fixture(scope="module")
def banded_smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench_banded")
    rep = run_bench(out, scale="smoke", sections=("banded",), log=lambda m: None, progress=False)
    return rep, json.loads((out / "bench.json").read_text())


def test_keys_and_deterministic_figures(banded_smoke):
    rep, d = banded_smoke
    assert d["errors"] == {} and d["sections_done"] == ["banded"]
    for k in KEYS:
        assert d[k] is not None and d[k] >= 0
    b = d["banded"]
    assert d["distributed_coulomb_long_steps"] == 120 and b["long"]["cells"] == 300
    assert d["distributed_coulomb_fallback_steps"] == 0
    assert b["resolvent"]["residual_rel"] <= 1e-12
    assert b["resolvent"]["general_splitting_max_diff"] <= 1e-9 and b["resolvent"]["general_clarabel_max_diff"] <= 1e-7
    assert b["long"]["energy_gap_max_rel"] <= 1e-12          # E_k − E_{k−1} <= supplied − dissipated
    assert b["long"]["stuck_nodes_max"] > 0                   # the run reaches sticking along the string
    assert b["long"]["steps_where_stuck_set_size_changes"] > 2     # ... repeatedly
    assert b["coarse_max_dv_vs_clarabel"] <= 1e-7
    rows = [f for f in d["figures"] if f["id"].startswith("13")]
    assert [f["id"] for f in rows] == ["13a", "13b", "13c", "13d"]
    assert rows[0]["status"] == "FALL SHORT"                  # n = 1001 < 1e5: not the figure's size
    assert rows[1]["status"] == "FALL SHORT"                  # 120 steps < 2000
    assert rows[3]["status"] == "PASS"
    assert "13a" in rep.md_text or "banded resolvent" in rep.md_text


def test_stribeck_figures_at_a_small_size():
    """The section of issue 25's Stribeck-bit and random two-block figures runs and reports its keys
    (sizes far below the figures'; no time is asserted)."""
    from drill.bench.banded_figures import stribeck_figures, stribeck_rows

    d = stribeck_figures({"sb_cells": 300, "sb_steps": 200, "tb_n": 2001, "tb_seeds": 2, "tb_repeats": 2}, lambda m: None)
    for key in ("stribeck_bit_distributed_ratio", "stribeck_bit_newton_median", "stribeck_bit_newton_max",
                "twoblock_random_ratio"):
        assert np.isfinite(d[key])
    run = d["stribeck_bit"]["run"]
    assert run["fallback_steps"] == 0 and run["energy_gap_max_rel"] <= 1e-12
    assert all(r["residual_rel"] <= 1e-12 for r in d["stribeck_bit"]["twoblock_random"]["rows"])
    by_lam = d["stribeck_bit"]["twoblock_random"]["by_lam"]
    assert sorted(by_lam) == ["0.05", "5", "50"] and np.isfinite(d["twoblock_random_ratio_other_lams"])
    assert all(r["residual_rel"] <= 1e-12 for t in by_lam.values() for r in t["rows"])
    rows = []
    stribeck_rows(d, lambda *a: rows.append(a))
    assert [r[0] for r in rows] == ["25c", "25d", "25d'"]


def test_stribeck_cases_at_a_small_size():
    """The Stribeck figure on the cases the bench did not design (drill.bench.banded_figures.STRIBECK_CASES)
    at a small size: every case runs without the fallback and with the discrete energy inequality at
    every step, one row per case; no timing asserted."""
    from drill.bench.banded_figures import STRIBECK_CASES, stribeck_case_figures, stribeck_case_rows

    d = stribeck_case_figures({"sbc_steps": 60, "sbc_cells_scale": 0.01}, lambda m: None)
    assert [r["case"] for r in d["stribeck_cases"]] == [c for _, c, _ in STRIBECK_CASES]
    for r in d["stribeck_cases"]:
        assert r["fallback_steps"] == 0 and r["energy_gap_max_rel"] <= 1e-12
        assert 1 <= r["newton_median"] <= r["newton_max"]
    rows = []
    stribeck_case_rows(d, lambda *a: rows.append(a))
    assert len(rows) == len(STRIBECK_CASES) and all(a[0] == "25c+" for a in rows)
    assert d["stribeck_cases_newton_max"] == max(r["newton_max"] for r in d["stribeck_cases"])


def test_si_string_steps_have_an_exact_selection_within_the_reported_bound():
    """Well B in SI units (torques ~1e4 N m, H's entries ~1e2-1e5): each step's banded inclusion
    returns f ∈ F(y) entrywise (the Coulomb side force and the Stribeck bit evaluated at the computed
    velocities) and its residual b − H y − λ W f, measured in the certificate's norm ‖·‖_{D⁻¹}
    (D the Gershgorin margins of H̃), is at most the reported bound."""
    from drill.bench.banded_figures import _si_string, _si_torque
    from drill.numerics.grid import StaggeredGrid
    from drill.numerics.stepper import Stepper

    st = Stepper(StaggeredGrid(_si_string(True), 400), scheme="euler")
    F = st.factor(1e-3)
    inc = st.friction.banded(F)
    assert inc._as is not None                          # the active-set step applies
    s = st.initial_state(u0=_si_torque(0.0))
    laws = list(st.grid.fd_laws) + [st.grid.bit_friction]      # the model's own law at every node
    assert all(law is not None for law in laws)
    seen_stuck = 0
    for k in range(1, 80):
        r, sig, dd = np.empty(F.grid_N + 1), np.empty(F.grid_N), np.empty(F.grid_N)
        F.rhs(1.0, s.x[:F.grid_N], s.v, s.traction, _si_torque(k * 1e-3), r, sig, dd)
        res = inc.solve(r, y0=s.v)
        y, f = res.value, res.info["selection"]
        for j in range(y.size):
            lo, hi = laws[j].bounds(np.array([y[j]]))
            tol = 1e-12 * (1 + abs(f[j]))
            assert lo[0] - tol <= f[j] <= hi[0] + tol
        e = r - F.H_matvec(y) - inc.lam * inc.w * f
        assert np.sqrt(np.sum(e * e * inc._cert_dinv)) <= res.tol
        seen_stuck += int(np.any(y[:-1] == 0.0))
        s = st.step(s, k * 1e-3, _si_torque(k * 1e-3))
    assert seen_stuck > 0                                # the string sticks somewhere in these steps
