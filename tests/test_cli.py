"""The `drill` command: help texts, bad input, and a --quick run of every study."""
from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import drill

from drill.cli import build_parser, main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIGS = os.path.join(ROOT, "experiments", "configs")
SUBCOMMANDS = ["reproduce", "simulate", "converge", "stickslip", "fieldscale", "sweep", "report"]

TINY = """
title = "tiny open loop"
[model]
length = 1.0
density = 1.0
shear_modulus = 1.0
bit_inertia = 1.0
Gamma = 1.0
[model.bit_friction]
law = "coulomb"
level = 0.5
viscous = 0.1
[torque]
form = "ramp"
value = -1.0
ramp_time = 1.0
[numerics]
T = 2.0
dt = 0.01
cells = 16
"""


def run(argv, capsys):
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_top_level_help(capsys):
    with pytest.raises(SystemExit) as ei:
        main(["--help"])
    assert ei.value.code == 0
    text = capsys.readouterr().out
    for sub in SUBCOMMANDS:
        assert sub in text
    assert "funnel control" in text
    assert main([]) == 2  # no subcommand: help and a usage error status


@pytest.mark.parametrize("sub, words", [
    ("reproduce", ["section 5", "--length", "--mode", "--quick", "summary.json"]),
    ("simulate", ["TOML", "--out", "result.npz"]),
    ("converge", ["energy", "convergence.csv", "--quick", "--dask", "--resume", "--workers", "--no-progress"]),
    ("stickslip", ["Stribeck", "regime map", "--quick", "--dask", "--resume", "--workers", "--no-progress"]),
    ("fieldscale", ["2000 m", "--quick"]),
    ("sweep", ["--set", "--resume", "--dask"]),
    ("report", ["l = 1 and l = 10", "oracle and measured", "report.md", "--quick"]),
])
def test_subcommand_help(sub, words, capsys):
    with pytest.raises(SystemExit) as ei:
        main([sub, "--help"])
    assert ei.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for w in words:
        assert w in text, (sub, w)


def test_console_script_entry_point():
    exe = shutil.which("drill")
    cmd = [exe, "--help"] if exe else [sys.executable, "-m", "drill.cli", "--help"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "stickslip" in out.stdout


def test_bad_input_names_the_key(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY.replace("bit_inertia", "bit_inertai"))
    rc, _, err = run(["simulate", str(bad), "--out", str(tmp_path / "o")], capsys)
    assert rc == 2 and "unknown key 'bit_inertai' in [model] (did you mean 'bit_inertia'?)" in err
    rc, _, err = run(["converge", str(bad), "--out", str(tmp_path / "o"), "--workers", "0"], capsys)
    assert rc == 2 and "--workers must be >= 1" in err
    with pytest.raises(SystemExit):
        build_parser().parse_args(["reproduce", "paper", "--length", "3", "--out", "x"])


def test_simulate_writes_results(tmp_path, capsys):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "sim"
    rc, text, _ = run(["simulate", str(cfg), "--out", str(out)], capsys)
    assert rc == 0
    for f in ("result.npz", "timeseries.csv", "summary.json", "simulation.png"):
        assert (out / f).exists(), f
    s = json.loads((out / "summary.json").read_text())
    assert s["steps"] == 200 and s["cells"] == 16
    assert s["energy_balance_residual"] < 1e-10
    with np.load(out / "result.npz") as f:
        assert f["t"].shape == f["y"].shape == (201,)


def test_sweep_subcommand_and_resume(tmp_path, capsys):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY.replace("T = 2.0", "T = 0.5"))
    out = tmp_path / "sw"
    argv = ["sweep", str(cfg), "--set", "model.bit_friction.level=0.3,0.6", "--set", "torque.value=-1,-2",
            "--out", str(out), "--workers", "1", "--no-progress"]
    rc, text, _ = run(argv, capsys)
    assert rc == 0 and "4 cases" in text and "4 computed now" in text
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and len({r["case_id"] for r in rows}) == 4
    assert {(float(r["model.bit_friction.level"]), float(r["torque.value"])) for r in rows} == \
        {(0.3, -1.0), (0.3, -2.0), (0.6, -1.0), (0.6, -2.0)}
    rc, text, _ = run(argv + ["--resume"], capsys)
    assert rc == 0 and "0 computed now, 4 reused" in text
    rc, _, err = run(argv, capsys)          # an existing sweep is never silently overwritten
    assert rc == 2 and "--resume" in err
    rc, _, err = run(["sweep", str(cfg), "--set", "model.bit_friction.level=-1", "--out", str(tmp_path / "s2"),
                      "--workers", "1", "--no-progress"], capsys)
    assert rc == 2 and "model.bit_friction" in err


