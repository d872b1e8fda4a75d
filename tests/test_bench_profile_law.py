"""The bench's profile-law figure (drill.bench.profile_law): its Coulomb and non-monotone Stribeck
variants report their keys and rows (no time is asserted: the figure's ratio lives in the bench)."""
import math

import pytest

from drill.bench import profile_law as pl


def test_profile_law_figure_reports_both_laws_and_rows():
    d = pl.profile_law_figure({"pl_cells": 20, "pl_steps": 5, "pl_repeat": 1}, lambda s: None)
    assert set(d) == {"profile_law_ratio", "profile_law", "profile_law_stribeck_ratio", "profile_law_stribeck"}
    s = d["profile_law_stribeck"]
    assert s["profile_law_stribeck_law"] == pl.PROFILE_LAWS["stribeck"]
    assert s["profile_law_stribeck_ratio_min"] <= s["profile_law_stribeck_ratio"] <= s["profile_law_stribeck_ratio_max"]
    assert s["profile_law_stribeck_newton_median"] >= 0 and math.isfinite(s["profile_law_stribeck_newton_max"])
    rows = []
    pl.profile_law_rows(d, lambda *r: rows.append(r))
    assert [r[0] for r in rows] == ["25b", "25b'"]
    assert rows[1][4] == (d["profile_law_stribeck_ratio"] <= pl.PROFILE_LAW_TARGET)
    # the inclination model's law at each node: the non-monotone family, one class, its γ varying
    m = pl.profile_model("inclination", law="stribeck")
    laws = [m.distributed_friction_at(x) for x in (0.0, 0.25, 0.75)]
    assert len({type(l) for l in laws}) == 1 and len({l.gamma for l in laws}) == 3
    with pytest.raises(ValueError, match="law must be one of"):
        pl.profile_model("uniform", law="tanh")
