"""Stick-slip study on the nondimensional string (ℓ = ρ = G = J = Γ = 1), ``drill stickslip``:
set-valued Coulomb against its regularisation (exact sticking against creep at
:func:`creep_velocity`), limit cycles under the rotary drive (:class:`drill.studies.marching.RotaryDrive`)
with velocity-weakening laws, and the regime map (sticking / stick-slip / pure slip,
:func:`drill.metrics.classify_regime`) over the rotary speed and the static friction level.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from drill._io import output_lock, output_set, progress_bar, write_csv
from drill.studies.config import Torque, build_friction, friction_parameters
from drill.studies.marching import RotaryDrive, march
from drill.metrics import classify_regime, cycle_period
from drill.studies.sweep import run_sweep

__all__ = ["creep_velocity", "StickSlipResult", "STICKSLIP", "stickslip_study"]


def creep_velocity(level: float, eps: float, torque: float, Gamma: float = 1.0) -> float:
    """Steady creep speed of a bit under the regularised law level·v/√(v²+ε²) and a constant top
    torque u below the breakaway level: in steady rigid rotation G τ ≡ u, so the bit equation
    gives level·v/√(v²+ε²) = Γ|u|, v = ε r/√(1 − r²), r = Γ|u|/level (set-valued Coulomb: 0)."""
    rr = Gamma * abs(torque) / level
    if not rr < 1:
        raise ValueError(f"torque must be below the breakaway level: Γ|u|/level = {rr:.3g} >= 1")
    return eps * rr / math.sqrt(1 - rr * rr)


def _law(p: Mapping):
    """The bit law of a case: ``p["law"]`` (a :data:`drill.studies.config.FRICTION_LAWS` name) with the
    parameters of that law found in ``p``."""
    return build_friction({"law": p["law"], **{k: p[k] for k in friction_parameters(p["law"]) if k in p}},
                          where="stickslip case")


def _unit_string(law):
    from drill.model.drill_string import DrillString

    return DrillString(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0, bit_friction=law)


#: the result columns of a stick-slip case (what :func:`_ss_case` returns)
_SS_COLUMNS = ("stick_fraction", "stick_fraction_tail", "regime", "y_mean_tail", "y_min_tail", "y_max_tail", "wall_s",
               "cost_per_sim_s", "newton_iterations")


def _ss_case(p: dict) -> dict:
    """A stick-slip case (sweep worker): one law, one drive, classification of the final half."""
    law = _law(p)
    m = _unit_string(law)
    if p["drive"] == "torque":
        tq = Torque(form="ramp", value=p["torque"], ramp_time=p["ramp_time"])
        run = march(m, p["T"], p["dt"], p["cells"], torque=tq)
    else:
        run = march(m, p["T"], p["dt"], p["cells"],
                    drive=RotaryDrive(Omega=p["Omega"], k_s=p["k_s"], c_s=p["c_s"], u_max=p["u_max"]))
    y = run.y
    tail = y[y.size // 2:]
    regime, frac_tail = classify_regime(tail, p["stick_tol"])
    return {"stick_fraction": float(np.mean(np.abs(y) <= p["stick_tol"])), "stick_fraction_tail": frac_tail,
            "regime": regime, "y_mean_tail": float(np.mean(tail)), "y_min_tail": float(tail.min()),
            "y_max_tail": float(tail.max()), "wall_s": run.wall_s,
            "cost_per_sim_s": run.wall_s / p["T"], "newton_iterations": run.iterations}


@dataclass
class StickSlipResult:
    """Tables of the stick-slip study and the paths of its files."""

    laws: list[dict]                  # Coulomb vs regularised (eps), two scenarios
    regime_map: list[dict]            # Stribeck map over (Omega, mu_s)
    series: dict[str, dict]           # time series of the limit-cycle comparison
    files: list[str] = field(default_factory=list)

    def text(self) -> str:
        """The study as a plain-text table: per law and scenario the stuck fraction, tail mean speed,
        predicted creep and cost."""
        lines = ["law                      eps       scenario        stick_frac  y_mean_tail  predicted_creep  cost/sim-s"]
        for r in self.laws:
            lines.append(f"{r['law']:24} {r.get('eps', 0.0):<9.2g} {r['scenario']:15} {r['stick_fraction']:10.3f} "
                         f"{r['y_mean_tail']:12.3e} {r.get('creep_predicted', float('nan')):16.3e} {r['cost_per_sim_s']:10.4f}")
        counts: dict[str, int] = {}
        for r in self.regime_map:
            counts[r["regime"]] = counts.get(r["regime"], 0) + 1
        lines.append(f"regime map: {len(self.regime_map)} cases: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
        for name, s in self.series.items():
            lines.append(f"limit cycle, {name}: period {s['period']:.3f}, max y {np.max(s['y']):.3f}, "
                         f"stuck fraction {np.mean(np.abs(s['y']) <= 1e-10):.3f}")
        lines += [f"wrote {f}" for f in self.files]
        return "\n".join(lines)


#: Defaults of the stick-slip study (nondimensional string ℓ = ρ = G = J = Γ = 1, c = ω = 1).
STICKSLIP = dict(level=0.5, r_below=0.4, ramp_time=2.0, eps=(1e-1, 1e-2, 1e-3, 1e-4),
                 k_s=1.0, c_s=0.2, u_max=1.0, Omega_ss=0.3, mu_k_ratio=0.6, v_s=0.1, viscous=0.05,
                 stick_tol=1e-10)


def stickslip_study(out: str, *, quick: bool = False, workers: int | None = None, dask=None,
                    resume: bool = False, overwrite: bool = False, progress: bool = True,
                    plots: bool = True) -> StickSlipResult:
    """Stick-slip study on the nondimensional string (ℓ = ρ = G = J = Γ = 1).

    1. Set-valued Coulomb (level 0.5) against RegularisedCoulomb(level, ε), ε ∈ {1e-1 … 1e-4},
       in two scenarios: (a) a top torque ramped to 0.4·level (below breakaway): Coulomb sticks
       exactly, the regularised law creeps at ε r/√(1−r²) (:func:`creep_velocity`); (b) the rotary
       drive (:class:`RotaryDrive`, Ω = 0.3) in the stick-slip regime.  Sticking time fraction
       (|y| <= 1e-10), mean tail velocity, cost per simulated second.
    2. Limit cycles: set-valued Stribeck (μ_s = 1, μ_k = 0.6, v_s = 0.1) and the paper's regularised
       Stribeck bit law (A = 0.6, h = 2/3 so that the peak is ≈ 1, Δ = 0.1, ε = 1e-2) under the drive.
    3. Regime map over rotary speed Ω and static level μ_s (μ_k = 0.6 μ_s): sticking (stall) /
       stick-slip / pure slip, classified on the second half of each run; a sweep.
    """
    P = STICKSLIP
    T = 16.0 if quick else 60.0
    dt = 0.01
    cells = 24 if quick else 48
    base = {"T": T, "dt": dt, "cells": cells, "stick_tol": P["stick_tol"], "k_s": P["k_s"], "c_s": P["c_s"],
            "u_max": P["u_max"], "ramp_time": P["ramp_time"]}
    os.makedirs(out, exist_ok=True)
    sweep_kw = dict(workers=workers, dask=dask, resume=resume, overwrite=overwrite, progress=progress)
    # 1. Coulomb vs regularised
    eps_list = P["eps"][:2] if quick else P["eps"]
    law_cases = []
    for scen in ("below_breakaway", "rotary_drive"):
        drive = {"drive": "torque", "torque": -P["r_below"] * P["level"], "Omega": 0.0} if scen == "below_breakaway" \
            else {"drive": "rotary", "torque": 0.0, "Omega": P["Omega_ss"]}
        law_cases.append({**base, **drive, "scenario": scen, "law": "coulomb", "level": P["level"], "eps": 0.0})
        for eps in eps_list:
            law_cases.append({**base, **drive, "scenario": scen, "law": "regularised_coulomb", "level": P["level"],
                              "eps": eps})
    sw1 = run_sweep(_ss_case, law_cases, os.path.join(out, "stickslip_laws.csv"), label="stickslip laws", columns=_SS_COLUMNS,
                    **sweep_kw)
    laws = []
    for r in sw1.rows:
        r = dict(r)
        if r["scenario"] == "below_breakaway":
            r["creep_predicted"] = creep_velocity(r["level"], r["eps"], r["torque"]) if r["law"] != "coulomb" else 0.0
        laws.append(r)
    # 2. limit cycles, time series
    series = {}
    cycles = (("stribeck (set-valued)", {"law": "stribeck", "mu_s": 1.0, "mu_k": 0.6, "v_s": P["v_s"],
                                         "viscous": P["viscous"]}),
              ("paper bit law (regularised)", {"law": "paper_bit", "A": 0.6, "eps": 1e-3, "h": 2.0 / 3.0,
                                               "Delta": P["v_s"]}))
    with progress_bar(len(cycles), label="stickslip limit cycles", unit="run", enabled=progress) as bar:
        for name, lp in cycles:
            run = march(_unit_string(_law(lp)), T, dt, cells,
                        drive=RotaryDrive(Omega=P["Omega_ss"], k_s=P["k_s"], c_s=P["c_s"], u_max=P["u_max"]))
            series[name] = {"t": run.t, "y": run.y, "z": run.z, "u": run.u, "wall_s": run.wall_s,
                            "period": cycle_period(run.t, run.y)}
            bar.update()
    # 3. regime map
    Om = np.round(np.linspace(0.1, 1.5, 3 if quick else 15), 6)
    mus = np.round(np.linspace(0.3, 1.5, 3 if quick else 13), 6)
    map_cases = [{**base, "drive": "rotary", "torque": 0.0, "Omega": float(o), "law": "stribeck", "mu_s": float(m),
                  "mu_k": float(P["mu_k_ratio"] * m), "v_s": P["v_s"], "viscous": P["viscous"]}
                 for m in mus for o in Om]
    sw2 = run_sweep(_ss_case, map_cases, os.path.join(out, "stickslip_map.csv"), label="stickslip map", columns=_SS_COLUMNS,
                    **sweep_kw)
    res = StickSlipResult(laws=laws, regime_map=[dict(r) for r in sw2.rows], series=series,
                          files=[sw1.path, sw2.path])
    names = list(series)
    t = series[names[0]]["t"]
    tags = dict(zip(names, ("stribeck", "paper_bit")))
    cyc_rows = [{"t": float(t[i]), **{f"{k}_{tags[n]}": float(series[n][k][i]) for n in names
                                      for k in ("y", "z", "u")}} for i in range(t.size)]
    # the study's own files (tables and figures; the sweeps' CSVs are theirs) replace an earlier
    # set as a whole or not at all (drill._io.output_set)
    with output_lock(out, "drill stickslip"), output_set(out) as stage:
        write_csv(os.path.join(stage, "stickslip_limit_cycles.csv"), cyc_rows, list(cyc_rows[0]))
        write_csv(os.path.join(stage, "stickslip_laws_summary.csv"), laws,
                  ["scenario", "law", "eps", "stick_fraction", "y_mean_tail", "creep_predicted", "cost_per_sim_s",
                   "newton_iterations", "regime"])
        if plots:
            from drill.plotting.studies import plot_limit_cycles, plot_regime_map, plot_stickslip_laws

            for fn, f in ((plot_stickslip_laws, "stickslip_laws.png"), (plot_limit_cycles, "stickslip_limit_cycles.png"),
                          (plot_regime_map, "stickslip_regime_map.png")):
                fn(res, os.path.join(stage, f))
        written = sorted(os.listdir(stage))
    res.files += [os.path.join(out, f) for f in written]
    return res
