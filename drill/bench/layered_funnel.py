"""``drill bench``, section "layered_funnel": the field-scale funnel loop on the sections
(drill pipe + collars), the layered exact-transport plant against the staggered PDE plant.

Case (:func:`field_case`): experiments/configs/field_scale_open_loop.toml (1800 m of 5" drill pipe
+ 200 m of 6.5" collars, Coulomb bit 5 kN m + 300 N m s) with a set-valued distributed friction
F_d = 0.5 Sgn + 0.02·I [N m/m], under the funnel controller of ``drill fieldscale`` (oracle,
dimensional gains, ``allow_nonuniform=True``: ψ = 8e^{−t} + 0.2, y_ref = 5, k = 1e4) on
[0, T], T = 6ω.  Both sections have the same wave speed and τ_pipe = 9 τ_collars, so dt = ω/(10q)
is commensurate (no length rounding) and divides ω (exact delays).

Reference: Richardson extrapolation of the layered plant, y_R = 2 y(q_max) − y(q_max/2) on the
q_max/2 grid (first order, the observed order of tests/drill/test_layered.py); its own error is
estimated by the change against the next coarser pair.  Error of a run: sup over its own grid
(the grids nest) of |y − y_R|.  CPU: ``time.process_time()`` of the whole call (setup included),
best of ``repeats`` for runs under 1 s.  The PDE plant runs two ladders, the matching grid
(cells = 10q, dt = Δξ/c) and a time-refined one (cells = 2.5q, dt = Δξ/(4c)), because its error
is dominated by implicit Euler in time; its figure is the cheaper of the two.  Reported: the CPU
at which each plant reaches 1 % of max|y_R| (log-log interpolation between the bracketing rungs)
and the ratio PDE/layered (target ``TARGETS["layered_funnel_ratio"]``).
"""
from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from drill.bench.timing import timed

__all__ = ["field_case", "layered_funnel", "cpu_at"]


def field_case():
    """(model, controller, T) of the section: the funnel loop on the sections of ``drill fieldscale``
    (:func:`drill.studies.fieldscale.sectioned_funnel_case`, the settings of
    :func:`drill.presets.field_funnel`) with F_d = 0.5 Sgn + 0.02·I, T = 6ω.  (Without the
    damping that loop diverges from t ≈ 18 s; with this F_d from t ≈ 22 s, well after T = 3.8 s:
    docs/numerical_notes.md §5.)"""
    from drill.model.friction import Coulomb
    from drill.studies.fieldscale import sectioned_funnel_case

    m, ctrl = sectioned_funnel_case(distributed_friction=Coulomb(level=0.5, viscous=0.02))
    om = float(sum(s.length / math.sqrt(s.shear_modulus / s.density) for s in m.sections))
    return m, ctrl, 6.0 * om


def cpu_at(errs, cpus, target: float) -> float | None:
    """CPU at which the error reaches ``target``: log-log interpolation between the first two
    rungs that bracket it; None if the ladder does not bracket it (already below on the
    coarsest rung, or never reached)."""
    for i in range(1, len(errs)):
        if errs[i - 1] > target >= errs[i]:
            th = math.log(errs[i - 1] / target) / math.log(errs[i - 1] / errs[i])
            return math.exp(math.log(cpus[i - 1]) + th * math.log(cpus[i] / cpus[i - 1]))
    return None


