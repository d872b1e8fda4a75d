"""The figures of issue 13 in ``drill bench`` (section "banded"): monotone's O(N) banded resolvent
and the long distributed-Coulomb run through drill's stepper (which solves its implicit step by
:class:`monotone.banded.BandedInclusion`).

1. ``banded_resolvent_1e5_ms``: ``monotone.twoblock.BandedResolvent`` of a two-block skew
   tridiagonal D + Coulomb Nemytskii on one block (:func:`drill.bench.resolvent_solves.drill_like`,
   λ = 0.5/N, x ~ N(0, 1)), ms per solve (median), its inclusion residual
   ‖x − y − λDy − λb‖_X/‖x‖_X (b the point of B(y) nearest to (x − y)/λ − Dy), and
   ``banded_resolvent_ratio_vs_general``: banded time / the faster of today's general paths
   (``resolve_sum(method="splitting" | "clarabel")``) in the same run.
2. The distributed-Coulomb benchmark string (ℓ = ρ = G = J = Γ = 1, bit Coulomb(0.5, 0.1),
   Coulomb(0.2) at every node, v0 = cos 6πξ, y0 = 1, u = −min(t, 1), implicit Euler, Δt = 1e-3)
   over ``bd_steps`` steps at ``bd_cells`` cells through drill's compiled loop
   (:meth:`drill.numerics.stepper.Stepper.compile`): CPU per cell-step over the friction-free
   loop on the same grid (``distributed_coulomb_long_ratio``; the two runs advance alternately in
   blocks of :data:`BLOCK` steps), the most expensive step over the
   median (``distributed_coulomb_max_over_median``), fallback steps (the stepper's counted ADMM
   fallback), banded iterations per step (median, max), the discrete energy inequality
   E_k − E_{k−1} <= supplied − dissipated at every step (Proposition 3.1), and the largest
   velocity difference to the clarabel path on a coarser copy (``bd_coarse_cells`` cells, same
   steps).
"""
from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

__all__ = ["BANDED_TARGETS", "banded_figures", "banded_rows"]

#: Targets of issue 13.
BANDED_TARGETS = {"banded_resolvent_1e5_ms": 10.0, "banded_resolvent_residual": 1e-12,
                  "distributed_coulomb_long_steps": 2000, "distributed_coulomb_long_ratio": 5.0,
                  "distributed_coulomb_max_over_median": 20.0, "distributed_coulomb_fallback_steps": 0,
                  "clarabel_agreement": 1e-7}


def _string(dist: bool):
    from drill.model.drill_string import DrillString
    from drill.model.friction import Coulomb

    return DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1),
                       distributed_friction=Coulomb(0.2) if dist else None,
                       initial_velocity=lambda x: np.cos(6 * np.pi * x), initial_bit_velocity=1.0)


