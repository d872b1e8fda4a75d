"""Open-loop benchmark: the toolkit against its peers, measured in one run.

Case (DESIGN.md, "Measured peers"): paper (1.1) with ℓ = ρ = G = J = Γ = 1, F_d = 0, Coulomb bit
F_e = 0.5 Sgn + 0.1·I, top torque u(t) = −min(t, 1), T = 10.

Reference: the toolkit's exact characteristics solver (``drill.characteristics``, midpoint,
dt = 1e−4; its own error is estimated against dt = 5e−5 and printed), falling back to the
self-contained ``peers.delay_reference`` if the toolkit is not importable.

Measured, for each method: wall time (best of up to 3 runs when a run is short), time per step,
sup_t |y − y_ref| over the method's own output times and |y(T) − y_ref(T)|:

* toolkit PDE solver ``drill.simulate`` (staggered grid, dt = Δξ/c): fast O(N) path with
  implicit Euler and θ = 1/2, and the clarabel path at a few step counts;
* toolkit characteristics solver at several dt;
* the paper's own method (``peers.paper_mol``: MOL + ghost point + RK23, regularised Coulomb);
* Siconos (``peers.siconos_peer``: same staggered semi-discretisation, Euler–Moreau + relay).

Ratios: for each peer run, the fastest toolkit run with equal or better sup error, and
time(ours)/time(peer); against Siconos also per step at the *same* grid and dt.

Usage:  python benchmarks/bench_open_loop.py [--quick]     (writes benchmarks/results/open_loop.csv)
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, Row, errors, print_table, timed, write_csv  # noqa: E402
from peers.cases import OpenLoopCase  # noqa: E402
from peers.delay_reference import delay_reference  # noqa: E402
from peers.paper_mol import simulate_open_loop  # noqa: E402
from peers.siconos_peer import SiconosUnavailable, run_siconos, siconos_available  # noqa: E402

CASE = OpenLoopCase()


def torque(t):
    return -min(float(t), 1.0)


def _model():
    import drill
    from drill.friction import Coulomb
    c = CASE
    return drill.DrillString(c.length, c.density, c.shear_modulus, c.bit_inertia, c.Gamma,
                             Coulomb(c.mu, c.viscous))


def reference():
    """(t, y, description) of the fine reference."""
    try:
        from drill import characteristics
        m = _model()
        r = characteristics.simulate(m, torque=torque, T=CASE.T, dt=1e-4)
        r2 = characteristics.simulate(m, torque=torque, T=CASE.T, dt=5e-5)
        est = float(np.max(np.abs(np.interp(r.t, r2.t, r2.y) - r.y)))
        return np.asarray(r.t), np.asarray(r.y), (f"drill.characteristics midpoint dt=1e-4 "
                                                  f"(|diff to dt=5e-5| <= {est:.1e})")
    except Exception as exc:  # toolkit missing or broken: the self-contained reference
        t, y, _ = delay_reference(CASE, steps_per_omega=80000)
        return t, y, (f"peers.delay_reference (implicit Euler, h = ω/80000); drill.characteristics "
                      f"unusable: {type(exc).__name__}: {exc}")


def _row(method, variant, resolution, dt, steps, wall, t, y, ref, note="", completed=True):
    sup, errT = errors(t, y, ref[0], ref[1], CASE.T)
    return Row(method, variant, resolution, dt, steps, wall, 1e6 * wall / max(steps, 1),
               sup, errT, completed, note)


def bench_toolkit_pde(ref, quick):
    rows = []
    try:
        import drill
        simulate = drill.simulate
        m = _model()
    except Exception as exc:
        return [Row("toolkit PDE", "-", "-", note=f"unavailable: {exc}", completed=False)]
    cells_list = (50, 100, 200) if quick else (50, 100, 200, 400, 800)
    configs = [("fast", "euler"), ("fast", "theta")]
    for solver, scheme in configs:
        for cells in cells_list:
            dt = CASE.length / (CASE.c * cells)
            try:
                r, wall = timed(lambda: simulate(m, torque=torque, T=CASE.T, dt=dt, cells=cells,
                                                 scheme=scheme, solver=solver))
            except Exception as exc:  # report, don't hide
                rows.append(Row("toolkit PDE", f"{solver}/{scheme}", f"{cells} cells", dt,
                                note=f"failed: {type(exc).__name__}: {exc}", completed=False))
                continue
            rows.append(_row("toolkit PDE", f"{solver}/{scheme}", f"{cells} cells", dt,
                             len(r.t) - 1, wall, r.t, r.y, ref))
    clar = ((50, 0.02),) if quick else ((50, 0.02), (100, 0.01), (200, 0.005))
    for cells, dt in clar:
        try:
            r, wall = timed(lambda: simulate(m, torque=torque, T=CASE.T, dt=dt, cells=cells,
                                             scheme="euler", solver="clarabel"), max_repeat=1)
        except Exception as exc:
            rows.append(Row("toolkit PDE", "clarabel/euler", f"{cells} cells", dt,
                            note=f"failed: {type(exc).__name__}: {exc}", completed=False))
            continue
        rows.append(_row("toolkit PDE", "clarabel/euler", f"{cells} cells", dt, len(r.t) - 1,
                         wall, r.t, r.y, ref))
    return rows


def bench_characteristics(ref, quick):
    try:
        from drill import characteristics
        m = _model()
    except Exception as exc:
        return [Row("toolkit chars", "-", "-", note=f"unavailable: {exc}", completed=False)]
    rows = []
    for scheme in ("midpoint", "euler"):
        for dt in ((1e-2, 1e-3) if quick else (1e-2, 1e-3, 5e-4)):
            try:
                r, wall = timed(lambda: characteristics.simulate(m, torque=torque, T=CASE.T,
                                                                 dt=dt, scheme=scheme))
            except Exception as exc:
                rows.append(Row("toolkit chars", scheme, f"{round(CASE.T / dt)} steps", dt,
                                note=f"failed: {type(exc).__name__}: {exc}", completed=False))
                continue
            rows.append(_row("toolkit chars", scheme, f"{round(CASE.T / dt)} steps", dt,
                             len(r.t) - 1, wall, r.t, r.y, ref))
    return rows


def bench_paper_mol(ref, quick, cap):
    rows = []
    for N in ((51, 101, 201) if quick else (51, 101, 201, 401)):
        r, wall = timed(lambda: simulate_open_loop(N, CASE, max_wall=cap))
        rows.append(_row("paper MOL (RK23)", "eps=1e-3, rtol=1e-3", f"N={N}", float("nan"),
                         r.steps, wall, r.t, r.y, ref, note="" if r.completed else r.message,
                         completed=r.completed))
    return rows


def bench_siconos(ref, quick):
    ok, why = siconos_available()
    if not ok:
        print(f"  Siconos skipped: {why}")
        return [Row("Siconos", "-", "-", note=f"skipped: {why}", completed=False)]
    rows = []
    for cells, dt in (((100, 0.01),) if quick else ((100, 0.01), (200, 0.005))):
        try:
            r = run_siconos(cells, dt, CASE)
        except SiconosUnavailable as exc:
            rows.append(Row("Siconos", "EulerMoreau+Relay", f"{cells} cells", dt,
                            note=f"failed: {exc}", completed=False))
            continue
        rows.append(_row("Siconos", f"EulerMoreau+Relay {r.info.get('version', '')}",
                         f"{cells} cells", dt, r.steps, r.wall_time, r.t, r.y, ref,
                         note=f"setup {r.setup_time:.3f} s (dense)"))
    return rows


def ratios(rows):
    """Lines: for each peer row, the fastest toolkit row at equal or better sup error."""
    ours = [r for r in rows if r.method.startswith("toolkit") and r.completed
            and np.isfinite(r.err_sup)]
    lines = []
    for p in rows:
        if p.method.startswith("toolkit") or not p.completed or not np.isfinite(p.err_sup):
            continue
        better = [o for o in ours if o.err_sup <= p.err_sup]
        if not better:
            lines.append(f"  {p.method} {p.resolution}: no toolkit run reached its error {p.err_sup:.2e}")
            continue
        for label, pool in (("any", better),
                            ("PDE", [o for o in better if o.method == "toolkit PDE"])):
            if not pool:
                continue
            best = min(pool, key=lambda o: o.wall_s)
            lines.append(f"  vs {p.method} {p.resolution} (err {p.err_sup:.2e}, {p.wall_s:.3g} s) "
                         f"- fastest toolkit {label} run at <= error: {best.method} {best.variant} "
                         f"{best.resolution} (err {best.err_sup:.2e}, {best.wall_s:.3g} s): "
                         f"time ours/peer = {best.wall_s / p.wall_s:.3g}")
        if p.method == "Siconos":
            same = [o for o in ours if o.method == "toolkit PDE" and o.variant == "fast/euler"
                    and o.resolution == p.resolution and np.isclose(o.dt, p.dt)]
            for o in same:
                lines.append(f"    same grid and dt ({p.resolution}, dt={p.dt:g}): per step "
                             f"ours {o.per_step_us:.3g} us vs Siconos {p.per_step_us:.4g} us "
                             f"(ours/peer = {o.per_step_us / p.per_step_us:.3g}); "
                             f"errors {o.err_sup:.3e} vs {p.err_sup:.3e}")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer resolutions")
    ap.add_argument("--cap", type=float, default=30.0, help="wall-clock cap per MOL run [s]")
    ap.add_argument("--out", type=Path, default=RESULTS / "open_loop.csv")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    print("open-loop benchmark: ℓ=1, ρ=G=J=Γ=1, F_e = 0.5 Sgn + 0.1 I, u = −min(t,1), T = 10")
    tr, yr, desc = reference()
    ref = (tr, yr)
    print(f"reference: {desc}")
    rows = []
    rows += bench_toolkit_pde(ref, args.quick)
    rows += bench_characteristics(ref, args.quick)
    rows += bench_paper_mol(ref, args.quick, args.cap)
    rows += bench_siconos(ref, args.quick)
    print_table(rows, "results (wall = best of up to 3 runs for short runs; errors in bit velocity y)")
    print("\nratios (time ours/peer < 1: the toolkit is faster at equal or better accuracy)")
    for line in ratios(rows):
        print(line)
    write_csv(rows, args.out)
    print(f"\nwrote {args.out}  ({time.perf_counter() - t0:.1f} s)")
    return rows


if __name__ == "__main__":
    main()
