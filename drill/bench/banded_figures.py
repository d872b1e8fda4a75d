"""The figures of issue 13 in ``drill bench`` (section "banded"): monotone's O(N) banded resolvent
and the long distributed-Coulomb run through drill's stepper (which solves its implicit step by
:class:`monotone.solvers.banded.BandedInclusion`).

1. ``banded_resolvent_1e5_ms``: ``monotone.solvers.banded.BandedResolvent`` of a two-block skew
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

__all__ = ["BANDED_TARGETS", "banded_figures", "banded_rows", "stribeck_figures", "stribeck_rows",
           "STRIBECK_TARGETS", "random_twoblock", "stribeck_case_figures", "stribeck_case_rows", "STRIBECK_CASES"]

#: Targets of issue 13.
BANDED_TARGETS = {"banded_resolvent_1e5_ms": 10.0, "banded_resolvent_residual": 1e-12,
                  "distributed_coulomb_long_steps": 2000, "distributed_coulomb_long_ratio": 5.0,
                  "distributed_coulomb_max_over_median": 20.0, "distributed_coulomb_fallback_steps": 0,
                  "clarabel_agreement": 1e-7}


def _string(dist: bool, case: str = "coulomb"):
    """The benchmark string; ``case="stribeck"``: issue 25's Stribeck bit (μ_s 0.6, μ_k 0.35, v_s 0.3,
    viscous 0.02) beside Coulomb 0.3 + 0.005 v at every node; "lineardrop": the LinearDrop bit of the
    same parameters; "vary": the Stribeck bit beside Coulomb levels varying along the string,
    0.3 (0.5 + sin²(πξ)) + 0.005 v (the documented callable form); "si": :func:`_si_string`."""
    from drill.model.drill_string import DrillString
    from drill.model.friction import Coulomb, LinearDrop, Stribeck

    if case == "si":
        return _si_string(dist)
    if case == "stribeck":
        bit, fd = Stribeck(0.6, 0.35, 0.3, 0.02), Coulomb(0.3, 0.005)
    elif case == "lineardrop":
        bit, fd = LinearDrop(0.6, 0.35, 0.3, 0.02), Coulomb(0.3, 0.005)
    elif case == "vary":
        bit = Stribeck(0.6, 0.35, 0.3, 0.02)
        fd = lambda x: Coulomb(0.3 * (0.5 + np.sin(np.pi * x) ** 2), 0.005)
    else:
        bit, fd = Coulomb(0.5, 0.1), Coulomb(0.2)
    return DrillString(1.0, 1.0, 1.0, 1.0, 1.0, bit, distributed_friction=fd if dist else None,
                       initial_velocity=lambda x: np.cos(6 * np.pi * x), initial_bit_velocity=1.0)


SI_TORQUE_NM = 15_000.0
"""The SI string's top torque ramp u(t) = −15 kN m · min(t, 1 s) (:func:`_si_string`)."""


def _si_string(dist: bool):
    """Issue 25's Stribeck case in SI units on Well B's string (:func:`drill.presets.well_b_wellbore`:
    2500 m, pipe and collars, sections ρJ_p, GJ_p; torques in N m, velocities in rad/s): a Stribeck bit
    μ_s 6 kN m, μ_k 3.5 kN m, v_s 1 rad/s, viscous 200 N m s/rad on bottom with the BHA's 375 kg m²,
    Well B's Coulomb side force along the string (its kinetic level, varying with the inclination,
    + 5 N m s/m v), v0 = 4 cos(6πξ/ℓ) rad/s, y0 = 4 rad/s; the top torque :data:`SI_TORQUE_NM`."""
    from drill.model.drill_string import DrillString
    from drill.model.friction import Stribeck
    from drill.presets import well_b_wellbore

    wb = well_b_wellbore()
    bit = Stribeck(6000.0, 3500.0, 1.0, 200.0)
    L = wb.length
    return DrillString.from_sections(wb.sections(), bit_inertia=375.0, Gamma=1.0, bit_friction=bit,
                                     distributed_friction=wb.distributed_friction("coulomb", 5.0) if dist else None,
                                     initial_velocity=lambda x: 4.0 * np.cos(6 * np.pi * x / L),
                                     initial_bit_velocity=4.0)


def _si_torque(t: float) -> float:
    return -SI_TORQUE_NM * min(float(t), 1.0)


