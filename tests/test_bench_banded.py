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
    rows = []
    stribeck_rows(d, lambda *a: rows.append(a))
    assert [r[0] for r in rows] == ["25c", "25d"]
