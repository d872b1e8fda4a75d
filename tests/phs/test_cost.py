"""drill.bench.phs_cost: the bench function runs every example beside the drill string's
friction-free step and reports finite per-unknown costs and ratios (no timing asserted: speed
goals live in the bench)."""
import numpy as np
import pytest

from drill.bench.phs_cost import phs_cost


def test_phs_cost_reports_every_example():
    out = phs_cost(unknowns=101, steps=3, repeats=1)
    assert set(out) == {"drill_string", "A_drill_string", "B_transmission_line", "C_timoshenko", "D_water_hammer"}
    for v in out.values():
        assert abs(v["unknowns"] - 101) <= 2 and np.isfinite(v["ratio"]) and v["s_per_unknown_step"] > 0


def test_phs_cost_checks_its_size():
    with pytest.raises(ValueError, match="unknowns must be an integer >= 41"):
        phs_cost(unknowns=10)


def test_phs_figure_is_a_bench_section_with_one_row_per_example():
    from drill.bench.cases import FIGURES
    from drill.bench.phs_cost import PHS_TARGET, phs_figure, phs_rows

    assert "phs_cost" in [f.section for f in FIGURES]
    d = phs_figure({"phs_unknowns": 101, "phs_steps": 3, "phs_repeats": 1}, lambda m: None)
    rows = []
    phs_rows(d, lambda *a: rows.append(a))
    assert len(rows) == 4
    for _id, _name, target, _measured, ok in rows:
        assert target == f"≤ {PHS_TARGET:g}" and ok in (True, False)
    assert d["phs_cost_ratio_max"] == max(v["ratio"] for k, v in d["phs_cost"].items() if k != "drill_string")
