"""Reproduction of §5: files written by reproduce_paper / python -m drill.studies.reproduce."""
import json

import numpy as np
import pytest

from drill import presets
from drill.control.closed_loop import funnel_check, simulate_closed_loop
from drill.studies.reproduce import main, reproduce_paper

pytestmark = pytest.mark.filterwarnings("ignore:Theorem 4.1")

KEYS = {"funnel_held", "max_abs_e", "y_final", "T", "dt", "cells", "mode", "wall_s"}
ARRAYS = {"t", "y", "z", "u", "v", "e", "w", "psi", "I"}


def test_presets_match_table_1():
    m, ctrl, cfg = presets.paper(length=1.0)
    assert (m.length, m.bit_inertia, m.Gamma, m.wave_speed, m.delay) == (1.0, 1.0, 1.0, 1.0, 1.0)
    fe = m.bit_friction
    assert (fe.A, fe.eps, fe.h, fe.Delta) == (1.0, 1e-3, 0.1, 0.1)
    assert m.distributed_friction(2.0) == pytest.approx(0.3 * np.arctan(2.0))
    assert (ctrl.k, ctrl.alpha, ctrl.beta, ctrl.v_hat) == (1.0, 1.0, 1.0, 1.0)
    assert (ctrl.psi.a, ctrl.psi.b, ctrl.psi.d, ctrl.yref(3.0)) == (8.0, 1.0, 0.1, 5.0)
    assert cfg["T"] == 10.0 and m.length / cfg["cells"] == pytest.approx(0.02)
    assert (m.delay / cfg["dt"]) == pytest.approx(round(m.delay / cfg["dt"]))   # Δt divides ω
    m10, c10, cfg10 = presets.paper(length=10.0)
    assert (c10.alpha, c10.beta, cfg10["T"], m10.delay) == (1.2, 1.2, 100.0, 10.0)
    with pytest.raises(ValueError, match="length must be 1.0 or 10.0"):
        presets.paper(length=3.0)


def test_reproduce_l1_writes_summary_npz_and_figures(tmp_path):
    s = reproduce_paper(length=1.0, out=tmp_path / "l1", quick=True)
    assert KEYS <= set(s)
    saved = json.loads((tmp_path / "l1" / "summary.json").read_text())
    assert KEYS <= set(saved) and saved["funnel_held"] is True and saved["mode"] == "oracle"
    assert saved["max_abs_e"] < 1.0 and abs(saved["y_final"] - 5.0) < 0.15
    with np.load(tmp_path / "l1" / "result.npz") as f:
        assert ARRAYS <= set(f.files)
        t, y, I, psi, w = f["t"], f["y"], f["I"], f["psi"], f["w"]
        assert t[-1] == pytest.approx(10.0) and y.shape == t.shape
        assert np.all(np.abs(w) < psi)
        assert y[-1] == pytest.approx(saved["y_final"])
    for name in ("overview", "tracking", "funnel", "input", "integrator", "error"):
        p = tmp_path / "l1" / f"{name}.png"
        assert p.exists() and p.stat().st_size > 5000


def test_cli_oracle_and_measured_threshold(tmp_path, capsys):
    assert main(["--length", "1", "--out", str(tmp_path / "a"), "--quick", "--no-figures"]) == 0
    assert "funnel_held = True" in capsys.readouterr().out
    # the paper's k = 1 is below the measured-mode threshold: a clear error naming k and the value
    assert main(["--length", "1", "--out", str(tmp_path / "b"), "--mode", "measured"]) == 2
    err = capsys.readouterr().err
    assert "k > 2" in err and "43.69" in err and "got k = 1" in err


def test_cli_measured_with_damping_reports_infeasibility(tmp_path, capsys):
    """k = 50 clears the threshold, but Table 1's damping makes the reconstruction defect (up to
    ωF_dmax ≈ 0.47) larger than ψ → 0.1: the true w leaves the funnel; reported, partial data saved."""
    rc = main(["--length", "1", "--out", str(tmp_path / "m"), "--mode", "measured", "--k", "50", "--damping", "on",
               "--no-figures"])
    assert rc == 1
    assert "left the funnel" in capsys.readouterr().err
    s = json.loads((tmp_path / "m" / "summary.json").read_text())
    assert s["funnel_held"] is False and "left the funnel" in s["failure"] and 1.0 < s["t_final_reached"] < 10.0


def test_measured_mode_without_damping_reproduces_oracle_case():
    m, _, _ = presets.paper(length=1.0)
    from drill.model.drill_string import DrillString

    m0 = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, m.bit_friction)
    _, cm, cfg = presets.paper(length=1.0, mode="measured", k=50.0)
    r = simulate_closed_loop(m0, cm, T=cfg["T"], dt=cfg["dt"], solver="characteristics")
    assert funnel_check(r, cm.psi, m0.delay).held