def test_sweep_keeps_every_cases_trajectory(tmp_path, capsys):
    """--keep-trajectories: each row's case_id names its run in DIR/trajectories, and the file is
    that case's whole run (its torque and level as set, the record the row summarises)."""
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY.replace("T = 2.0", "T = 0.5"))
    out = tmp_path / "sw"
    argv = ["sweep", str(cfg), "--set", "model.bit_friction.level=0.3,0.6", "--set", "torque.value=-1,-2",
            "--out", str(out), "--workers", "2", "--no-progress", "--keep-trajectories"]
    rc, text, _ = run(argv, capsys)
    assert rc == 0 and "4 computed now" in text
    with open(out / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    files = sorted(p.name for p in (out / "trajectories").iterdir())
    assert files == sorted(r["case_id"] + ".npz" for r in rows)
    shapes = set()
    for r in rows:
        res = drill.SimulationResult.load_npz(out / "trajectories" / (r["case_id"] + ".npz"))
        shapes.add(tuple(np.round(res.u / float(r["torque.value"]), 12)))   # the row's torque, same ramp
        assert float(r["u_final"]) == pytest.approx(res.u[-1], rel=1e-12, abs=1e-15)
        assert float(r["y_max"]) == pytest.approx(res.y.max(), rel=1e-12, abs=1e-15)
        assert float(r["y_final"]) == pytest.approx(res.y[-1], rel=1e-12, abs=1e-15)
    assert len(shapes) == 1
    plain = tmp_path / "plain"                   # without the flag no folder is made
    rc, _, _ = run(argv[:6] + ["--out", str(plain), "--workers", "1", "--no-progress"], capsys)
    assert rc == 0 and not (plain / "trajectories").exists()


def test_converge_quick(tmp_path, capsys):
    out = tmp_path / "conv"
    rc, text, _ = run(["converge", os.path.join(CONFIGS, "convergence_open_loop.toml"), "--out", str(out),
                       "--quick", "--workers", "2", "--no-progress"], capsys)
    assert rc == 0 and "reference: characteristics" in text
    with open(out / "convergence.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert {"dt", "cells", "error", "order"} <= set(rows[0])
    joint = [r for r in rows if r["path"] == "joint" and r["data"] == "smooth"]
    errs = [float(r["error"]) for r in joint]
    assert errs == sorted(errs, reverse=True) and float(joint[-1]["order"]) > 0.75
    assert (out / "convergence.png").stat().st_size > 10_000


def test_stickslip_quick(tmp_path, capsys):
    out = tmp_path / "ss"
    rc, text, _ = run(["stickslip", "--out", str(out), "--quick", "--workers", "2", "--no-progress"], capsys)
    assert rc == 0
    for f in ("stickslip_laws.csv", "stickslip_map.csv", "stickslip_laws.png", "stickslip_limit_cycles.png",
              "stickslip_regime_map.png", "stickslip_limit_cycles.csv"):
        assert (out / f).exists(), f
    with open(out / "stickslip_map.csv") as fh:
        regimes = {r["regime"] for r in csv.DictReader(fh)}
    assert regimes == {"sticking", "stick-slip", "pure slip"}
    with open(out / "stickslip_laws.csv") as fh:
        rows = list(csv.DictReader(fh))
    coul = [r for r in rows if r["law"] == "coulomb" and r["scenario"] == "below_breakaway"][0]
    assert float(coul["y_max_tail"]) == 0.0 and float(coul["stick_fraction"]) == 1.0
    with open(out / "stickslip_limit_cycles.csv") as fh:
        cyc = list(csv.DictReader(fh))
    y = np.array([float(r["y_stribeck"]) for r in cyc])
    assert y.min() == 0.0 and y.max() > 0.3  # the set-valued Stribeck bit sticks exactly and slips


def test_fieldscale_quick(tmp_path, capsys):
    out = tmp_path / "fs"
    rc, text, _ = run(["fieldscale", "--out", str(out), "--quick"], capsys)
    assert rc == 0
    s = json.loads((out / "fieldscale.json").read_text())
    ol = s["open_loop"]
    assert ol["length_m"] == 2000.0 and len(ol["sections"]) == 2
    assert abs(ol["wave_speed_m_s"][0] - np.sqrt(79.3e9 / 7850)) < 1e-6
    assert (out / "fieldscale.png").exists()
    if "skipped" not in s["funnel_loop"]:
        assert s["funnel_loop"]["funnel_held"] is True
        # --quick's horizon is a whole number of the preset's steps (its delay stays exact: no
        # warning of interpolated delays from the toolkit's own study)
        from drill.presets import field_scale

        T, dt = s["funnel_loop"]["T"], field_scale()[2]["dt"]      # the preset's step, omega / 100
        assert abs(T / dt - round(T / dt)) < 1e-6 and s["funnel_loop"]["dt"] == pytest.approx(dt, rel=1e-12)
    # the funnel loop on the pipe + collars sections (outside Theorem 4.1): w stays inside the
    # funnel, the joint reflects most of each wave (impedances sqrt(G rho) I_p of both sections)
    fs = s["funnel_loop_sections"]
    ip = [np.pi * (0.127 ** 4 - 0.1086 ** 4) / 32, np.pi * (0.1651 ** 4 - 0.0714 ** 4) / 32]
    z = [np.sqrt(79.3e9 * 7850) * i for i in ip]
    assert fs["joint_reflection_coefficient"] == pytest.approx((z[1] - z[0]) / (z[1] + z[0]), rel=1e-9)
    assert fs["travel_time_s"] == pytest.approx(2000.0 / np.sqrt(79.3e9 / 7850), rel=1e-9)
    assert fs["funnel_held"] is True and fs["max_abs_e"] < 1.0
    # T = 12 s: the collar modes are still growing (|y| <= 12.4 rad/s), below the study's 50 rad/s;
    # the full run (T = 30 s) diverges and exits 1 (tests/drill/test_verdict.py)
    assert s["failed_runs"] == {} and fs["failed"] is False and fs["max_abs_y"] < 50.0
    assert (out / "fieldscale_funnel_sections.png").exists()


def test_reproduce_quick(tmp_path, capsys):
    out = tmp_path / "rep"
    rc, text, _ = run(["reproduce", "paper", "--length", "1", "--mode", "oracle", "--out", str(out), "--quick"],
                      capsys)
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    for k in ("funnel_held", "max_abs_e", "y_final", "T", "dt", "cells", "mode", "wall_s"):
        assert k in s
    assert s["funnel_held"] is True and s["max_abs_e"] < 1
    with np.load(out / "result.npz") as f:
        assert {"t", "y", "z", "u", "v", "e", "w", "psi", "I"} <= set(f.files)


def test_report_quick(tmp_path, capsys):
    out = tmp_path / "report"
    rc, text, _ = run(["report", "--out", str(out), "--quick"], capsys)
    assert rc == 0
    md = (out / "report.md").read_text()
    assert md.count("| 1 | oracle | pde") == 1 and md.count("| 10 | oracle | pde") == 1
    assert "| 1 | measured |" in md and "| 10 | measured |" in md and (out / "report.html").exists()
    rows = json.loads((out / "report.json").read_text())
    assert len(rows) >= 4 and {r["length"] for r in rows} == {1.0, 10.0}
    assert all(r["status"] == "ok" and r["funnel_held"] for r in rows if r["mode"] == "oracle")
    assert all(r["funnel_held"] for r in rows if r["status"].startswith("ok"))
    for r in rows:
        if r["status"].startswith("ok"):
            assert r["figures"] and all((out / r["dir"] / f).exists() for f in r["figures"])


def test_sweep_on_a_dask_cluster_by_address(tmp_path, capsys):
    distributed = pytest.importorskip("dask.distributed")
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY.replace("T = 2.0", "T = 0.3"))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        rc, text, _ = run(["sweep", str(cfg), "--set", "torque.value=-1,-2", "--out", str(tmp_path / "d"),
                           "--dask", cluster.scheduler_address, "--no-progress"], capsys)
    assert rc == 0 and "2 cases" in text and "2 computed now" in text
    with open(tmp_path / "d" / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted(float(r["torque.value"]) for r in rows) == [-2.0, -1.0]


def test_commands_end_with_where_they_wrote_what(tmp_path, capsys):
    """issue 15: the closing line names the directory and the files written there."""
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY)
    out = tmp_path / "sim"
    rc, text, _ = run(["simulate", str(cfg), "--out", str(out)], capsys)
    last = text.strip().splitlines()[-1]
    assert rc == 0 and last.startswith(f"wrote {out}: ")
    for f in ("result.npz", "timeseries.csv", "summary.json", "simulation.png"):
        assert f in last and (out / f).exists()


def test_a_misspelt_subcommand_gets_the_nearest_one(capsys):
    rc, _, err = run(["reprodce", "paper", "--out", "x"], capsys)
    assert rc == 2 and "invalid choice: 'reprodce'" in err and err.rstrip().endswith("did you mean 'reproduce'?")
    rc, _, err = run(["zzz"], capsys)
    assert rc == 2 and "invalid choice: 'zzz' (the subcommands are reproduce, simulate" in err


def test_positional_names_say_what_they_are(capsys):
    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    text = capsys.readouterr().out
    assert "CASE" in text and "the case to reproduce" in text and " what " not in text
