"""``drill bench``: the toolkit against the paper's own method, measured in one process run.

    report = run_bench("results/bench", quick=True)
    report.markdown(), report.json_path, report.md_path

Five figures (issue 7), each measured together with its peer in the same run:

1. accuracy per cost in open loop (ℓ = ρ = G = J = Γ = 1, Coulomb bit 0.5 + viscous 0.1, F_d = 0,
   u = −min(t, 1), T = 10; error = sup over the output times of |y − y_exact|, y_exact from
   :mod:`drill.numerics.characteristics`): the toolkit's PDE solver :func:`drill.simulate` against
   :func:`drill.bench.baselines.method_of_lines` (the paper's §5 method);
2. the paper's funnel cases end to end (ℓ = 1, T = 10 and ℓ = 10, T = 100) at a resolution shown
   converged on a joint (cells, Δt) refinement ladder, and the paper's method on ℓ = 1 (and 10)
   with a CPU cap;
3. CPU time per cell-step of the fast path for N = 1e3 … 1e6 cells at a fixed step count, with a
   Coulomb bit and with set-valued Coulomb friction at every node;
4. the clarabel resolvent path against the fast path on the same steps;
5. Siconos (Euler–Moreau + relay) on the same semi-discrete system, per step (optional);
6. the field-scale funnel loop on sections (pipe + collars, F_d): the layered exact-transport
   plant against the PDE plant, CPU to 1 % of max|y| (:mod:`drill.bench.layered_funnel`);

then the figure sections registered in :data:`drill.bench.cases.FIGURES` (one line each: issue 13's
banded resolvent, :mod:`drill.bench.banded_figures`; issue 25's field case against the explicit peer,
:mod:`drill.bench.field_case`), run by :meth:`BenchRun.figure`.

CPU time is ``time.process_time()`` (median of 3 for runs under 1 s, one BLAS thread:
:mod:`drill.bench.timing`); wall time is recorded too.
Every section is written to ``DIR/bench.json`` (atomically) as soon as it finishes, so an
interrupted run loses nothing already measured; ``DIR/bench.md`` holds the Markdown tables.
A figure that misses its target is reported FALL SHORT together with a profile (cProfile, the
functions taking the most own time) of the toolkit run behind it.
"""
from __future__ import annotations

import cProfile
import datetime as _dt
import io
import os
import platform
import pstats
import subprocess
import time
import warnings
from pathlib import Path
from typing import Any, Callable

import numpy as np

from drill.bench.cases import (DEFAULT_SECTIONS, FIGURES, MOL_CAP_S, OPEN_LOOP, SCALES, SECTIONS, TARGETS, Figure,
                               openloop_error, openloop_model, openloop_torque)
from drill._io import progress_bar, progress_message
from monotone.evolution import observed_orders
from drill.bench.report import BenchReport, figures, fmt, render_markdown
from drill.bench.timing import cpu_time, interleaved, timed

__all__ = ["run_bench", "machine_info", "BenchRun"]

# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------
def _loop_times(res, cpu: float, wall: float) -> tuple[float, float, str]:
    """Stepping-loop (CPU, wall) of a toolkit run: ``params['loop_cpu_s']`` when the simulator
    reports it, else the time around the whole call (setup included)."""
    p = getattr(res, "params", {}) or {}
    if "loop_cpu_s" in p:
        return float(p["loop_cpu_s"]), float(p.get("loop_wall_s", float("nan"))), "params loop_cpu_s"
    return cpu, wall, "around drill.simulate (setup included)"