def layered_funnel(cfg: dict, log=lambda m: None) -> dict:
    """Run the section with the sizes of ``cfg`` (a :data:`drill.bench.cases.SCALES` entry:
    ``lf_ref_q`` (q_max), ``lf_layered_q``, ``lf_pde_q``, ``lf_pde4_q``, ``lf_repeats``); returns
    the section's dictionary (module docstring)."""
    from drill.control.closed_loop import simulate_closed_loop
    from drill.studies.fieldscale import SPEED_BOUND
    from drill.studies.verdict import run_verdict

    m, ctrl, T = field_case()
    qmax = int(cfg["lf_ref_q"])
    repeats = int(cfg.get("lf_repeats", 3))

    def run(q, solver, cells=None):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = simulate_closed_loop(m, ctrl, T=T, dt=T / (60 * q), cells=cells, solver=solver, warn=False)
        # a failed run (left the funnel, non-finite, |y| past the study's bound) has no meaningful
        # error or cost: the section fails (drill bench records it and exits 1)
        run_verdict(r, speed_bound=SPEED_BOUND, speed_unit="rad/s").raise_if_failed(
            f"layered_funnel: {solver}, q = {q}" + (f", {cells} cells" if cells else ""))
        return r

    log(f"layered funnel: reference, layered q = {qmax // 4}, {qmax // 2}, {qmax}")
    fine = {q: run(q, "layered") for q in (qmax // 4, qmax // 2, qmax)}
    R = 2.0 * fine[qmax].y[::2] - fine[qmax // 2].y                 # on the qmax/2 grid
    R_prev = 2.0 * fine[qmax // 2].y[::2] - fine[qmax // 4].y        # on the qmax/4 grid
    ymax = float(np.max(np.abs(R)))
    target = 0.01 * ymax
    sec: dict[str, Any] = {
        "case": "field-scale pipe + collars (experiments/configs/field_scale_open_loop.toml), F_d = 0.5 Sgn + "
                "0.02 I, funnel loop of drill fieldscale (oracle, k = 1e4, ψ = 8e^{-t} + 0.2, y_ref = 5), T = 6ω",
        "T": T, "omega": T / 6.0, "y_max": ymax, "target_error": target,
        "reference": {"q": [qmax // 2, qmax], "cells": sum(fine[qmax].params["layered_cells"]),
                      "estimated_error": float(np.max(np.abs(R[::2] - R_prev))),
                      "text": f"Richardson extrapolation of the layered plant, 2 y(q = {qmax}) − y(q = {qmax // 2})"},
        "ladders": {}}
    ladders = (("layered", cfg["lf_layered_q"], None), ("pde", cfg["lf_pde_q"], 10.0),
               ("pde_dt/4", cfg["lf_pde4_q"], 2.5))
    for name, qs, cpq in ladders:
        rows = []
        for q in qs:
            if (qmax // 2) % q:
                raise ValueError(f"the ladder's q must divide q_max/2 = {qmax // 2}, got q = {q}")
            cells = None if cpq is None else int(round(cpq * q))
            solver = "layered" if cpq is None else "pde"
            r, tm = timed(lambda: run(q, solver, cells), repeats=repeats)
            cpu = tm.cpu
            err = float(np.max(np.abs(r.y - R[::(qmax // 2) // q])))
            rows.append({"q": q, "cells": int(r.params["cells"]), "dt": float(r.params["dt"]), "steps": int(r.params["steps"]),
                         "cpu_s": cpu, "error": err, "error_rel": err / ymax,
                         "funnel_held": bool(np.all(np.abs(r.w) < r.psi)), "failed": False})
            log(f"  {name}: {rows[-1]['cells']} cells, {rows[-1]['steps']} steps: error {err:.3e}, CPU {cpu:.3f} s")
        e = [row["error"] for row in rows]
        for i in range(1, len(rows)):
            rows[i]["order"] = math.log(e[i - 1] / e[i]) / math.log(qs[i] / qs[i - 1])
        sec["ladders"][name] = {"rows": rows, "cpu_at_target": cpu_at(e, [row["cpu_s"] for row in rows], target)}
    c_lay = sec["ladders"]["layered"]["cpu_at_target"]
    c_pde = [sec["ladders"][k]["cpu_at_target"] for k in ("pde", "pde_dt/4")]
    c_pde = [c for c in c_pde if c is not None]
    sec["cpu_at_target"] = {"layered": c_lay, "pde": min(c_pde) if c_pde else None}
    sec["ratio"] = (min(c_pde) / c_lay) if (c_pde and c_lay) else None
    return sec
