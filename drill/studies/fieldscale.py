"""Field-scale study, ``drill fieldscale``: a 2000 m steel string (drill pipe + collars, SI
units) in open loop under a ramped rotary-table torque, the funnel loop on
:func:`drill.presets.field_scale`, and the funnel loop on the sectioned string itself (outside
Theorem 4.1).
"""
from __future__ import annotations

import os
import time
import warnings
from typing import Any

import numpy as np

from drill._io import atomic_write, dump_json, progress_bar, provenance, write_csv
from drill.studies.config import load_config
from drill.metrics import cycle_period
from drill.studies.verdict import RunVerdict, run_verdict

__all__ = ["FIELD_CONFIG", "SPEED_BOUND", "fieldscale_study", "field_sections_model", "sectioned_funnel_case",
           "failed_runs"]


FIELD_CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "experiments",
                            "configs", "field_scale_open_loop.toml")

#: The study's divergence bound on the bit speed [rad/s] (:func:`drill.studies.verdict.run_verdict`):
#: 10 × y_ref of the funnel loops (5 rad/s), 5 × the open loop's rigid-body speed (10 rad/s),
#: ≈ 480 rpm, beyond any drilling speed.  A run past it (or non-finite, or leaving its funnel)
#: is a failed run: ``drill fieldscale`` says so and exits 1.
SPEED_BOUND = 50.0

#: the keys of fieldscale.json's three runs, in the order they run
RUNS = ("open_loop", "funnel_loop", "funnel_loop_sections")


def field_sections_model(*, bit_friction=None, distributed_friction=None, config: str | None = None):
    """The sectioned pipe + collars string of ``experiments/configs/field_scale_open_loop.toml``
    (effective coefficients ρ_m I_p, G_m I_p per section; one home for the study, ``drill
    compare-controllers``' field string and ``drill bench``'s layered_funnel section), with its
    bit law or ``bit_friction``, and ``distributed_friction`` (default none)."""
    from drill.model.drill_string import DrillString

    base = load_config(config or FIELD_CONFIG).build_model()
    if bit_friction is None and distributed_friction is None:
        return base
    return DrillString.from_sections(list(base.sections), bit_inertia=base.bit_inertia, Gamma=base.Gamma,
                                     bit_friction=base.bit_friction if bit_friction is None else bit_friction,
                                     distributed_friction=distributed_friction)


def sectioned_funnel_case(*, distributed_friction=None, config: str | None = None):
    """(model, controller): the funnel loop on the sections (:func:`field_sections_model`, the
    field-scale funnel settings :func:`drill.presets.field_funnel` with ``sections=True``: oracle,
    dimensional gains, ψ = 8e^{−t} + 0.2 rad/s, y_ref = 5 rad/s, k = 1e4 N m,
    ``allow_nonuniform=True``)."""
    from drill.presets import field_funnel

    return (field_sections_model(distributed_friction=distributed_friction, config=config),
            field_funnel(sections=True))


def failed_runs(summary: dict) -> dict[str, str]:
    """{run: reason} of the runs of a :func:`fieldscale_study` summary that failed (empty: all held)."""
    return {k: summary[k]["failure"] for k in RUNS if isinstance(summary.get(k), dict) and summary[k].get("failed")}


def fieldscale_study(out: str, *, quick: bool = False, plots: bool = True, config: str | None = None,
                     progress: bool = True) -> dict:
    """Field-scale case: a 2000 m steel string, 1800 m of 5" drill pipe + 200 m of 6.5" collars
    (piecewise-constant sections, effective coefficients ρ_m I_p, G_m I_p; SI units; config
    ``experiments/configs/field_scale_open_loop.toml``), open loop under a ramped rotary-table
    torque by the layered exact-transport solver (``solver="layered"``; the config's ``cells``
    does not apply, the layering follows from dt); the funnel loop on :func:`drill.presets.field_scale`
    (uniform pipe, BHA lumped into J: the controller's theory (§4) needs constant ρ, G); and the
    funnel loop on the sections (:func:`sectioned_funnel_case`, outside Theorem 4.1).  Writes
    fieldscale.json, CSVs, PNGs.  Each run gets the verdict of :func:`drill.studies.verdict.run_verdict`
    (non-finite, left its funnel, or |y| > :data:`SPEED_BOUND`): ``summary[run]["failed"]`` and
    ``["failure"]``; :func:`failed_runs` lists the failed ones (``drill fieldscale`` exits 1 then).
    A run that raises a SolverFailure is recorded as failed (with its partial record) and the
    study goes on.  ``progress``: a ``tqdm`` bar over the runs on stderr (:func:`drill._io.progress_bar`)."""
    bar = progress_bar(4 if plots else 3, label="fieldscale", unit="run", enabled=progress)
    try:
        return _fieldscale(out, quick, plots, config, bar)
    finally:
        bar.close()


def _verdict(res) -> dict:
    return run_verdict(res, speed_bound=SPEED_BOUND, speed_unit="rad/s").as_dict()