def _resolvent(n: int, repeats: int, general: bool) -> dict:
    from monotone.solvers.banded import BandedResolvent
    from monotone.solvers import resolve_sum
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

    def __init__(self, dist: bool, cells: int, steps: int, h: float, record: bool = False, case: str = "coulomb"):
        from drill.bench.cases import openloop_torque
        from drill.numerics.grid import StaggeredGrid
        from drill.numerics.stepper import Stepper

        self.torque = _si_torque if case == "si" else openloop_torque
        self.cells, self.steps, self.h, self.record = cells, steps, h, record
        self.st = Stepper(StaggeredGrid(_string(dist, case), cells), scheme="euler")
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


def _ratio_runs(cells: int, steps: int, h: float, case: str = "coulomb") -> tuple[dict, dict]:
    """(with distributed Coulomb, friction-free), advanced alternately in blocks (:data:`BLOCK`)."""
    runs = [_LoopRun(True, cells, steps, h, case=case), _LoopRun(False, cells, steps, h, case=case)]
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


def random_twoblock(n: int, seed: int):
    """(X, D, B) of issue 25's random two-block problem with n unknowns: X = X1 × X2 with weights
    uniform in [0.5, 2], D = [[0, M12], [M21, 0]] skew in X (M12 bidiagonal with couplings uniform
    in [0.5, 2], M21 = −W2⁻¹M12ᵀW1), B = Zero on X1 × Nemytskii(Coulomb 0.5 + 0.1 v) on X2."""
    import scipy.sparse as sp
    import monotone as mt

    rng = np.random.default_rng(seed)
    n2 = (n - 1) // 2
    n1 = n - n2
    w1, w2 = rng.uniform(0.5, 2.0, n1), rng.uniform(0.5, 2.0, n2)
    a, b = rng.uniform(0.5, 2.0, n2), rng.uniform(0.5, 2.0, n2)
    M12 = sp.diags([-a, b], [0, -1], shape=(n1, n2)).tocsr()
    M21 = -(sp.diags(1.0 / w2) @ M12.T @ sp.diags(w1)).tocsr()
    X1, X2 = mt.Space(w1), mt.Space(w2)
    X = mt.ProductSpace(X1, X2)
    D = mt.Linear(X, sp.bmat([[None, M12], [M21, None]]).tocsr())
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, mt.Coulomb(0.5, 0.1)))
    return X, D, B, rng


def _twoblock_random(n: int, seeds: int, repeats: int, lam: float = 0.5) -> dict:
    """Issue 25's figure: ``BandedResolvent`` on :func:`random_twoblock` (several seeds, x ~ 2 N(0, 1))
    against one banded LAPACK solve of the eliminated size (``scipy.linalg.solveh_banded`` of the
    eliminated H, factorisation included) in the same run, CPU medians; the first call (the
    resolvent built and the compiled passes loaded) separately; the inclusion residual.  Under one
    BLAS thread, as every single run of the toolkit (:mod:`drill.numerics.pipeline`).  (The residual
    check's ``Space.inner`` on 1e5 entries had woken OpenBLAS's worker thread, whose busy wait was
    billed to the next timed solve: 15-18 banded solves against 7.4-8.6; ``Space.inner`` now goes
    through :func:`monotone.operators.spaces.dot`.)"""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        return _twoblock_random_rows(n, seeds, repeats, lam)


def _twoblock_random_rows(n: int, seeds: int, repeats: int, lam: float) -> dict:
    from scipy.linalg import solveh_banded
    from monotone.solvers.banded import BandedResolvent

    rows = []
    for seed in range(seeds):
        X, D, B, rng = random_twoblock(n, 100 + seed)
        xs = [2.0 * rng.standard_normal(X.dim) for _ in range(repeats + 1)]
        c0 = time.process_time()
        br = BandedResolvent(D, B, lam)
        r = br.solve(xs[0])
        first = time.process_time() - c0
        inc = br.inc
        ab = np.zeros((2, inc.n))
        ab[0, 1:] = inc._bands_y[1]
        ab[1] = inc._bands_y[0]
        ts, tl, its, resid = [], [], [], []
        for x in xs[1:]:                      # the two timed alternately: one machine state for both
            bb = rng.standard_normal(inc.n)
            c0 = time.process_time()
            solveh_banded(ab, bb)
            tl.append(time.process_time() - c0)
            c0 = time.process_time()
            r = br.solve(x)
            ts.append(time.process_time() - c0)
            its.append(r.iterations + r.info["window_iterations"])
            v = (x - r.value) / lam - D.matrix @ r.value
            bsel = B.image(r.value).project(v)
            e = x - r.value - lam * (D.matrix @ r.value) - lam * bsel
            resid.append(float(np.sqrt(X.inner(e, e) / X.inner(x, x))))
        rows.append({"seed": 100 + seed, "n": X.dim, "eliminated": inc.n, "ms": 1e3 * float(np.median(ts)),
                     "lapack_ms": 1e3 * float(np.median(tl)), "ratio": float(np.median(ts) / np.median(tl)),
                     "first_call_s": first, "iterations_max": int(max(its)), "residual_rel": max(resid)})
    return {"n": n, "lam": lam, "rows": rows, "ratio_max": max(r["ratio"] for r in rows),
            "ratio_median": float(np.median([r["ratio"] for r in rows]))}


