"""Layered exact transport against the staggered PDE plant on the field-scale pipe + collars string.

Case: experiments/configs/field_scale_open_loop.toml (1800 m of 5" drill pipe + 200 m of 6.5"
collars, Coulomb bit 5 kN m + 300 N m s), with a set-valued distributed friction
F_d = 0.5 Sgn + 0.02·I [N m/m], top torque ramped to −8 kN m in 1 s, T = 6 ω (ω = 0.63 s).
The wave speed is the same in both sections and τ_pipe = 9 τ_collars, so dt = ω/(10 q) is
commensurate (no length rounding).  The PDE plant runs two ladders: the matching grid
(cells = 10 q, dt = Δξ/c) and a time-refined one (cells = 2.5 q, dt = Δξ/(4c)), because its
error is dominated by implicit Euler in time; its figure is the cheaper of the two.

Reference: Richardson extrapolation of the layered solver, y_R = 2 y(q_max) − y(q_max/2) on the
q_max/2 grid; its own error is estimated by the change against the next coarser pair.
Measured per run: CPU time (process time of the whole call, setup included; median of
``--repeats`` runs) and sup_t |y − y_R| over each run's own time grid (the grids nest).  Reported: the CPU at which each method reaches
1 % of max|y| (log-log interpolation between the bracketing ladder points) and their ratio.

The funnel loop on the same string is figure 6 of ``drill bench`` (drill/bench/layered_funnel.py,
``solver="layered"`` against ``solver="pde"`` in drill.control.closed_loop).

Usage:  python benchmarks/bench_layered.py [--quick] [--repeats 3]
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import drill  # noqa: E402
from drill.bench.timing import timed  # noqa: E402
from drill.numerics import layered  # noqa: E402
from drill.model.friction import Coulomb  # noqa: E402
from drill.studies.config import load_config  # noqa: E402
from drill.studies.fieldscale import FIELD_CONFIG  # noqa: E402


def field_string():
    base = load_config(FIELD_CONFIG).build_model()
    return drill.DrillString.from_sections(list(base.sections), bit_inertia=base.bit_inertia, Gamma=base.Gamma,
                                           bit_friction=base.bit_friction,
                                           distributed_friction=Coulomb(level=0.5, viscous=0.02))


def torque(t):
    return -8000.0 * min(t, 1.0)


def cpu_at(errs, cpus, target):
    """CPU at which the error reaches ``target``: log-log interpolation on the ladder."""
    for i in range(1, len(errs)):
        if errs[i - 1] > target >= errs[i]:
            th = math.log(errs[i - 1] / target) / math.log(errs[i - 1] / errs[i])
            return math.exp(math.log(cpus[i - 1]) + th * math.log(cpus[i] / cpus[i - 1]))
        if i == 1 and errs[0] <= target:
            return float("nan")    # below target already on the coarsest run: not bracketed
    return float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    m = field_string()
    om = float(sum(s.length / math.sqrt(s.shear_modulus / s.density) for s in m.sections))
    T = 6.0 * om
    qmax = 160 if a.quick else 640
    lay_q = [1, 2, 5, 10, 20, 40] if a.quick else [1, 2, 5, 10, 20, 40, 80]
    pde_q = [5, 10, 20, 40] if a.quick else [5, 10, 20, 40, 80, 160]
    pde4_q = [8, 16, 32, 64] if a.quick else [8, 16, 32, 64, 128, 256]
    t0 = time.perf_counter()
    fine = {q: layered.simulate(m, torque, T=T, dt=T / (60 * q)) for q in (qmax // 4, qmax // 2, qmax)}
    R = 2.0 * fine[qmax].y[::2] - fine[qmax // 2].y                  # on the qmax/2 grid
    R_prev = 2.0 * fine[qmax // 2].y[::2] - fine[qmax // 4].y         # on the qmax/4 grid
    ref_err = float(np.max(np.abs(R[::2] - R_prev)))
    ymax = float(np.max(np.abs(R)))
    target = 0.01 * ymax
    print(f"field scale, pipe + collars, F_d = 0.5 Sgn + 0.02 I: ω = {om:.4f} s, T = {T:.3f} s, "
          f"max|y| = {ymax:.4f} rad/s, 1% = {target:.4f}")
    print(f"reference: layered Richardson (q = {qmax}, {qmax // 2}: {10 * qmax} cells), estimated error "
          f"{ref_err:.2e}  ({time.perf_counter() - t0:.1f} s)")
    rows = []
    for name, qs in (("layered", lay_q), ("pde", pde_q), ("pde/4", pde4_q)):
        errs, cpus = [], []
        for q in qs:
            dt = T / (60 * q)
            if name == "layered":
                r, tm = timed(lambda: layered.simulate(m, torque, T=T, dt=dt), math.inf, a.repeats)
                cells = sum(r.params["cells"])
            else:
                cells = 10 * q if name == "pde" else (10 * q) // 4
                r, tm = timed(lambda: drill.simulate(m, torque, T=T, dt=dt, cells=cells), math.inf, a.repeats)
            err = float(np.max(np.abs(r.y - R[::(qmax // 2) // q]))) if (qmax // 2) % q == 0 else \
                float(np.max(np.abs(r.y - np.interp(r.t, fine[qmax // 2].t, R))))
            errs.append(err)
            cpus.append(tm.cpu)
            rows.append((name, cells, 60 * q, err, err / ymax, tm.cpu))
            print(f"  {name:8s} cells {cells:5d}  steps {60 * q:6d}  sup|y − y_R| = {err:.3e} "
                  f"({100 * err / ymax:6.2f} %)  CPU {tm.cpu:8.4f} s")
        o = np.log2(np.array(errs[:-1]) / np.array(errs[1:])) / np.log2(np.array(qs[1:]) / np.array(qs[:-1]))
        print(f"  {name}: observed orders {np.round(o, 2).tolist()}")
        rows.append((name, "cpu_at_1%", cpu_at(errs, cpus, target)))
    c_lay = [r for r in rows if r[0] == "layered" and r[1] == "cpu_at_1%"][0][2]
    c_pde = float(np.nanmin([r[2] for r in rows if r[0].startswith("pde") and r[1] == "cpu_at_1%"]))
    print(f"CPU to reach 1% of max|y| (median of {a.repeats}): layered {c_lay:.4f} s, PDE plant {c_pde:.4f} s, "
          f"ratio PDE/layered = {c_pde / c_lay:.1f}x (target >= 10x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