def test_cli_measured_without_damping_holds(tmp_path, capsys):
    assert main(["--length", "1", "--out", str(tmp_path / "m0"), "--mode", "measured", "--k", "50",
                 "--no-figures"]) == 0
    s = json.loads((tmp_path / "m0" / "summary.json").read_text())
    assert s["funnel_held"] is True and s["damping"] is False and "dropped" in s["note"]
    assert s["solver"] == "characteristics"


def test_cli_measured_without_damping_says_fd_dropped_on_console(tmp_path, capsys):
    assert main(["--length", "1", "--out", str(tmp_path / "m0"), "--mode", "measured", "--k", "50",
                 "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert "funnel_held = True" in out and "note: distributed friction F_d of Table 1 dropped" in out


def test_decimate_keeps_every_columns_extremes_and_ends():
    """Min/max decimation: per bin of the split, the decimated series has the same min, max,
    first and last sample as the full one (what a pixel column shows), for each series."""
    from drill.plotting.simulation import decimate

    rng = np.random.default_rng(0)
    n, cols = 100_003, 500
    t = np.linspace(0.0, 10.0, n)
    y = np.cumsum(rng.standard_normal(n))
    y[40_000:41_000] = y[40_000]                     # a sticking plateau
    y[77_777] = 1e3                                  # an isolated spike
    z = np.sin(t) + 1e-3 * rng.standard_normal(n)
    td, yd, zd = decimate(t, y, z, columns=cols)
    assert td.size <= 4 * 2 * cols and td.size == yd.size == zd.size
    assert np.all(np.diff(td) > 0) and td[0] == t[0] and td[-1] == t[-1]
    edges = np.linspace(0, n, cols + 1).astype(int)
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (td >= t[a]) & (td <= t[b - 1])
        for full, dec in ((y, yd), (z, zd)):
            assert dec[sel].max() == full[a:b].max() and dec[sel].min() == full[a:b].min()
    assert 1e3 in yd
    short = decimate(t[:100], y[:100], columns=cols)
    assert short[0] is not None and np.array_equal(short[1], y[:100])
    with pytest.raises(ValueError, match="columns"):
        decimate(t, y, columns=0)
    with pytest.raises(ValueError, match="shape"):
        decimate(t, y[:-1])


def test_funnel_exit_time_and_marked_figures(tmp_path):
    """A run whose w leaves the funnel: the first exit time is found and the figures are written
    (with the exit marked); a run inside the funnel has no exit."""
    from types import SimpleNamespace

    from drill.plotting.funnel import funnel_exit_time, save_figures

    t = np.linspace(0.0, 6.0, 601)
    psi = 8 * np.exp(-t) + 0.1
    w = -5 * np.exp(-1.5 * t)
    inside = SimpleNamespace(t=t, w=w, psi=psi)
    assert funnel_exit_time(inside) is None
    w_out = w.copy()
    w_out[-1] = -2 * psi[-1]
    assert funnel_exit_time(SimpleNamespace(t=t, w=w_out, psi=psi)) == pytest.approx(6.0)
    w_nan = w.copy()
    w_nan[300:] = np.nan
    assert funnel_exit_time(SimpleNamespace(t=t, w=w_nan, psi=psi)) == pytest.approx(3.0)
    s = reproduce_paper(length=1.0, mode="measured", k=50.0, damping=True, out=tmp_path / "md")
    assert s["funnel_held"] is False and len(s["figures"]) == 6
    with np.load(tmp_path / "md" / "result.npz") as f:
        te = funnel_exit_time(SimpleNamespace(t=f["t"], w=f["w"], psi=f["psi"]))
    assert te is not None and te <= s["t_final_reached"]


def test_reproduce_on_the_layered_plant(tmp_path, capsys):
    """`drill reproduce paper --solver layered` (issue 28: refused, Table 1's cells were passed to
    a plant whose layering follows from dt): the §5 case l = 1 on the layered plant keeps the
    funnel, its error |e| stays below ψ, and it ends within 1e-3 of the PDE plant's y(T)."""
    from drill.cli import main as drill_main

    assert drill_main(["reproduce", "paper", "--quick", "--solver", "layered", "--no-plots",
                       "--out", str(tmp_path / "lay")]) == 0
    lay = json.loads((tmp_path / "lay" / "summary.json").read_text())
    assert lay["solver"] == "layered" and lay["funnel_held"] and lay["max_w_over_psi"] < 1
    pde = reproduce_paper(quick=True, out=tmp_path / "pde", figures=False)
    assert abs(lay["y_final"] - pde["y_final"]) < 1e-3 * abs(pde["y_final"])      # 1e-4 measured
    capsys.readouterr()