def _atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through :func:`drill._io.atomic_write` (temp file, fsync, replace)."""
    from drill._io import atomic_write

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "w") as fh:
        fh.write(text)


def _profile(fun: Callable[[], Any], top: int = 8) -> list[dict]:
    """cProfile of ``fun()``: the ``top`` functions by own time."""
    pr = cProfile.Profile()
    pr.enable()
    try:
        fun()
    finally:
        pr.disable()
    st = pstats.Stats(pr, stream=io.StringIO())
    total = sum(v[2] for v in st.stats.values()) or 1.0
    rows = sorted(st.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
    out = []
    for (fname, line, func), (cc, nc, tt, ct, _callers) in rows:
        short = fname if fname.startswith("<") else "/".join(Path(fname).parts[-2:])
        out.append({"function": f"{short}:{line}({func})", "calls": int(nc), "own_s": tt, "cum_s": ct,
                    "own_share": tt / total})
    return out


def machine_info() -> dict:
    """Date, CPU model, core count, load, interpreter and library versions, the BLAS configuration
    (``threadpoolctl.threadpool_info()``: library, version, threads, threading layer), git commit."""
    cpu = "?"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import scipy

    info = {"date_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "cpu_model": cpu, "nproc": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "platform": platform.platform()}
    from threadpoolctl import threadpool_info

    # the BLAS / OpenMP libraries loaded and their thread counts (threadpoolctl): a threaded BLAS
    # changes both the timings and, for long reductions, the last bits
    info["blas"] = [{k: p.get(k) for k in ("user_api", "internal_api", "version", "num_threads",
                                            "threading_layer", "architecture", "prefix")}
                    for p in threadpool_info()]
    try:
        info["load_average"] = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        pass
    try:
        root = Path(__file__).resolve().parents[2]
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        if out.returncode == 0:
            info["git_commit"] = out.stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        pass
    return info


# ----------------------------------------------------------------------------------------------
# the run
# ----------------------------------------------------------------------------------------------
class BenchRun:
    """One run of the harness at one scale: each section is a method that measures, stores its
    figures in ``d`` (the future ``bench.json``) and saves; ``profiles`` keeps the toolkit runs to
    profile when a figure falls short."""

    def __init__(self, out: Path, scale: str, log):
        self.out = out
        self.cfg = SCALES[scale]
        self.log = log
        self.d: dict[str, Any] = {"schema": 1, "scale": scale, "errors": {}, "figures": [], "shortfalls": []}
        self.profiles: dict[str, Callable[[], Any]] = {}

    def save(self) -> None:
        self.d["figures"] = figures(self.d)
        from drill._io import dumps_json

        # strict JSON like summary.json: a non-finite figure is null, listed in null_values
        _atomic_write(self.out / "bench.json", dumps_json(self.d, indent=1))

    # -- figure 1 -------------------------------------------------------------------------------
    def openloop(self) -> None:
        from drill.simulation import simulate
        from drill.numerics import characteristics
        from drill.bench.baselines import method_of_lines

        cfg = self.cfg
        m = openloop_model()
        u = openloop_torque
        T = 10.0
        ref = characteristics.simulate(m, torque=u, T=T, dt=cfg["ref_dt"], scheme="midpoint")
        chk = characteristics.simulate(m, torque=u, T=T, dt=cfg["ref_check_dt"], scheme="midpoint")
        rt, ry = np.asarray(ref.t), np.asarray(ref.y)
        sec: dict[str, Any] = {"reference": {"solver": "drill.numerics.characteristics.simulate", "scheme": "midpoint",
                                             "dt": cfg["ref_dt"], "check_dt": cfg["ref_check_dt"],
                                             "check_diff": openloop_error(chk.t, chk.y, rt, ry)},
                               "T": T, "case": "l=rho=G=J=Gamma=1, Coulomb(0.5, viscous 0.1), F_d=0, u=-min(t,1)"}
        self.d["openloop"] = sec
        self.log("figure 1: the paper's method (ladder in N and rtol)")
        ladder, best = [], None
        nxt = []
        for rtol, eps in cfg["mol_variants"]:
            N, prev = cfg["mol_N0"], None
            while True:
                predicted = None
                if prev is not None and len(prev) >= 2 and prev[-2]["cpu_s"] > 0:
                    # an explicit method with CFL-limited steps costs ~N² (steps ∝ N, work per
                    # step ∝ N): never predict less than 4x per doubling
                    growth = max(prev[-1]["cpu_s"] / prev[-2]["cpu_s"], 4.0)
                    predicted = prev[-1]["cpu_s"] * growth
                limit = cfg["mol_run_limit"]
                if predicted is not None and predicted > limit:
                    ratio_e = prev[-1]["error"] / prev[-2]["error"] if prev[-2]["error"] else float("nan")
                    info = {"N": N, "rtol": rtol, "eps": eps, "predicted_cpu_s": predicted,
                            "predicted_error": prev[-1]["error"] * ratio_e, "growth": predicted / prev[-1]["cpu_s"]}
                    nxt.append(info)
                    break
                r, tm = timed(lambda: method_of_lines(m, torque=u, T=T, N=N, rtol=rtol, atol=rtol * 1e-3,
                                                                 eps=eps, max_cpu_s=MOL_CAP_S))
                row = self._mol_row(r, rtol, rt, ry, "", cpu=tm.cpu, wall=tm.wall, runs=tm.runs)
                ladder.append(row)
                prev = (prev or []) + [row]
                if row["completed"] and (best is None or row["error"] < best["error"]):
                    best = row
                if not row["completed"]:
                    break
                N = 2 * (N - 1) + 1
                if N > cfg.get("mol_max_N", 200_001):
                    break
                sec["mol_ladder"] = ladder
                self.save()
        if nxt and cfg["mol_next_with_cap"]:
            # the full run measures the most promising next rung (smallest extrapolated error) with the cap
            info = min(nxt, key=lambda i: i["predicted_error"])
            self.log(f"figure 1: the peer's next rung N = {info['N']}, rtol {info['rtol']:g}, ε {info['eps']:g} "
                     f"with a {MOL_CAP_S:g} s cap")
            r = method_of_lines(m, torque=u, T=T, N=info["N"], rtol=info["rtol"], atol=info["rtol"] * 1e-3,
                                eps=info["eps"], max_cpu_s=MOL_CAP_S)
            row = self._mol_row(r, info["rtol"], rt, ry, "next rung, run with the 60 s cap")
            ladder.append(row)
            info["measured"] = row
            if row["completed"] and (best is None or row["error"] < best["error"]):
                best = row
        sec["mol_ladder"] = ladder
        sec["mol_best"] = best
        if nxt:
            parts = []
            for info in nxt:
                txt = (f"N = {info['N']}, rtol {info['rtol']:g}, ε {info['eps']:g}: predicted {info['predicted_cpu_s']:.3g} s CPU "
                       f"(cost growth x{info['growth']:.2f} per rung), predicted error {info['predicted_error']:.2e}")
                if "measured" in info:
                    mr = info["measured"]
                    txt += (f"; run with a {MOL_CAP_S:g} s cap: {'completed' if mr['completed'] else mr['note']}, "
                            f"error {fmt(mr.get('error'), '.2e')}")
                else:
                    txt += (f"; not run (per-run limit of this scale {cfg['mol_run_limit']:g} s; extrapolated from "
                            "the cost growth of the last two rungs)")
                parts.append(txt)
            predicted_better = [i for i in nxt if "measured" not in i and i["predicted_cpu_s"] <= MOL_CAP_S
                                and best is not None and i["predicted_error"] < best["error"]]
            sec["mol_next"] = {"rungs": nxt, "text": "; ".join(parts),
                               "extrapolated_best_within_60s": (min(predicted_better, key=lambda i: i["predicted_error"])
                                                                 if predicted_better else None)}
        self.save()

        self.log("figure 1: the toolkit's PDE solver (ladder in cells and dt)")
        target_a = TARGETS["openloop_error"]
        target_b = best["error"] if best else target_a
        goal = min(target_a, target_b)
        rows = []
        done = False
        for cells in cfg["tk_cells"]:
            for f in cfg["tk_factors"]:
                settings = {"dt": 1.0 / cells * f, "cells": int(cells), "scheme": "theta", "theta": 0.5,
                            "solver": "fast"}
                r, tm = timed(lambda: simulate(m, torque=u, T=T, **settings))
                rows.append({"settings": settings, "cpu_s": tm.cpu, "wall_s": tm.wall, "runs": tm.runs, "steps": int(r.t.size - 1),
                             "error": openloop_error(r.t, r.y, rt, ry)})
                if rows[-1]["error"] <= goal:
                    done = True
            sec["toolkit_ladder"] = rows
            self.save()
            if done:
                break
        chars = []
        for dt in cfg["char_dts"]:
            r, tm = timed(lambda: characteristics.simulate(m, torque=u, T=T, dt=dt, scheme="midpoint"))
            chars.append({"dt": dt, "scheme": "midpoint", "cpu_s": tm.cpu, "wall_s": tm.wall, "steps": int(r.t.size - 1),
                          "error": openloop_error(r.t, r.y, rt, ry)})
        sec["characteristics"] = chars

        def cheapest(tol):
            ok = [r for r in rows if r["error"] <= tol]
            return min(ok, key=lambda r: r["cpu_s"]) if ok else None

        a = cheapest(target_a)
        if a is None:
            a = min(rows, key=lambda r: r["error"])
            sec["figure_a_note"] = "no toolkit setting on the ladder reached 1e-3; the most accurate is reported"
        self.d["openloop_error"] = a["error"]
        self.d["openloop_cpu_s"] = a["cpu_s"]
        self.d["openloop_settings"] = dict(a["settings"])
        self.profiles["openloop_a"] = lambda s=dict(a["settings"]): simulate(m, torque=u, T=T, **s)
        if best is not None:
            b = cheapest(best["error"])
            if b is not None:
                # the ratio from alternating runs of the two chosen settings (toolkit, peer, ...)
                bs = dict(b["settings"])
                pk = dict(N=best["N"], rtol=best["rtol"], atol=best["atol"], eps=best["eps"], max_cpu_s=MOL_CAP_S)
                iv = interleaved(lambda: simulate(m, torque=u, T=T, **bs),
                                 lambda: method_of_lines(m, torque=u, T=T, **pk), repeats=cfg.get("interleave", 3))
                b, best = dict(b, cpu_s=iv["a_cpu_s"]), dict(best, cpu_s=iv["b_cpu_s"])
                self.d["openloop_ratio_vs_mol"] = b["cpu_s"] / best["cpu_s"]
                sec["vs_mol"] = {"mol": best, "toolkit": b, "interleaved": iv}
                self.profiles["openloop_b"] = lambda s=dict(b["settings"]): simulate(m, torque=u, T=T, **s)
            else:
                self.d["openloop_ratio_vs_mol"] = None
                sec["vs_mol"] = {"mol": best, "toolkit": None,
                                 "note": "no toolkit setting on the ladder reached the peer's error"}
        self.save()

    @staticmethod
    def _mol_row(r, rtol, rt, ry, note, cpu=None, wall=None, runs=1):
        err = openloop_error(r.t, r.y, rt, ry) if r.completed else None
        return {"N": r.N, "rtol": rtol, "atol": rtol * 1e-3, "eps": r.params["eps"], "method": r.params["method"],
                "cpu_s": r.cpu_s if cpu is None else cpu, "wall_s": r.wall_s if wall is None else wall, "runs": runs,
                "steps": r.steps, "nfev": r.nfev, "completed": r.completed, "reached": r.reached,
                "error": err, "note": "; ".join(x for x in (note, "" if r.completed else r.message) if x)}

    # -- figure 2 -------------------------------------------------------------------------------
    def funnel(self) -> None:
        from drill.simulation import simulate
        from drill.presets import paper as paper_preset
        from drill.bench.baselines import method_of_lines

        cfg = self.cfg
        sec: dict[str, Any] = {}
        self.d["funnel"] = sec
        refs = {}
        for key, length, ladder in (("l1", 1.0, cfg["f1_ladder"]), ("l10", 10.0, cfg["f10_ladder"])):
            self.log(f"figure 2: funnel ℓ = {length:g}, refinement ladder")
            model, ctrl, pcfg = paper_preset(length)
            T, om = pcfg["T"], model.delay
            runs = []
            # cells None: the characteristic-grid plant (solver="characteristics", exact transport,
            # F_d by splitting on the grid ξ_j = j c dt, so N = ω/dt); otherwise the PDE fast path
            plant = "characteristics" if ladder[0][0] is None else "pde"
            for cells, per_omega in ladder:
                dt = om / per_omega
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    r, c, w = cpu_time(lambda: simulate(model, controller=ctrl, T=T, dt=dt, cells=cells, solver=plant))
                cells = int(r.params.get("cells", cells))
                runs.append((cells, dt, r, c, w))
                self.log(f"  {cells} cells, dt {dt:.4g}: {c:.2f} s CPU")
            # common times: the coarsest grid (every finer grid contains it: dt halves)
            tc = np.asarray(runs[0][2].t)
            Y = [np.interp(tc, r.t, r.y) for _, _, r, _, _ in runs]
            E = [float(np.max(np.abs(r.e))) for _, _, r, _, _ in runs]
            if len(runs) >= 2:
                # observed order from the three finest rungs (sup-norm differences), clipped to
                # [0.5, 2]; first order if there are only two
                p_obs = 1.0
                if len(runs) >= 3:
                    p = observed_orders([np.max(np.abs(Y[-3] - Y[-2])), np.max(np.abs(Y[-2] - Y[-1]))], 2.0)[0]
                    if np.isfinite(p):
                        p_obs = float(np.clip(p, 0.5, 2.0))
                fac = 1.0 / (2.0 ** p_obs - 1.0)
                y_ref = Y[-1] + fac * (Y[-1] - Y[-2])
                e_ref = E[-1] + fac * (E[-1] - E[-2])
                ref_txt = (f"Richardson extrapolation of the two finest runs with the observed order p = {p_obs:.2f} "
                           f"(from the three finest; clipped to [0.5, 2]), y_ref = y_{{{runs[-1][0]}}} + "
                           f"(y_{{{runs[-1][0]}}} − y_{{{runs[-2][0]}}})/(2^p − 1), on the coarsest run's times")
            else:
                y_ref, e_ref, ref_txt = Y[-1], E[-1], "the finest run"
            ymax = float(np.max(np.abs(y_ref)))
            rows = []
            for i, (cells, dt, r, c, w) in enumerate(runs):
                dy = np.abs(Y[i] - y_ref)
                row = {"cells": cells, "dt": dt, "cpu_s": c, "wall_s": w, "steps": int(r.t.size - 1),
                       "y_T": float(r.y[-1]), "max_abs_e": E[i], "err_ref": float(np.max(dy)),
                       "err_ref_at": float(tc[int(np.argmax(dy))]),
                       "err_ref_l2_rel": float(np.sqrt(np.mean(dy ** 2)) / np.sqrt(np.mean(y_ref ** 2))),
                       "e_diff_ref": abs(E[i] - e_ref)}
                if i + 1 < len(runs):
                    row["diff_next"] = float(np.max(np.abs(Y[i] - Y[i + 1])))
                rows.append(row)
            if len(rows) >= 3:
                for i, p in enumerate(observed_orders([row["diff_next"] for row in rows[:-1]], 2.0)):
                    if np.isfinite(p):
                        rows[i + 1]["order"] = float(p)
            crit = (f"sup|y − y_ref| over [0, T] ≤ 1 % of max|y_ref| = {0.01 * ymax:.4g}, |max|e| − max|e|_ref| ≤ 1e-3, "
                    "and the differences between successive rungs shrink (ratio > 1.5)")
            chosen = None
            for i, row in enumerate(rows):
                shrinking = all(rows[j]["diff_next"] > 1.5 * rows[j + 1]["diff_next"]
                                for j in range(i, len(rows) - 2)) if len(rows) >= 3 else True
                row["meets"] = bool(row["err_ref"] <= 0.01 * ymax and row["e_diff_ref"] <= 1e-3 and shrinking)
                if row["meets"] and chosen is None:
                    chosen = i
            ch = None
            if chosen is not None:
                cells, dt = rows[chosen]["cells"], rows[chosen]["dt"]

                def run_chosen(cells=cells, dt=dt, model=model, ctrl=ctrl, T=T, plant=plant):
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        return simulate(model, controller=ctrl, T=T, dt=dt,
                                              cells=None if plant == "characteristics" else cells, solver=plant)
                r, tm = timed(run_chosen)
                ch = {"cells": cells, "dt": dt, "cpu_s": tm.cpu, "wall_s": tm.wall, "runs": tm.runs,
                      "in_reference": chosen >= len(rows) - 2 and len(rows) >= 2,
                      "err_ref": rows[chosen]["err_ref"], "max_abs_e": rows[chosen]["max_abs_e"]}
                self.profiles[f"funnel_{key}"] = run_chosen
            else:
                cells, dt = rows[-1]["cells"], rows[-1]["dt"]

                def run_finest(cells=cells, dt=dt, model=model, ctrl=ctrl, T=T, plant=plant):
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        return simulate(model, controller=ctrl, T=T, dt=dt,
                                              cells=None if plant == "characteristics" else cells, solver=plant)
                self.profiles[f"funnel_{key}"] = run_finest
            # which refinement matters: from the second-finest rung, refine only the cells, then only dt
            split = None
            if len(runs) >= 2 and plant == "pde":
                c_b, dt_b, r_b = runs[-2][0], runs[-2][1], runs[-2][2]
                split = {"base": {"cells": c_b, "dt": dt_b}}
                for what, cc, dd in (("cells_x2", 2 * c_b, dt_b), ("dt_half", c_b, dt_b / 2)):
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        rs = simulate(model, controller=ctrl, T=T, dt=dd, cells=cc)
                    dd_ = np.abs(np.interp(tc, rs.t, rs.y) - np.interp(tc, r_b.t, r_b.y))
                    split[what] = {"cells": cc, "dt": dd, "sup_diff": float(np.max(dd_)),
                                   "at": float(tc[int(np.argmax(dd_))])}
            sec[key] = {"ladder": rows, "reference": ref_txt, "criterion": crit, "y_max": ymax,
                        "chosen": ch, "T": T, "split": split, "plant": plant}
            self.d[f"funnel_{key}_s"] = ch["cpu_s"] if ch else None
            refs[key] = (tc, y_ref)
            self.save()

        peer_runs = [("mol_l1", 1.0, 51, 1e-3, True), ("mol_l10", 10.0, 501, 1e-3, cfg["mol_funnel10"]),
                     ("mol_l10_rtol1e-4", 10.0, 501, 1e-4, cfg.get("mol_funnel10_tight", False))]
        for key, length, N, rtol, on in peer_runs:
            if not on:
                continue
            self.log(f"figure 2: the paper's method on the funnel case ℓ = {length:g}, rtol {rtol:g}")
            model, ctrl, pcfg = paper_preset(length)
            N = N if self.d["scale"] != "smoke" else 11
            cap = cfg["mol_funnel_cap"] if length == 1.0 else cfg.get("mol_funnel10_cap", cfg["mol_funnel_cap"])
            r = method_of_lines(model, controller=ctrl, T=pcfg["T"], N=N, rtol=rtol, atol=rtol * 1e-3, max_cpu_s=cap)
            tc, y_ref = refs["l1" if length == 1.0 else "l10"]
            mask = tc <= r.reached
            err = float(np.max(np.abs(np.interp(tc[mask], r.t, r.y) - y_ref[mask]))) if mask.any() else None
            dxs = f"dx = {length / (N - 1):g}" + (", Table 1" if abs(length / (N - 1) - 0.02) < 1e-12 else "")
            sec[key] = {"setting": f"N = {N} ({dxs}), RK23, rtol {rtol:g}, atol {rtol * 1e-3:g}",
                        "N": N, "rtol": rtol, "T": pcfg["T"], "reached": r.reached, "completed": r.completed,
                        "message": r.message, "cpu_s": r.cpu_s, "wall_s": r.wall_s, "steps": r.steps, "nfev": r.nfev,
                        "max_abs_e": r.max_abs_e, "held": not r.left_funnel, "first_exit": r.first_exit,
                        "y_T": float(r.y[-1]) if r.completed else None, "err_ref": err,
                        "cap_s": cap}
            if rtol == 1e-3:
                self.d[f"funnel_{key[4:]}_mol_s"] = r.cpu_s if r.completed else None
            self.save()

    # -- figure 3 -------------------------------------------------------------------------------
    def per_step(self) -> None:
        from drill.simulation import simulate
        from drill.model.friction import Coulomb
        from drill.model.drill_string import DrillString

        cfg = self.cfg
        steps, dt = cfg["ps_steps"], 1e-3
        v0 = "cos(6πξ) (stick and slip nodes)"
        rows = []
        sources = set()
        sec = {"steps": steps, "dt": dt, "initial_velocity": v0, "rows": rows}
        self.d["per_step"] = sec

        def model_for(dist: bool):
            return DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1),
                               distributed_friction=Coulomb(0.2) if dist else None,
                               initial_velocity=lambda x: np.cos(6 * np.pi * x), initial_bit_velocity=1.0)

        for case, dist, cells_list in (("Coulomb bit", False, cfg["ps_cells"]),
                                       ("Coulomb at every node (semismooth Newton)", True, cfg["ps_dist_cells"])):
            m = model_for(dist)
            for cells in cells_list:
                self.log(f"figure 3: {case}, {cells:,} cells")

                def run(m=m, cells=cells):
                    return simulate(m, torque=openloop_torque, T=steps * dt, dt=dt, cells=cells,
                                          scheme="euler", solver="fast")
                r, tm = timed(run)
                c, w, nrun = tm.cpu, tm.wall, tm.runs
                lc, lw, src = _loop_times(r, c, w)
                if "loop_cpu_s" not in r.params:
                    # the simulator does not report its loop time: the loop time of `steps` steps is
                    # half the difference between runs of 3*steps and `steps` steps (setup cancels)
                    def run3(m=m, cells=cells):
                        return simulate(m, torque=openloop_torque, T=3 * steps * dt, dt=dt, cells=cells,
                                              scheme="euler", solver="fast")
                    _, tm = timed(run3)
                    c3, w3 = tm.cpu, tm.wall
                    lc, lw = max(0.5 * (c3 - c), 1e-12), max(0.5 * (w3 - w), 1e-12)
                    src = ("half the difference of runs with 3x and 1x the steps (setup cancels; the simulator "
                           "reports no loop time)")
                sources.add(src)
                rows.append({"case": case, "distributed": dist, "cells": cells, "steps": int(r.t.size - 1),
                             "cpu_s": c, "wall_s": w, "loop_cpu_s": lc, "loop_wall_s": lw, "runs": nrun,
                             "ns_per_cell_step": 1e9 * lc / (cells * (r.t.size - 1)),
                             "newton_per_step": r.params.get("newton_iterations", 0) / (r.t.size - 1)})
                if cells == 100_000:
                    self.profiles["per_step_dist" if dist else "per_step"] = run
                self.save()
        long_steps = cfg.get("ps_dist_long_steps")
        if long_steps:
            # the same distributed-Coulomb string over more steps: later steps have many nodes switching
            # between stick and slip, where the semismooth Newton method can need its ADMM fallback
            self.log(f"figure 3: Coulomb at every node, 100,000 cells, {long_steps} steps (diagnostic)")
            m = model_for(True)
            r, c, _ = cpu_time(lambda: simulate(m, torque=openloop_torque, T=long_steps * dt, dt=dt, cells=100_000,
                                                scheme="euler", solver="fast"))
            lc, lw, src = _loop_times(r, c, float("nan"))
            sec["distributed_long"] = {"cells": 100_000, "steps": int(r.t.size - 1), "loop_cpu_s": lc,
                                       "ns_per_cell_step": 1e9 * lc / (100_000 * (r.t.size - 1)),
                                       "newton_iterations": r.params.get("newton_iterations")}
            self.save()
        sec["timing_source"] = "; ".join(sorted(sources))

        def slope(sel):
            x = np.log([r["cells"] for r in sel])
            y = np.log([r["loop_cpu_s"] for r in sel])
            return float(np.polyfit(x, y, 1)[0]) if len(sel) >= 2 else None

        bit = [r for r in rows if not r["distributed"]]
        dis = [r for r in rows if r["distributed"]]
        sec["scaling_slope"] = slope(bit)
        sec["scaling_slope_distributed"] = slope(dis)
        self.d["scaling_slope"] = sec["scaling_slope"]
        at = {r["cells"]: r["ns_per_cell_step"] for r in bit}
        atd = {r["cells"]: r["ns_per_cell_step"] for r in dis}
        self.d["ns_per_cell_step_1e5"] = at.get(100_000)
        self.d["ns_per_cell_step_distributed_coulomb_1e5"] = atd.get(100_000)
        self.save()

    # -- figure 4 -------------------------------------------------------------------------------
    def resolvent_paths(self) -> None:
        from drill.simulation import simulate
        from drill.model.friction import Coulomb
        from drill.model.drill_string import DrillString

        cases = [("open loop, Coulomb bit", openloop_model(), 100, 0.01, 10.0)]
        if self.cfg["clar_cases"]:
            cases.append(("Coulomb 0.2 at every node + Coulomb bit", DrillString(
                1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1), distributed_friction=Coulomb(0.2)), 50, 0.01, 5.0))
        else:
            cases = [("open loop, Coulomb bit", openloop_model(), 20, 0.05, 2.0)]
        rows = []
        self.d["resolvent_paths"] = {"rows": rows, "scheme": "euler"}
        for name, m, cells, dt, T in cases:
            self.log(f"figure 4: {name}")
            out = {}
            for solver in ("fast", "clarabel"):
                r, tm = timed(lambda: simulate(m, torque=openloop_torque, T=T, dt=dt, cells=cells,
                                                              scheme="euler", solver=solver))
                out[solver] = (r, tm.cpu, tm.wall)
            rf, rc = out["fast"][0], out["clarabel"][0]
            rows.append({"case": name, "cells": cells, "dt": dt, "T": T, "steps": int(rf.t.size - 1),
                         "fast_cpu_s": out["fast"][1], "clarabel_cpu_s": out["clarabel"][1],
                         "ratio": out["clarabel"][1] / out["fast"][1],
                         "max_dy": float(np.max(np.abs(rf.y - rc.y))), "max_dz": float(np.max(np.abs(rf.z - rc.z)))})
            self.save()
        self.d["clarabel_over_fast"] = rows[0]["ratio"]
        self.d["clarabel_max_dy"] = max(r["max_dy"] for r in rows)
        self.save()

    # -- figure 5 -------------------------------------------------------------------------------
    def siconos(self) -> None:
        from drill.simulation import simulate

        sec: dict[str, Any] = {"available": False}
        self.d["siconos"] = sec
        self.d["siconos_ratio"] = None
        if not self.cfg["siconos"]:
            sec["reason"] = "not run at this scale"
            self.save()
            return
        from drill.bench.siconos_peer import SiconosUnavailable, run_siconos, siconos_available

        ok, why = siconos_available()
        if not ok:
            sec["reason"] = why
            self.save()
            return
        cells, dt = 100, 0.01
        self.log("figure 5: Siconos")
        try:
            rs = run_siconos(cells, dt, OPEN_LOOP)
        except SiconosUnavailable as exc:
            sec["reason"] = str(exc)
            self.save()
            return
        m = openloop_model()
        r, tm = timed(lambda: simulate(m, torque=openloop_torque, T=10.0, dt=dt, cells=cells,
                                                      scheme="euler", solver="fast"))
        c, w, nrun = tm.cpu, tm.wall, tm.runs
        lc, lw, src = _loop_times(r, c, w)
        n = int(r.t.size - 1)
        sic_step = rs.wall_time / rs.steps
        sic_cpu = rs.info.get("cpu")
        tk_step = lc / n
        sec.update({"available": True, "version": rs.info.get("version"),
                    "setting": f"{cells} cells, dt {dt}, T 10, implicit Euler (EulerMoreauOSI θ = 1, Relay)",
                    "siconos_per_step_us": 1e6 * sic_step,
                    "siconos_cpu_per_step_us": 1e6 * sic_cpu / rs.steps if sic_cpu is not None else None,
                    "siconos_setup_s": rs.setup_time, "toolkit_per_step_us": 1e6 * tk_step, "toolkit_timing": src,
                    "max_dy": float(np.max(np.abs(np.asarray(rs.y) - np.interp(rs.t, r.t, r.y)))),
                    "ratio": tk_step / (sic_cpu / rs.steps if sic_cpu is not None else sic_step),
                    "ratio_basis": "CPU per step" if sic_cpu is not None else "toolkit CPU / Siconos wall per step"})
        self.d["siconos_ratio"] = sec["ratio"]
        self.save()

    # -- monotone's resolvent solves ------------------------------------------------------------
    def resolvent_solves(self) -> None:
        from drill.bench.resolvent_solves import resolvent_solves

        sizes = tuple(self.cfg["rs_sizes"])
        self.d["resolvent_solves"] = {"sizes": sizes, "rows": resolvent_solves(sizes, log=self.log)}
        self.save()

    # -- figure 6 -------------------------------------------------------------------------------
    def layered_funnel(self) -> None:
        """The field-scale funnel loop on sections: layered against the PDE plant
        (:mod:`drill.bench.layered_funnel`)."""
        from drill.bench.layered_funnel import field_case, layered_funnel

        self.log("figure 6: funnel loop on the field-scale sections, layered against the PDE plant")
        sec = layered_funnel(self.cfg, log=self.log)
        self.d["layered_funnel"] = sec
        self.d["layered_funnel_ratio"] = sec["ratio"]
        rows = sec["ladders"]["layered"]["rows"]

        def run_layered(q=rows[-1]["q"]):
            from drill.control.closed_loop import simulate_closed_loop

            m, ctrl, T = field_case()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return simulate_closed_loop(m, ctrl, T=T, dt=T / (60 * q), solver="layered", warn=False)
        self.profiles["layered_funnel"] = run_layered

    # -- the registered figure sections (drill.bench.cases.FIGURES) ---------------------------------
    def figure(self, fig: Figure) -> None:
        """Run a registered figure section: its entries go into ``bench.json``."""
        self.d.update(Figure.resolve(fig.measure)(self.cfg, self.log))
        self.save()

    def shortfalls(self) -> None:
        """Profile the toolkit run behind every figure that falls short."""
        todo = []
        for f in figures(self.d):
            if f["status"] != "FALL SHORT":
                continue
            key = {"1a": "openloop_a", "1b": "openloop_b"}.get(f["id"])
            if f["id"] == "2":
                key = "funnel_l1" if "ℓ = 1," in f["name"] else "funnel_l10"
            if f["id"] == "3":
                key = "per_step_dist" if "every node" in f["name"] else "per_step"
            if f["id"] == "6":
                key = "layered_funnel"
            fig = next((g for g in FIGURES if g.section == f.get("section")), None)
            if fig is not None:
                key = fig.section
                if fig.profile and key not in self.profiles:
                    self.profiles[key] = Figure.resolve(fig.profile)(self.cfg)
            todo.append((f, key))
        out = []
        seen: dict[str, list] = {}
        for f, key in todo:
            entry = {"figure": f"{f['id']}: {f['name']}", "what": f"target {f['target']}, measured {f['measured']}"}
            fun = self.profiles.get(key) if key else None
            if f["id"] == "3":
                entry["what"] += ("; the profile is of the N = 1e5 run itself (setup included: the grid and "
                                  "factorisation are not part of the figure); ns per cell-step against N (table "
                                  "above) shows the loop's cache behaviour")
            if f["id"] == "2" and "no rung met" in f["measured"]:
                entry["what"] += ("; the limit is accuracy, not speed: the sup-norm differences between rungs shrink "
                                  "slowly (see the order column), the profile below is of the finest rung")
            if fun is not None and self.cfg["profile"]:
                if key not in seen:
                    self.log(f"profiling {key}")
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        seen[key] = _profile(fun)
                entry["profile"] = seen[key]
                top = seen[key][0] if seen[key] else None
                entry["limit"] = (f"Profile of the toolkit run (cProfile, own time): the largest item is "
                                  f"`{top['function']}` with {100 * top['own_share']:.0f} % of the profiled time."
                                  if top else "")
            else:
                entry["limit"] = "no toolkit run to profile at this scale" if fun is None else "profiling disabled"
            out.append(entry)
        self.d["shortfalls"] = out
        self.save()


def run_bench(out, quick: bool = False, *, scale: str | None = None, sections=None, log=None,
              progress: bool = True) -> BenchReport:
    """Run the benchmark suite of issue 7 and write ``out/bench.json`` and ``out/bench.md``.

    ``quick`` selects the reduced run of ``drill bench --quick`` (the peer's ladder stops where
    the next rung would exceed 8 s and is extrapolated; fewer refinement rungs); ``scale``
    ("full", "quick", "smoke") overrides it ("smoke" is a seconds-long run for tests).
    ``sections`` picks among :data:`drill.bench.cases.SECTIONS` ("openloop", "funnel", "per_step",
    "resolvent_paths", "siconos", "resolvent_solves", "layered_funnel" and the registered figure
    sections of :data:`drill.bench.cases.FIGURES`: "banded", "field_case", ...); the default is
    :data:`drill.bench.cases.DEFAULT_SECTIONS` of the scale.  Messages go to ``log`` (default: stderr, above the
    progress bar); ``progress`` shows a ``tqdm`` bar over the sections on stderr
    (:func:`drill._io.progress_bar`).
    """
    scale = scale or ("quick" if quick else "full")
    if scale not in SCALES:
        raise ValueError(f"scale must be one of {sorted(SCALES)}, got {scale!r}")
    sections = tuple(DEFAULT_SECTIONS[scale] if sections is None else sections)
    bad = [s for s in sections if s not in SECTIONS]
    if bad:
        raise ValueError(f"sections must be among {SECTIONS}, got {bad}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if log is None:
        def log(msg):
            progress_message(f"[bench] {msg}")
    run = BenchRun(out, scale, log)
    w0 = time.perf_counter()
    run.d["machine"] = machine_info()
    run.d["command"] = "drill bench --out DIR" + (" --quick" if scale == "quick" else "") if scale != "smoke" \
        else "run_bench(DIR, scale='smoke')"
    run.d["started_utc"] = run.d["machine"]["date_utc"]
    run.d["targets"] = dict(TARGETS)
    run.save()
    bar = progress_bar(len(sections) + 1, label="bench", unit="section", enabled=progress)
    try:
        for name in sections:
            bar.set_postfix_str(name)
            try:
                fig = next((f for f in FIGURES if f.section == name), None)
                run.figure(fig) if fig is not None else getattr(run, name)()
            except Exception as exc:  # recorded, the other sections still run
                run.d["errors"][name] = f"{type(exc).__name__}: {exc}"
                log(f"section {name} failed: {type(exc).__name__}: {exc}")
            run.d.setdefault("sections_done", []).append(name)
            run.d["total_wall_s"] = time.perf_counter() - w0
            run.save()
            bar.update()
        bar.set_postfix_str("shortfalls")
        run.shortfalls()
        bar.update()
    finally:
        bar.close()
    run.d["finished_utc"] = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    run.d["total_wall_s"] = time.perf_counter() - w0
    run.save()
    from drill._io import strict_json

    data = strict_json(run.d)           # what bench.json holds
    md = render_markdown(data)
    _atomic_write(out / "bench.md", md)
    return BenchReport(data=data, json_path=out / "bench.json", md_path=out / "bench.md", md_text=md)