def stribeck_figures(cfg: dict, log: Callable[[str], None]) -> dict:
    """Issue 25's figures of the banded step beside a non-monotone node: the Stribeck bit (μ_s 0.6,
    μ_k 0.35, v_s 0.3, viscous 0.02) beside Coulomb 0.3 + 0.005 v at every node of the benchmark
    string (``sb_cells`` = 2e4 cells, ``sb_steps`` = 2000 steps of dt = 1e-3, implicit Euler): CPU
    per step over the friction-free step (F_d = 0, the same Stribeck bit) advanced alternately in
    blocks, Newton iterations per step (global + local passes; median and max); and the random
    two-block resolvent (``tb_n`` = 1e5 unknowns, ``tb_seeds`` seeds, ``tb_repeats`` solves each)
    in banded LAPACK solves of the eliminated size.  bench.json keys ``stribeck_bit_distributed_ratio``,
    ``stribeck_bit_newton_median``, ``stribeck_bit_newton_max``, ``twoblock_random_ratio``."""
    cells, steps = int(cfg.get("sb_cells", 20_000)), int(cfg.get("sb_steps", 2000))
    log(f"Stribeck bit beside distributed Coulomb: {steps} steps at {cells} cells")
    strib, free = _ratio_runs(cells, steps, 1e-3, case="stribeck")
    tb_n = int(cfg.get("tb_n", 100_000))
    log(f"random two-block resolvent at n = {tb_n}")
    tb = _twoblock_random(tb_n, int(cfg.get("tb_seeds", 3)), int(cfg.get("tb_repeats", 5)))
    # the same figure at the other steps a user takes (the laws stick more at large λ): not designed on
    lams = tuple(float(x) for x in cfg.get("tb_lams", (0.05, 5.0, 50.0)))
    log(f"random two-block resolvent at n = {tb_n}, lambda = {', '.join(f'{x:g}' for x in lams)}")
    tb_l = {f"{x:g}": _twoblock_random(tb_n, int(cfg.get("tb_seeds", 3)), int(cfg.get("tb_repeats", 5)), x)
            for x in lams}
    tb["by_lam"] = tb_l
    return {"stribeck_bit_distributed_ratio": strib["ns_per_cell_step"] / free["ns_per_cell_step"],
            "stribeck_bit_newton_median": strib["iterations_median"],
            "stribeck_bit_newton_max": strib["iterations_max"],
            "twoblock_random_ratio": tb["ratio_max"],
            "twoblock_random_ratio_other_lams": max((t["ratio_max"] for t in tb_l.values()), default=float("nan")),
            "stribeck_bit": {"run": strib, "friction_free": free, "twoblock_random": tb}}


STRIBECK_CASES = (("bench string", "stribeck", 2_000), ("bench string", "stribeck", 100_000),
                  ("LinearDrop bit", "lineardrop", 20_000), ("Coulomb levels varying along the string", "vary", 20_000),
                  ("Well B in SI units (N m, rad/s)", "si", 20_000), ("Well B in SI units (N m, rad/s)", "si", 2_000))
"""The cases of :func:`stribeck_case_figures` beside the bench's own (name, ``_string`` case, cells)."""


