"""Warnings point at the user's line, not at the library's (issue 15)."""
import warnings

import drill


def test_theorem_4_1_warning_points_at_the_callers_line():
    m, c, cfg = drill.presets.paper(length=1.0)   # Table 1: the bit law is not monotone
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        drill.simulate(m, controller=c, T=0.05, dt=cfg["dt"], cells=cfg["cells"])
        line = __import__("inspect").currentframe().f_lineno - 1
    msgs = [w for w in caught if str(w.message).startswith("Theorem 4.1")]
    assert msgs, "the paper's case violates Assumption 4.1 (i) and must say so"
    assert all(w.filename == __file__ and w.lineno == line for w in msgs), [(w.filename, w.lineno) for w in msgs]
