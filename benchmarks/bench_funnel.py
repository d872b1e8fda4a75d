"""Funnel benchmark: the paper's §5 closed loop, ℓ = 1, T = 10 (Table 1), toolkit vs the paper's
own method (``peers.paper_mol.simulate_funnel``: MOL + ghost point + RK23 + interpolated history
buffer, explicit controller), each peer run under a wall-clock cap.

Toolkit: ``drill.simulate(model, controller=ctrl, **cfg)`` with ``drill.presets.paper(1.0)``
(staggered grid, implicit Euler, implicit barrier update), at the preset resolution and finer,
plus the explicit controller update for comparison.

There is no exact solution (F_d = 0.3 arctan ≠ 0).  The reference is the Richardson extrapolation
2 y_f − y_c of the two finest toolkit runs of the ladder (cells, dt) = (50, ω/500), (100, ω/1000),
(200, ω/2000) (``--quick``: (25, ω/250), (50, ω/500)) (both discretisations are first order in Δξ ∝ Δt); its agreement with the finest
tight-tolerance MOL run (an independent discretisation) is printed as a check.
Per run: wall time, steps, y(T), max |e| over the run (Theorem 4.1 (iii): must stay < 1),
sup |y − y_ref| on the run's output times, |y(T) − y_ref(T)|.

Usage:  python benchmarks/bench_funnel.py [--quick] [--cap SECONDS]   (writes results/funnel.csv)
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, Row, errors, print_table, timed, write_csv  # noqa: E402
from peers.cases import FunnelCase  # noqa: E402
from peers.paper_mol import simulate_funnel  # noqa: E402

CASE = FunnelCase()
NOTES: set[str] = set()


def _toolkit_run(cells, dt, update="implicit"):
    """One toolkit closed-loop run; returns (result, wall, note)."""
    import drill
    from drill import presets

    model, ctrl, cfg = presets.paper(1.0)
    if update != "implicit":
        from drill.funnel import FunnelController
        ctrl = FunnelController(psi=ctrl.psi, yref=5.0, k=1.0, alpha=1.0, beta=1.0, v_hat=1.0,
                                mode="oracle", gains="paper", shaping_time=0.5, bump="paper",
                                update=update)
    cfg = dict(cfg, cells=cells, dt=dt)
    note = ""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Theorem 4.1 warning: the paper's bit law is not monotone
        try:
            r, wall = timed(lambda: drill.simulate(model, controller=ctrl, **cfg), max_repeat=1)
        except ValueError as exc:
            if "solver" not in str(exc):
                raise
            NOTES.add(f"drill.simulate(model, controller=ctrl, **cfg) raised ValueError({exc!s}); "
                      "the runs used drill.closed_loop.simulate_closed_loop(model, ctrl, **cfg)")
            note = "via closed_loop"
            from drill.closed_loop import simulate_closed_loop
            r, wall = timed(lambda: simulate_closed_loop(model, ctrl, **cfg), max_repeat=1)
    return r, wall, note


def bench_toolkit(quick):
    runs = [(50, 1 / 100)]  # the preset
    runs += [(25, 1 / 250), (50, 1 / 500)] if quick else [(50, 1 / 500), (100, 1 / 1000),
                                                          (200, 1 / 2000)]
    out = []
    for cells, dt in runs:
        try:
            r, wall, note = _toolkit_run(cells, dt)
        except Exception as exc:
            out.append((Row("toolkit PDE", "implicit FC", f"{cells} cells", dt,
                            note=f"failed: {type(exc).__name__}: {exc}", completed=False), None))
            continue
        row = Row("toolkit PDE", "implicit FC", f"{cells} cells", dt, len(r.t) - 1, wall,
                  1e6 * wall / (len(r.t) - 1), note=note)
        row.extra = {"y_T": float(r.y[-1]), "max_e": float(np.max(np.abs(r.e)))}
        out.append((row, r))
    for dt in ((1 / 200,) if quick else (1 / 200, 1 / 1000)):
        try:
            r, wall, note = _toolkit_run(50, dt, update="explicit")
            row = Row("toolkit PDE", "explicit FC update", "50 cells", dt, len(r.t) - 1, wall,
                      1e6 * wall / (len(r.t) - 1), note=note)
            row.extra = {"y_T": float(r.y[-1]), "max_e": float(np.max(np.abs(r.e)))}
            out.append((row, r))
        except Exception as exc:  # FunnelViolation is the expected outcome at coarse dt
            out.append((Row("toolkit PDE", "explicit FC update", "50 cells", dt, completed=False,
                            note=f"{type(exc).__name__}: {exc}"), None))
    return out


def bench_mol(quick, cap):
    configs = [dict(N=51, rtol=1e-3, history="steps", label="paper: N=51, rtol=1e-3"),
               dict(N=51, rtol=1e-3, history="calls", label="N=51, naive RHS buffer",
                    stop_on_exit=False)]
    Ns = (51, 101) if quick else (51, 101, 201, 401)
    configs += [dict(N=N, rtol=1e-6, history="steps", label=f"N={N}, rtol=1e-6") for N in Ns]
    out = []
    for c in configs:
        r = simulate_funnel(CASE, N=c["N"], rtol=c["rtol"], atol=c["rtol"] * 1e-3, max_wall=cap,
                            history=c["history"], stop_on_exit=c.get("stop_on_exit", True))
        note = r.message
        if r.left_funnel:
            note += f"; |e| >= 1 first at t = {r.first_exit:.4g}"
        row = Row("paper MOL (RK23)", c["label"], f"N={c['N']}", float("nan"), r.steps,
                  r.wall_s, 1e6 * r.wall_s / max(r.steps, 1), completed=r.completed,
                  note=note)
        row.extra = {"y_T": float(r.y[-1]) if r.completed else float("nan"),
                     "max_e": float(r.max_abs_e), "reached": r.reached}
        out.append((row, r))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--cap", type=float, default=30.0, help="wall-clock cap per MOL run [s]")
    ap.add_argument("--out", type=Path, default=RESULTS / "funnel.csv")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    print("funnel benchmark: paper §5, ℓ = 1, Table 1 (oracle (FC), F_d = 0.3 arctan, paper bit law), T = 10")
    ours = bench_toolkit(args.quick)
    peers = bench_mol(args.quick, args.cap if not args.quick else min(args.cap, 10.0))
    ladder = [(row, r) for row, r in ours if r is not None and row.variant == "implicit FC"
              and row.dt < 1 / 100 + 1e-12 and abs(row.dt * int(row.resolution.split()[0]) - 0.1) < 1e-9]
    ladder.sort(key=lambda p: p[0].steps)
    ref = ref_row = None
    if len(ladder) < 2:
        print("fewer than two toolkit ladder runs succeeded; errors not computed")
    else:
        (crow, rc), (ref_row, rf) = ladder[-2], ladder[-1]
        yR = 2.0 * np.asarray(rf.y) - np.interp(rf.t, rc.t, rc.y)
        ref = type("Ref", (), {"t": np.asarray(rf.t), "y": yR})()
        for row in (crow, ref_row):
            row.note = (row.note + " in reference").strip()
        corr = float(np.max(np.abs(yR - rf.y)))
        print(f"reference: Richardson 2·y({ref_row.resolution}, dt={ref_row.dt:g}) − "
              f"y({crow.resolution}, dt={crow.dt:g}); size of the correction {corr:.2e}, "
              f"y_ref(T) = {yR[-1]:.6f}")
    rows = []
    for row, r in ours + peers:
        if r is not None and ref is not None and row.completed:
            row.err_sup, row.err_T = errors(r.t, r.y, ref.t, ref.y, CASE.T)
        rows.append(row)
        ext = row.extra
        if ext:
            row.note = (f"y(T)={ext.get('y_T', float('nan')):.5g} max|e|={ext.get('max_e', float('nan')):.4g} "
                        + row.note).strip()
    print_table(rows, "results (errors of bit velocity y against the reference)")
    if ref is not None:
        fine = [(row, r) for row, r in peers if row.completed and "rtol=1e-6" in row.variant]
        if fine:
            frow, fr = fine[-1]
            sup, errT = errors(fr.t, fr.y, ref.t, ref.y, CASE.T)
            print(f"\ncross-check: finest MOL ({frow.resolution}, rtol 1e-6) vs toolkit reference: "
                  f"sup |Δy| = {sup:.2e}, |Δy(T)| = {errT:.2e} (two independent discretisations)")
        print("\nratios (time ours/peer at equal or better error vs the reference)")
        cand = [row for row in rows if row.method == "toolkit PDE" and row.completed
                and row.variant == "implicit FC" and np.isfinite(row.err_sup)]
        for p in rows:
            if p.method.startswith("toolkit") or not p.completed or not np.isfinite(p.err_sup):
                if not p.method.startswith("toolkit") and not p.completed:
                    print(f"  {p.method} {p.variant}: did not complete ({p.note})")
                continue
            better = [c for c in cand if c.err_sup <= p.err_sup]
            if not better:
                print(f"  {p.method} {p.variant} (err {p.err_sup:.2e}, {p.wall_s:.3g} s): "
                      "no non-reference toolkit run at equal or better error")
                continue
            best = min(better, key=lambda c: c.wall_s)
            print(f"  {p.method} {p.variant} (err {p.err_sup:.2e}, {p.wall_s:.3g} s) vs toolkit "
                  f"{best.resolution} dt={best.dt:g} (err {best.err_sup:.2e}, {best.wall_s:.3g} s): "
                  f"time ours/peer = {best.wall_s / p.wall_s:.3g}")
    for n in sorted(NOTES):
        print(f"\nnote: {n}")
    write_csv(rows, args.out)
    print(f"\nwrote {args.out}  ({time.perf_counter() - t0:.1f} s)")
    return rows


if __name__ == "__main__":
    main()
