"""The O(N) banded resolvent of ``monotone.banded`` (issue 13): figures, not a test.

1. ``monotone`` resolvent, two-block skew tridiagonal D + Coulomb Nemytskii on one block
   (``bench_resolvent.drill_like``: staggered grid, random G, ρ, λ = 0.5/N, x ~ N(0, 1)), n ≈ 1e5:
   ms per solve (median of repeats), the inclusion residual ‖x − y − λDy − λb‖_X/‖x‖_X with b
   the point of B(y) (``B.image``, the laws' bounds) nearest to (x − y)/λ − Dy, and the ratio
   to today's general path ``resolve_sum(D + B, x, λ, method=...)`` (Douglas–Rachford + polish
   and clarabel + polish) in the same run.
2. The distributed-Coulomb benchmark string (drill/bench.py ``per_step``: ℓ = ρ = G = J = Γ = 1,
   bit Coulomb(0.5, 0.1), Coulomb(0.2) at every node, v0 = cos 6πξ, y0 = 1, u = −min(t, 1),
   implicit Euler, Δt = 1e-3) over ``--steps`` steps at ``--cells`` cells, every implicit step
   solved by :class:`monotone.banded.BandedInclusion` (the stepper's eliminated problem
   H v + h W F(v) ∋ r in the nodal velocities, built here from the grid): CPU per cell-step
   against drill's friction-free loop (``drill.simulate`` without distributed friction, its
   ``loop_cpu_s``) on the same grid, the most expensive step over the median step, fallback
   steps, Newton iterations per step (median, max), the discrete energy inequality at every
   step, and agreement with the clarabel path (``Stepper(solver="clarabel")``) on a coarser copy.

Prints a JSON dict (keys ``banded_resolvent_1e5_ms``, ``banded_resolvent_ratio_vs_general``,
``distributed_coulomb_long_steps``, ``distributed_coulomb_long_ratio``,
``distributed_coulomb_max_over_median``, ``distributed_coulomb_fallback_steps``, and more).
Run: python benchmarks/bench_banded.py [--n 100000] [--cells 100000] [--steps 2000]
         [--coarse-cells 200] [--repeats 7] [--skip-general]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, ".."))

from monotone.banded import BandedInclusion, BandedResolvent  # noqa: E402
from monotone.resolvent import resolve_sum  # noqa: E402

from drill.bench.resolvent_solves import drill_like  # noqa: E402


def inclusion_residual(X, D, B, x, y, lam) -> float:
    v = (x - y) / lam - D.matrix @ y
    b = B.image(y).project(v)                  # the point of B(y) nearest to v (laws' bounds)
    r = x - y - lam * (D.matrix @ y) - lam * b
    return float(np.sqrt(X.inner(r, r)) / np.sqrt(X.inner(x, x)))


def resolvent_figure(n: int, repeats: int, general: bool, rng) -> dict:
    N = max(2, (n - 1) // 2)
    X, D, B = drill_like(N, rng)
    lam = 0.5 / N
    xs = [rng.standard_normal(X.dim) for _ in range(repeats)]
    t0 = time.perf_counter()
    br = BandedResolvent(D, B, lam)
    build = time.perf_counter() - t0
    ts, its, resid = [], [], []
    for x in xs:
        t0 = time.perf_counter()
        r = br.solve(x)
        ts.append(time.perf_counter() - t0)
        its.append(r.iterations)
        resid.append(inclusion_residual(X, D, B, x, r.value, lam))
    out = {"n": X.dim, "banded_ms": 1e3 * float(np.median(ts)), "banded_build_s": build,
           "banded_iterations": [int(min(its)), int(max(its))], "banded_inclusion_residual_rel": max(resid),
           "banded_exact": bool(r.exact)}
    if general:
        S = D + B
        x = xs[0]
        yb = br.solve(x).value
        for meth in ("splitting", "clarabel"):
            t0 = time.perf_counter()
            g = resolve_sum(S, x, lam, method=meth)
            el = time.perf_counter() - t0
            d = g.value - yb
            out[f"general_{meth}_s"] = el
            out[f"general_{meth}_method"] = g.method
            out[f"general_{meth}_max_diff"] = float(np.sqrt(X.inner(d, d)))
        best = min(out["general_splitting_s"], out["general_clarabel_s"])
        out["ratio_vs_general"] = out["banded_ms"] * 1e-3 / best
    return out


def benchmark_string(dist: bool):
    from drill.model.friction import Coulomb
    from drill.model.drill_string import DrillString

    return DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1),
                       distributed_friction=Coulomb(0.2) if dist else None,
                       initial_velocity=lambda x: np.cos(6 * np.pi * x), initial_bit_velocity=1.0)


def run_string(cells: int, steps: int, h: float = 1e-3, record_v: bool = False) -> dict:
    """The distributed-Coulomb string, every step by BandedInclusion (module docstring, 2.)."""
    from drill.bench.harness import openloop_torque
    from drill.numerics.grid import StaggeredGrid

    g = StaggeredGrid(benchmark_string(True), cells)
    N = g.N
    w = g.G_c / g.dxi
    mass = np.concatenate([g.rho_n * g.dual, [g.J / g.Gamma]])
    diag = mass.copy()
    diag[:-1] += h * h * w
    diag[1:] += h * h * w
    off = -h * h * w
    W = np.concatenate([g.dual, [1.0 / g.Gamma]])
    inc = BandedInclusion([diag, off], list(g.fd_laws) + [g.bit_friction], W, h)
    x = g.initial_state()
    tau, v = x[:N].copy(), g.velocities(x)
    E = g.energy(x)
    cpu, its, fallbacks, energy_gap, stuck, vs = [], [], 0, [], [], []
    r = np.empty(N + 1)
    for k in range(1, steps + 1):
        c0 = time.process_time()
        u = openloop_torque(k * h)
        sig = g.G_c * tau
        np.multiply(mass, v, out=r)
        r[0] += h * sig[0]
        r[1:N] -= h * (sig[:-1] - sig[1:])
        r[N] -= h * sig[N - 1]
        r[0] -= h * u
        res = inc.solve(r, y0=v)
        vn = res.value
        tau = tau + h * (vn[1:] - vn[:-1]) / g.dxi
        cpu.append(time.process_time() - c0)
        its.append(res.iterations)
        fallbacks += int(res.info["fallbacks"] > 0)
        f = res.info["selection"]
        xn = np.concatenate([tau, g.rho_n * vn[:-1], [g.J * vn[N]]])
        En = g.energy(xn)
        supplied = -h * u * vn[0]
        dissipated = h * (float(np.dot(g.dual * vn[:N], f[:N])) + vn[N] * f[N] / g.Gamma)
        # implicit Euler: E_k − E_{k−1} = supplied − dissipated − ½‖x_k − x_{k−1}‖² <= supplied − dissipated
        energy_gap.append((En - E - supplied + dissipated) / max(E, 1e-300))
        E, v = En, vn
        stuck.append(int(np.sum(vn[:N] == 0.0)))
        if record_v:
            vs.append(vn.copy())
    cpu = np.array(cpu)
    out = {"cells": cells, "steps": steps, "cpu_s": float(cpu.sum()),
           "ns_per_cell_step": 1e9 * float(cpu.sum()) / (cells * steps),
           "max_step_s": float(cpu.max()), "median_step_s": float(np.median(cpu)),
           "max_over_median": float(cpu.max() / np.median(cpu)), "worst_step": int(np.argmax(cpu)) + 1,
           "iterations_median": float(np.median(its)), "iterations_max": int(max(its)),
           "fallback_steps": fallbacks, "energy_gap_max_rel": float(max(energy_gap)),
           "stuck_nodes_min_max": [min(stuck), max(stuck)],
           "steps_where_stuck_set_changes": int(np.sum(np.diff(stuck) != 0))}
    if record_v:
        out["_v"] = vs
    return out


def friction_free_ns(cells: int, steps: int, h: float = 1e-3) -> float:
    import drill
    from drill.bench.harness import openloop_torque

    r = drill.simulate(benchmark_string(False), torque=openloop_torque, T=steps * h, dt=h, cells=cells,
                       scheme="euler", solver="fast")
    return 1e9 * float(r.params["loop_cpu_s"]) / (cells * (r.t.size - 1))


def clarabel_agreement(cells: int, steps: int, h: float = 1e-3) -> float:
    from drill.bench.harness import openloop_torque
    from drill.numerics.grid import StaggeredGrid
    from drill.numerics.stepper import Stepper

    ours = run_string(cells, steps, h, record_v=True)["_v"]
    st = Stepper(StaggeredGrid(benchmark_string(True), cells), scheme="euler", solver="clarabel")
    s = st.initial_state(u0=openloop_torque(0.0))
    worst = 0.0
    for k in range(1, steps + 1):
        s = st.step(s, k * h, openloop_torque(k * h))
        worst = max(worst, float(np.max(np.abs(s.v - ours[k - 1]))))
    return worst


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--cells", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--coarse-cells", type=int, default=200)
    ap.add_argument("--skip-general", action="store_true", help="do not time today's general path")
    a = ap.parse_args(argv)
    rng = np.random.default_rng(2026)
    res = resolvent_figure(a.n, a.repeats, not a.skip_general, rng)
    print("resolvent:", json.dumps(res), file=sys.stderr, flush=True)
    long = run_string(a.cells, a.steps)
    print("long run:", json.dumps(long), file=sys.stderr, flush=True)
    ff = friction_free_ns(a.cells, a.steps)
    agree = clarabel_agreement(a.coarse_cells, a.steps)
    out = {
        "banded_resolvent_1e5_ms": res["banded_ms"],
        "banded_resolvent_n": res["n"],
        "banded_resolvent_inclusion_residual_rel": res["banded_inclusion_residual_rel"],
        "banded_resolvent_iterations": res["banded_iterations"],
        "banded_resolvent_ratio_vs_general": res.get("ratio_vs_general"),
        "general_splitting_s": res.get("general_splitting_s"), "general_clarabel_s": res.get("general_clarabel_s"),
        "general_max_diff": max(res.get("general_splitting_max_diff", 0.0), res.get("general_clarabel_max_diff", 0.0)),
        "distributed_coulomb_long_steps": long["steps"],
        "distributed_coulomb_long_cells": long["cells"],
        "distributed_coulomb_ns_per_cell_step": long["ns_per_cell_step"],
        "friction_free_ns_per_cell_step": ff,
        "distributed_coulomb_long_ratio": long["ns_per_cell_step"] / ff,
        "distributed_coulomb_max_over_median": long["max_over_median"],
        "distributed_coulomb_worst_step": long["worst_step"],
        "distributed_coulomb_fallback_steps": long["fallback_steps"],
        "distributed_coulomb_newton_median": long["iterations_median"],
        "distributed_coulomb_newton_max": long["iterations_max"],
        "distributed_coulomb_energy_gap_max_rel": long["energy_gap_max_rel"],
        "distributed_coulomb_stuck_nodes_min_max": long["stuck_nodes_min_max"],
        "distributed_coulomb_stuck_set_changes": long["steps_where_stuck_set_changes"],
        "coarse_cells": a.coarse_cells,
        "coarse_max_dv_vs_clarabel": agree,
    }
    print(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
