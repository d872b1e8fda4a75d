"""drill.bench.field_case: the sampling comparison of the field case's measures (the difference of the
two codes against their combined standard error, the window-to-window spread of long runs) and the
long window (both codes on one grid over a longer run, reported beside the 60 s figure), on small
sizes; JSON-safe, the verdicts following the recorded numbers."""
import json
import math

import pytest

from drill.bench.field_case import SAMPLING_Z, _sampling, field_case_markdown, field_case_rows, run_long_window
from drill._io import json_ready
from drill.bench.report import fmt


def _m(f, se, per, per_se, n):
    return {"stuck_fraction": f, "stuck_fraction_se": se, "onset_period": per, "onset_period_se": per_se, "n_cycles": n}


def test_sampling_comparison_is_the_difference_over_the_combined_error():
    """|Δ| / √(SE_a² + SE_b²) with the verdict at SAMPLING_Z; the spread variant likewise; missing errors
    give None (never NaN)."""
    a, b = _m(0.302, 0.033, 5.75, 0.21, 4), _m(0.336, 0.042, 5.79, 0.20, 4)
    s = _sampling(a, b, spread={"stuck_fraction": {"toolkit": 0.046, "peer": 0.041}})
    e = s["stuck_fraction"]
    assert e["difference"] == pytest.approx(-0.034)
    assert e["combined_se"] == pytest.approx(math.sqrt(0.033 ** 2 + 0.042 ** 2))
    assert e["z_se"] == pytest.approx(0.034 / math.sqrt(0.033 ** 2 + 0.042 ** 2)) and e["within_se"] is True
    assert e["z_spread"] == pytest.approx(0.034 / math.hypot(0.046, 0.041)) and e["within_spread"] is True
    p = s["onset_period"]
    assert p["z_se"] == pytest.approx(0.04 / math.hypot(0.21, 0.20)) and "z_spread" not in p
    # a difference of exactly SAMPLING_Z combined errors is within, a larger one is not
    c = math.hypot(0.01, 0.01)
    assert _sampling(_m(0.3 + SAMPLING_Z * c * (1 - 1e-9), 0.01, 5.0, 0.1, 40), _m(0.3, 0.01, 5.0, 0.1, 40))[
        "stuck_fraction"]["within_se"] is True
    assert _sampling(_m(0.3 + 1.01 * SAMPLING_Z * c, 0.01, 5.0, 0.1, 40), _m(0.3, 0.01, 5.0, 0.1, 40))[
        "stuck_fraction"]["within_se"] is False
    none = _sampling(_m(0.0, None, None, None, 0), _m(0.0, None, None, None, 0))
    assert none["stuck_fraction"]["z_se"] is None and none["stuck_fraction"]["within_se"] is None
    assert none["onset_period"]["difference"] is None
    json.dumps(none, allow_nan=False)


def test_long_window_on_a_small_grid():
    """Both codes for 8 s on 100 cells, measured over 2–8 s: the measures and their agreement as the
    figure's, two disjoint 3 s windows for the spread, CPU recorded; the section's rows say it is
    not a target and the report carries its table; bench.json-safe."""
    cfg = dict(fc_T=3.0, fc_cells=100, fc_f_rat=0.65, fc_law="linear")
    lw = run_long_window(cfg, "linear", 8.0, (2.0, 8.0), 3.0)
    assert lw["T"] == 8.0 and lw["window"] == [2.0, 8.0] and lw["cells"] == 100
    assert lw["window_spread"]["windows"] == 2 and lw["window_spread"]["length"] == 3.0
    assert set(lw["measures"]) == {"toolkit", "peer"} and lw["toolkit_cpu_s"] > 0 and lw["peer_cpu_s"] > 0
    for k in ("toolkit", "peer"):
        assert lw["measures"][k]["window"] == [2.0, 8.0]
    assert lw["agreement"]["worst"] == max(v for k, v in lw["agreement"].items() if k != "worst")
    nulls = {}
    json.dumps(json_ready(lw, "", nulls), allow_nan=False)
    assert nulls == {}                              # no non-finite number anywhere
    with pytest.raises(ValueError, match="fc_long_window"):
        run_long_window(cfg, "linear", 8.0, (2.0, 9.0), 3.0)
    # the rows and Markdown of a section holding a long window (the 60 s part faked from the long one)
    sec = {"case": "c", "plant": "layered", "T": 3.0, "cells_peer": 100, "cells_toolkit": 100, "dt_toolkit": 1e-3,
           "dt_peer": 1e-3, "courant_peer": 0.99, "window": [1.5, 3.0], "stick_speed": 0.2, "slip_speed": 2.0,
           "toolkit_cpu_s": 1.0, "peer_cpu_s": 2.0, "timing": {"repeats": 1}, "measures": lw["measures"],
           "agreement": {**lw["agreement"], "worst": 0.2}, "sampling": lw["sampling"], "long": lw, "law": "linear"}
    d = {"field_case": sec, "field_case_ratio_vs_explicit": 0.5, "field_case_realtime_factor": 3.0}
    rows = []
    field_case_rows(d, lambda *a: rows.append(a))
    long_rows = [r for r in rows if "long window" in r[1]]
    assert len(long_rows) == 1 and long_rows[0][4] is None and "not a target" in long_rows[0][1]
    fail = [r for r in rows if "band, period and stuck fraction" in r[1]]
    assert fail[0][4] is False and fail[0][3].startswith("fails")
    md = "\n".join(field_case_markdown(d, fmt))
    assert "The 3 s figure fails" in md and "Long window (reported, not a target)" in md