def _resolvent(n: int, repeats: int, general: bool) -> dict:
    from monotone.twoblock import BandedResolvent
    from monotone.resolvent import resolve_sum
    from drill.bench.resolvent_solves import drill_like

    rng = np.random.default_rng(2026)
    N = max(2, n // 2)                   # 2N + 1 >= n unknowns (n = 1e5: 100001)
    X, D, B = drill_like(N, rng)
    lam = 0.5 / N
    xs = [rng.standard_normal(X.dim) for _ in range(repeats)]
    br = BandedResolvent(D, B, lam)
    ts, resid, its = [], [], []
    for x in xs:
        t0 = time.perf_counter()
        r = br.solve(x)
        ts.append(time.perf_counter() - t0)
        its.append(r.iterations)
        v = (x - r.value) / lam - D.matrix @ r.value
        b = B.image(r.value).project(v)
        e = x - r.value - lam * (D.matrix @ r.value) - lam * b
        resid.append(float(np.sqrt(X.inner(e, e) / X.inner(x, x))))
    out: dict[str, Any] = {"n": X.dim, "ms": 1e3 * float(np.median(ts)), "residual_rel": max(resid),
                           "iterations": [int(min(its)), int(max(its))], "method": r.method}
    if general:
        x = xs[0]
        yb = br.solve(x).value
        best = np.inf
        for meth in ("splitting", "clarabel"):
            t0 = time.perf_counter()
            g = resolve_sum(D + B, x, lam, method=meth)
            el = time.perf_counter() - t0
            d = g.value - yb
            out[f"general_{meth}_s"] = el
            out[f"general_{meth}_max_diff"] = float(np.sqrt(X.inner(d, d)))
            best = min(best, el)
        out["ratio_vs_general"] = out["ms"] * 1e-3 / best
    return out


class _LoopRun:
    """The benchmark string through drill's compiled loop, advanced in blocks of steps
    (:meth:`advance`), each step timed by process CPU time; :meth:`result` the figures."""

    def __init__(self, dist: bool, cells: int, steps: int, h: float, record: bool = False):
        from drill.bench.cases import openloop_torque
        from drill.numerics.grid import StaggeredGrid
        from drill.numerics.stepper import Stepper

        self.torque, self.cells, self.steps, self.h, self.record = openloop_torque, cells, steps, h, record
        self.st = Stepper(StaggeredGrid(_string(dist), cells), scheme="euler")
        self.loop = self.st.compile(h)
        self.loop.reset(self.st.initial_state(u0=openloop_torque(0.0)))
        self.cpu, self.its, self.gap = np.empty(steps), np.zeros(steps, int), np.empty(steps)
        self.vs: list[np.ndarray] = []
        self.stuck_max = self.stuck_changes = 0
        self.prev, self.E, self.k = -1, self.loop.stored, 0

    def advance(self, k_end: int) -> None:
        loop, h = self.loop, self.h
        for k in range(self.k + 1, min(k_end, self.steps) + 1):
            u = self.torque(k * h)
            c0 = time.process_time()
            loop.step(k * h, u)
            self.cpu[k - 1] = time.process_time() - c0
            self.its[k - 1] = loop.iterations
            # implicit Euler: E_k − E_{k−1} = supplied − dissipated − ½‖x_k − x_{k−1}‖²
            self.gap[k - 1] = (loop.stored - self.E - loop.supplied + loop.dissipated) / max(self.E, 1e-300)
            self.E = loop.stored
            stuck = int(np.count_nonzero(loop.velocities()[:-1] == 0.0))
            self.stuck_changes += stuck != self.prev
            self.stuck_max, self.prev = max(self.stuck_max, stuck), stuck
            if self.record:
                self.vs.append(loop.velocities().copy())
            self.k = k

    def result(self) -> dict:
        cpu, its, loop = self.cpu, self.its, self.loop
        out = {"cells": self.cells, "steps": self.steps, "cpu_s": float(cpu.sum()),
               "ns_per_cell_step": 1e9 * float(cpu.sum()) / (self.cells * self.steps),
               "max_over_median": float(cpu.max() / max(np.median(cpu), 1e-300)), "worst_step": int(np.argmax(cpu)) + 1,
               "iterations_median": float(np.median(its)), "iterations_max": int(its.max()),
               "fallback_steps": int(self.st.newton_counts["fallback_steps"]),
               "energy_gap_max_rel": float(self.gap.max()),
               "stuck_nodes_final": int(np.sum(loop.velocities()[:-1] == 0.0)), "stuck_nodes_max": self.stuck_max,
               "steps_where_stuck_set_size_changes": self.stuck_changes}
        if self.record:
            out["_v"] = self.vs
        return out


BLOCK = 100
"""The friction and the friction-free runs of the ratio advance alternately in blocks of this many
steps (the order swapped every block): a change of the machine's speed during the measurement
(other processes, frequency) then falls on both runs alike, while each block still runs with its
own data in the caches."""


def _ratio_runs(cells: int, steps: int, h: float) -> tuple[dict, dict]:
    """(with distributed Coulomb, friction-free), advanced alternately in blocks (:data:`BLOCK`)."""
    runs = [_LoopRun(True, cells, steps, h), _LoopRun(False, cells, steps, h)]
    for j, k in enumerate(range(BLOCK, steps + BLOCK, BLOCK)):
        for r in (runs if j % 2 == 0 else runs[::-1]):
            r.advance(k)
    return runs[0].result(), runs[1].result()


def _clarabel_agreement(cells: int, steps: int, h: float) -> float:
    from drill.bench.cases import openloop_torque
    from drill.numerics.grid import StaggeredGrid
    from drill.numerics.stepper import Stepper

    run = _LoopRun(True, cells, steps, h, record=True)
    run.advance(steps)
    ours = run.result()["_v"]
    st = Stepper(StaggeredGrid(_string(True), cells), scheme="euler", solver="clarabel")
    s = st.initial_state(u0=openloop_torque(0.0))
    worst = 0.0
    for k in range(1, steps + 1):
        s = st.step(s, k * h, openloop_torque(k * h))
        worst = max(worst, float(np.max(np.abs(s.v - ours[k - 1]))))
    return worst


def banded_figures(cfg: dict, log: Callable[[str], None]) -> dict:
    """The section's measurements at the sizes of ``cfg`` (``bd_n``, ``bd_repeats``,
    ``bd_general``, ``bd_cells``, ``bd_steps``, ``bd_coarse_cells``): the bench.json keys of issue
    13 and the details (module docstring)."""
    h = 1e-3
    log(f"banded resolvent at n = {cfg['bd_n']}")
    res = _resolvent(cfg["bd_n"], cfg["bd_repeats"], cfg["bd_general"])
    log(f"distributed Coulomb: {cfg['bd_steps']} steps at {cfg['bd_cells']} cells")
    long, free = _ratio_runs(cfg["bd_cells"], cfg["bd_steps"], h)
    log(f"clarabel agreement at {cfg['bd_coarse_cells']} cells")
    agree = _clarabel_agreement(cfg["bd_coarse_cells"], cfg["bd_steps"], h)
    return {"banded_resolvent_1e5_ms": res["ms"], "banded_resolvent_ratio_vs_general": res.get("ratio_vs_general"),
            "distributed_coulomb_long_steps": long["steps"],
            "distributed_coulomb_long_ratio": long["ns_per_cell_step"] / free["ns_per_cell_step"],
            "distributed_coulomb_max_over_median": long["max_over_median"],
            "distributed_coulomb_fallback_steps": long["fallback_steps"],
            "banded": {"resolvent": res, "long": long, "friction_free": free, "coarse_cells": cfg["bd_coarse_cells"],
                       "coarse_max_dv_vs_clarabel": agree}}


def banded_rows(d: dict, add) -> None:
    """The figures-table rows of the section (``add(id, name, target, measured, ok)``)."""
    if "banded" not in d:
        return
    T, b = BANDED_TARGETS, d["banded"]
    r, lg = b["resolvent"], b["long"]
    add("13a", f"banded resolvent, two-block skew D + Coulomb, n = {r['n']}", "≤ 10 ms, residual ≤ 1e-12",
        f"{r['ms']:.2f} ms, residual {r['residual_rel']:.1e}"
        + ("" if d.get("banded_resolvent_ratio_vs_general") is None
           else f", {d['banded_resolvent_ratio_vs_general']:.4f} × the general path"),
        r["n"] >= 100_000 and r["ms"] <= T["banded_resolvent_1e5_ms"] and r["residual_rel"] <= T["banded_resolvent_residual"])
    add("13b", f"distributed Coulomb, {lg['steps']} steps at {lg['cells']} cells: CPU per cell-step / friction-free",
        "≤ 5 ×, ≥ 2000 steps", f"{d['distributed_coulomb_long_ratio']:.1f} × (iterations median "
        f"{lg['iterations_median']:g}, max {lg['iterations_max']})",
        lg["steps"] >= T["distributed_coulomb_long_steps"] and lg["cells"] >= 100_000
        and d["distributed_coulomb_long_ratio"] <= T["distributed_coulomb_long_ratio"])
    add("13c", "distributed Coulomb: most expensive step / median step", "≤ 20",
        f"{d['distributed_coulomb_max_over_median']:.1f} (step {lg['worst_step']})",
        d["distributed_coulomb_max_over_median"] <= T["distributed_coulomb_max_over_median"])
    add("13d", "distributed Coulomb: fallback steps; energy inequality; clarabel on a coarser copy",
        "0; every step; ≤ 1e-7",
        f"{lg['fallback_steps']}; max (ΔE − supplied + dissipated)/E = {lg['energy_gap_max_rel']:.1e}; "
        f"max|Δv| = {b['coarse_max_dv_vs_clarabel']:.1e} ({b['coarse_cells']} cells)",
        lg["fallback_steps"] == 0 and lg["energy_gap_max_rel"] <= 1e-12
        and b["coarse_max_dv_vs_clarabel"] <= T["clarabel_agreement"])