def _closed_loop(*args, **kw) -> tuple:
    """(record, verdict) of :func:`drill.control.closed_loop.simulate_closed_loop` (``args``, ``kw``):
    a SolverFailure that carries the partial record gives it with the failure's verdict (one
    without a record propagates)."""
    from drill.control.closed_loop import simulate_closed_loop
    from drill.errors import SolverFailure

    try:
        res = simulate_closed_loop(*args, **kw)
        return res, _verdict(res)
    except SolverFailure as exc:
        if getattr(exc, "result", None) is None:
            raise
        return exc.result, RunVerdict.of_failure(exc).as_dict()


def _fieldscale(out: str, quick: bool, plots: bool, config: str | None, bar) -> dict:
    bar.set_postfix_str("open loop")
    cfg = load_config(config or FIELD_CONFIG)
    model = cfg.build_model()
    T = cfg.numerics["T"] if not quick else 6.0
    dt = cfg.numerics["dt"] if not quick else 4e-3
    from drill.simulation import simulate

    # the sectioned string by exact transport (Goupillaud layering, issue 17): no cells, the
    # layering follows from dt; the section lengths rounded to whole cells are reported
    run = simulate(model, torque=cfg.torque, T=T, dt=dt, solver="layered")
    os.makedirs(out, exist_ok=True)
    rho = model.density(model.breakpoints[:-1])
    G = model.shear_modulus(model.breakpoints[:-1])
    c = np.sqrt(G / rho)
    travel = float(np.sum(np.diff(model.breakpoints) / c))
    level = cfg.model["bit_friction"]["level"]
    visc = cfg.model["bit_friction"].get("viscous", 0.0)
    U = abs(cfg.torque.value)
    y_pred = (U * model.Gamma - level) / visc if visc > 0 and U * model.Gamma > level else 0.0
    summary: dict[str, Any] = {
        "speed_bound_rad_s": SPEED_BOUND,
        "open_loop": {"length_m": model.length, "sections": model.parameters().get("sections"),
                      "wave_speed_m_s": c.tolist(), "travel_time_s": travel, "T": T, "dt": dt,
                      **_plant_record(run), "steps": int(run.t.size - 1), "wall_s": run.params["wall_s"],
                      "y_final_rad_s": float(run.y[-1]),
                      "y_mean_last_quarter": float(np.mean(run.y[3 * run.y.size // 4:])),
                      "y_steady_rigid_prediction": y_pred, "z_final_rad_s": float(run.z[-1]),
                      "stick_time_s": float(np.sum(np.abs(run.y[1:]) <= 1e-10) * (T / (run.t.size - 1))),
                      **_verdict(run)}}
    write_csv(os.path.join(out, "fieldscale_open_loop.csv"),
               [{"t": float(a), "y": float(b), "z": float(cc), "u": float(d)} for a, b, cc, d in zip(run.t, run.y, run.z, run.u)],
               ["t", "y", "z", "u"])
    bar.update()
    bar.set_postfix_str("funnel loop")
    closed = None
    try:
        from drill.presets import field_scale

        m2, ctrl, cfg2 = field_scale()
        cfg2 = dict(cfg2)
        if quick:       # a whole number of steps: the delay ω = 100 dt stays an exact index shift
            cfg2["T"] = cfg2["dt"] * round(min(cfg2["T"], 6.0) / cfg2["dt"])
        t0 = time.perf_counter()
        closed, verdict = _closed_loop(m2, ctrl, T=cfg2["T"], dt=cfg2["dt"], cells=cfg2["cells"], solver="pde")
        wall = time.perf_counter() - t0
        summary["funnel_loop"] = {"preset": "drill.presets.field_scale()", "T": float(closed.t[-1]),
                                  "dt": float(closed.t[1] - closed.t[0]), "wall_s": wall,
                                  "solver": closed.params.get("solver", "pde"),
                                  "plant": closed.params.get("plant", "PDEPlant"), **verdict,
                                  "funnel_held": bool(np.all(np.abs(closed.w) < closed.psi)),
                                  "max_abs_e": float(np.max(np.abs(closed.e))), "y_final_rad_s": float(closed.y[-1]),
                                  "yref": float(ctrl.yref(0.0)),
                                  "u_max_abs_Pa": float(np.max(np.abs(closed.u))),
                                  "top_torque_max_Nm": float(m2.Gamma * np.max(np.abs(closed.u))),
                                  "units": "per unit polar moment (preset): u = G phi_xi(0) is a shear "
                                           "stress [Pa], the torque is Gamma * u with Gamma = I_p [m^4]"}
        write_csv(os.path.join(out, "fieldscale_funnel_loop.csv"),
                   [{"t": float(a), "y": float(b), "u": float(d), "w": float(e), "psi": float(f)}
                    for a, b, d, e, f in zip(closed.t, closed.y, closed.u, closed.w, closed.psi)],
                   ["t", "y", "u", "w", "psi"])
    except (ImportError, AttributeError) as exc:  # the funnel pieces are not there
        summary["funnel_loop"] = {"skipped": f"{type(exc).__name__}: {exc}"}
    bar.update()
    bar.set_postfix_str("funnel loop on the sections")
    sectioned = _fieldscale_sectioned_funnel(T=12.0 if quick else 30.0, config=config)
    summary["funnel_loop_sections"] = sectioned.pop("summary")
    closed_s = sectioned["result"]
    write_csv(os.path.join(out, "fieldscale_funnel_sections.csv"),
               [{"t": float(a), "y": float(b), "z": float(cc), "u": float(d), "w": float(e), "psi": float(f), "I": float(g)}
                for a, b, cc, d, e, f, g in zip(closed_s.t, closed_s.y, closed_s.z, closed_s.u, closed_s.w,
                                                closed_s.psi, closed_s.I)],
               ["t", "y", "z", "u", "w", "psi", "I"])
    summary["failed_runs"] = failed_runs(summary)
    summary["provenance"] = provenance({"config": os.path.abspath(config or FIELD_CONFIG), "quick": bool(quick)})
    with atomic_write(os.path.join(out, "fieldscale.json"), "w") as fh:
        dump_json(summary, fh)      # a non-finite number is null, listed in null_values
    bar.update()
    if plots:
        from drill.plotting.studies import plot_fieldscale, plot_fieldscale_sections

        bar.set_postfix_str("figures")
        plot_fieldscale(run, closed, os.path.join(out, "fieldscale.png"))
        plot_fieldscale_sections(closed_s, summary["funnel_loop_sections"]["yref"],
                                 os.path.join(out, "fieldscale_funnel_sections.png"))
        bar.update()
    return summary


def _plant_record(res) -> dict:
    """Which plant ran, and the layering it used (the section lengths rounded to whole cells)."""
    p = res.params
    return {"solver": p.get("solver"), "plant": p.get("plant"), "cells": p.get("cells"),
            "layered_cells": p.get("layered_cells"), "layered_length_change_m": p.get("layered_length_change"),
            "layered_travel_time_change_s": p.get("layered_travel_time_change")}


def _fieldscale_sectioned_funnel(T: float, config: str | None = None, distributed_friction=None) -> dict:
    """The funnel loop on the sectioned pipe + collars string itself (:func:`sectioned_funnel_case`),
    outside Theorem 4.1 (Assumption 4.1 (ii) fails): oracle mode, dimensional gains from the top
    impedance (``FunnelController(allow_nonuniform=True)``), ψ = 8e^{−t} + 0.2 rad/s, y_ref = 5
    rad/s, k = 1e4 N m (the sectioned model's u is a torque).  The funnel guarantee is on w, which
    contains I; the impedance jump at the pipe/collar joint reflects most of each wave, so I no
    longer cancels the delayed input and the bit need not track y_ref: this run measures what
    happens.  Without damping along the string it diverges (docs/numerical_notes.md §5: the modes
    of the collar section, trapped by the joint's reflection, grow at ≈ 0.9/s; the PDE plant's
    implicit Euler damps them, exact transport does not).
    Plant: the layered exact-transport solver (``solver="layered"``, 200 cells of travel time
    ω/200).  Returns {"summary": ..., "result": the (partial, if it raised) closed-loop record}."""
    model, ctrl = sectioned_funnel_case(distributed_friction=distributed_friction, config=config)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bound = ctrl.bind(model, T=T)
        t0 = time.perf_counter()
        res, verdict = _closed_loop(model, ctrl, T=T, dt=bound.omega / 200, solver="layered", warn=False)
    wall = time.perf_counter() - t0
    z_top = np.sqrt(model.shear_modulus(np.array([0.0])) * model.density(np.array([0.0])))[0]
    z_bit = np.sqrt(model.shear_modulus(np.array([model.length])) * model.density(np.array([model.length])))[0]
    late = res.t >= res.t[-1] / 2
    yref = float(ctrl.yref(0.0))
    summary = {"controller": "FunnelController(allow_nonuniform=True), oracle, dimensional gains", "k": ctrl.k,
               "T": float(res.t[-1]), "dt": float(res.t[1] - res.t[0]), **_plant_record(res), "wall_s": wall,
               "travel_time_s": float(bound.omega), "kappa": float(bound.kappa), "alpha": float(bound.alpha),
               "beta": float(bound.beta), "notes": list(bound.notes),
               "joint_reflection_coefficient": float((z_bit - z_top) / (z_bit + z_top)), **verdict,
               "funnel_held": bool(np.all(np.abs(res.w) < res.psi)), "max_abs_e": float(np.max(np.abs(res.e))),
               "max_abs_y": float(np.max(np.abs(res.y))),
               "y_second_half_mean": float(np.mean(res.y[late])), "y_second_half_min": float(np.min(res.y[late])),
               "y_second_half_max": float(np.max(res.y[late])),
               "stuck_fraction_second_half": float(np.mean(np.abs(res.y[late]) <= 1e-10)),
               "y_cycle_period_s": cycle_period(res.t, res.y), "yref": yref}
    return {"summary": summary, "result": res}