def stribeck_case_figures(cfg: dict, log: Callable[[str], None]) -> dict:
    """Issue 25's Stribeck figure (25c) on cases the bench did not design (:data:`STRIBECK_CASES`: the
    bench string at 2e3 and 1e5 cells, a LinearDrop bit, Coulomb levels varying along the string, Well
    B's string in SI units with its side force along the string), each against its own friction-free
    step (the same string and bit, F_d = 0) advanced alternately in blocks, ``sbc_steps`` = 2000 steps
    of dt = 1e-3, one BLAS thread: CPU ratio and Newton iterations per step (median, max).  bench.json
    keys ``stribeck_cases_ratio_max``, ``stribeck_cases_newton_median_max``, ``stribeck_cases_newton_max``."""
    from threadpoolctl import threadpool_limits

    steps, scale = int(cfg.get("sbc_steps", 2000)), float(cfg.get("sbc_cells_scale", 1.0))
    rows = []
    with threadpool_limits(limits=1, user_api="blas"):
        for name, case, cells in STRIBECK_CASES:
            n = max(16, int(cells * scale))
            log(f"Stribeck bit, {name}: {steps} steps at {n} cells")
            run, free = _ratio_runs(n, steps, 1e-3, case=case)
            rows.append({"name": name, "case": case, "cells": n, "steps": steps,
                         "ratio": run["ns_per_cell_step"] / free["ns_per_cell_step"],
                         "newton_median": run["iterations_median"], "newton_max": run["iterations_max"],
                         "fallback_steps": run["fallback_steps"], "energy_gap_max_rel": run["energy_gap_max_rel"],
                         "ms_per_step": 1e3 * run["cpu_s"] / steps, "free_ms_per_step": 1e3 * free["cpu_s"] / steps})
    return {"stribeck_cases_ratio_max": max(r["ratio"] for r in rows),
            "stribeck_cases_newton_median_max": max(r["newton_median"] for r in rows),
            "stribeck_cases_newton_max": max(r["newton_max"] for r in rows), "stribeck_cases": rows}


def stribeck_case_rows(d: dict, add) -> None:
    """The figures-table rows of :func:`stribeck_case_figures`, one per case (the targets of 25c)."""
    if "stribeck_cases" not in d:
        return
    T = STRIBECK_TARGETS
    for r in d["stribeck_cases"]:
        add("25c+", f"Stribeck bit, {r['name']}, {r['steps']} steps at {r['cells']} cells: CPU / friction-free step",
            "≤ 5 ×, Newton per step median ≤ 3, max ≤ 20",
            f"{r['ratio']:.2f} × (Newton median {r['newton_median']:g}, max {r['newton_max']}; "
            f"fallback steps {r['fallback_steps']})",
            r["ratio"] <= T["stribeck_bit_distributed_ratio"] and r["newton_median"] <= T["stribeck_bit_newton_median"]
            and r["newton_max"] <= T["stribeck_bit_newton_max"] and r["fallback_steps"] == 0)


STRIBECK_TARGETS = {"stribeck_bit_distributed_ratio": 5.0, "stribeck_bit_newton_median": 3,
                    "stribeck_bit_newton_max": 20, "twoblock_random_ratio": 10.0}


def stribeck_rows(d: dict, add) -> None:
    """The figures-table rows of :func:`stribeck_figures` (``add(id, name, target, measured, ok)``)."""
    if "stribeck_bit" not in d:
        return
    T, b = STRIBECK_TARGETS, d["stribeck_bit"]
    r = b["run"]
    add("25c", f"Stribeck bit + distributed Coulomb, {r['steps']} steps at {r['cells']} cells: CPU / friction-free step",
        "≤ 5 ×, Newton per step median ≤ 3, max ≤ 20",
        f"{d['stribeck_bit_distributed_ratio']:.2f} × (Newton median {d['stribeck_bit_newton_median']:g}, "
        f"max {d['stribeck_bit_newton_max']}; fallback steps {r['fallback_steps']})",
        d["stribeck_bit_distributed_ratio"] <= T["stribeck_bit_distributed_ratio"]
        and d["stribeck_bit_newton_median"] <= T["stribeck_bit_newton_median"]
        and d["stribeck_bit_newton_max"] <= T["stribeck_bit_newton_max"])
    tb = b["twoblock_random"]
    add("25d", f"random two-block resolvent, n = {tb['n']}, {len(tb['rows'])} seeds: time / one banded LAPACK solve",
        "≤ 10", f"{tb['ratio_max']:.1f} (median {tb['ratio_median']:.1f}; first call "
        f"{max(x['first_call_s'] for x in tb['rows']):.2f} s; residual {max(x['residual_rel'] for x in tb['rows']):.1e})",
        tb["ratio_max"] <= T["twoblock_random_ratio"])
    other = tb.get("by_lam", {})
    if other:
        add("25d'", f"the same at lambda = {', '.join(other)}: time / one banded LAPACK solve", "≤ 10",
            "; ".join(f"λ {k}: {t['ratio_max']:.1f} (median {t['ratio_median']:.1f}, residual "
                      f"{max(x['residual_rel'] for x in t['rows']):.1e})" for k, t in other.items()),
            all(t["ratio_max"] <= T["twoblock_random_ratio"] for t in other.values()))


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
