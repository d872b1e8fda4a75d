"""The field case of ``drill bench`` (issue 25, item 4; section "field_case"): the off-bottom
start-up of a deviated well (Aarsnes & Shor 2018, Well B; DESIGN.md, "Field cases") simulated by
the toolkit and by the explicit peer (:mod:`drill.bench.explicit_peer`, the published method) on the
same grid in one run.

* ``field_case_ratio_vs_explicit``: the toolkit's CPU over the peer's (whole calls, set-up included,
  alternating runs :func:`drill.bench.timing.interleaved`); target ≤ 1/10;
* ``field_case_realtime_factor``: simulated time over the toolkit's CPU; goal ≥ 100;
* the torque band (min, max of the motor torque), the stick-slip period and the stuck fraction of
  the bit of both runs over the window after the start-up (:func:`drill.metrics.measure_stick_slip`),
  compared (target: within 10 %).

The law along the string (``fc_law``, default "linear"): :class:`drill.model.friction.LinearDrop`, the
static level F_c(ξ) at rest falling linearly to f_rat·F_c(ξ) at v_scale = 0.5 rad/s (the preset's drop
velocity: the initial slope and the defect γ of the exponential Stribeck law of the same levels), a
closed-form node step; the peer reads the same law (:func:`drill.bench.explicit_peer.karnopp_from_law`:
Karnopp clipping at the same static level, the linear drop above its threshold).  The exponential
Stribeck law of the same levels and v_s (``fc_second_law`` "stribeck") is timed and reported beside it
(keys ``field_case_stribeck_*``), both numbers in the table.

Sampling uncertainty (reported, not a target).  The motion after the start-up is irregular in both
codes (the stuck time per cycle wanders between about 0.9 and 3.0 s at a period of about 5.8 s, and
successive cycles are correlated), so the measures of the 30 s window are a sample of four whole
cycles: each code's measures carry the
standard errors over their whole cycles (:func:`drill.metrics.cycle_statistics`), the figure's
difference is set against their combined error (``sampling``: within when |Δ| ≤ :data:`SAMPLING_Z` ×
√(SE_toolkit² + SE_peer²)), and, where the scale asks for it (``fc_long_T``), both codes run the
primary law for ``fc_long_T`` s on the same grid and are compared over ``fc_long_window``
(``field_case_long_agreement``, the worst relative difference as in the figure; ``field_case_long_window``);
the long runs also give the spread of the figure's measure itself, the standard deviation of the
stuck fraction over the disjoint windows of the figure's length in the long window
(``window_spread``: an estimate that does not rest on independent cycles, only on nearly
independent windows of about five cycles; from 8 windows it is itself uncertain by about 25 %).
The 60 s figure is judged as before (10 %) whatever these say.

The case is one function, :func:`field_case`, returning the model, the top drive and the plant:
a switch to another preset or plant is a change there only.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from drill.bench.explicit_peer import TopDrive, explicit_peer
from drill.bench.timing import cpu_time, interleaved
from drill.metrics import measure_stick_slip

__all__ = ["FieldBenchCase", "field_case", "toolkit_run", "run_field_case", "run_long_window", "field_case_figure",
           "field_case_rows", "field_case_markdown", "field_case_profile", "FIELD_TARGETS", "SAMPLING_Z"]

#: Targets of issue 25: CPU toolkit/peer, the goal in real-time factor, the agreement of the measures.
FIELD_TARGETS = {"field_case_ratio_vs_explicit": 0.1, "field_case_realtime_factor": 100.0, "field_case_agreement": 0.10}
#: A difference "within the combined uncertainty": |Δ| <= SAMPLING_Z × √(SE_a² + SE_b²) (about 95 % for
#: normal errors; with ~5 cycles Student's t would ask 2.8).
SAMPLING_Z = 2.0


@dataclass(frozen=True)
class FieldBenchCase:
    """One field case: the model, the top drive (the peer's :class:`TopDrive`; the toolkit runs
    ``drive.controller()``, the same PI loop and filtered set-point), the toolkit's plant, the
    simulated time, the grid, the window of the measures, the bit speed counted as stuck and the one
    that ends a stick (:func:`drill.metrics.measure_stick_slip`)."""

    model: object
    drive: TopDrive
    plant: str
    T: float
    cells: int
    window: tuple
    stick_speed: float
    slip_speed: float
    label: str


def field_case(cfg: dict, law: str | None = None) -> FieldBenchCase:
    """The field case at the sizes of a bench scale (``fc_T``, ``fc_cells``, ``fc_f_rat``): Well B
    (:func:`drill.studies.fieldcase.well_b_case`: the wellbore's soft-string side force along the string, the top
    drive's rotor and PI loop with the filtered set-point, bit off bottom) with the kinetic/static ratio
    ``fc_f_rat`` (1: Coulomb; below 1 the preset's Stribeck drop, which the peer reads as Karnopp
    friction with the same drop) on the layered plant (exact transport with the rotor); measured over
    the second half of the run, stuck: |bit speed| <= 5 % of the top drive's speed.  ``law`` (default
    ``cfg["fc_law"]``, "linear"): the drop's shape below f_rat = 1, "linear" (:class:`LinearDrop`) or
    "stribeck" (exponential)."""
    from drill.studies.fieldcase import well_b_case

    T = float(cfg["fc_T"])
    f_rat = float(cfg.get("fc_f_rat", 1.0))
    law = cfg.get("fc_law", "linear") if law is None else law
    wb = well_b_case(f_rat=f_rat, T=T, law=None if f_rat == 1.0 else law)
    drive = TopDrive(kp=wb.kp, ki=wb.ki, setpoint=wb.omega_td, filter_time=wb.filter_time)
    # the stuck / slipping speeds of drill.studies.fieldcase.run_fieldcase when the case leaves them None
    stick = 0.05 * wb.omega_td if wb.stick_speed is None else wb.stick_speed
    slip = 0.5 * wb.omega_td if wb.slip_speed is None else wb.slip_speed
    return FieldBenchCase(model=wb.model(), drive=drive, plant="layered", T=T, cells=int(cfg["fc_cells"]),
                          window=(0.5 * T, T), stick_speed=stick, slip_speed=slip,
                          label=f"{wb.title}; soft-string side force along the string, bit off bottom")


def _toolkit_dt(case: FieldBenchCase) -> float:
    """The toolkit's step on the peer's grid: the layered plant's cells have the travel time dt, so
    dt = (total travel time)/cells gives ``cells`` cells; the PDE plant takes the peer's step."""
    m = case.model
    if case.plant == "layered":
        travel = sum(s.length / math.sqrt(s.shear_modulus / s.density) for s in m.sections)
        return travel / case.cells
    c_max = max(math.sqrt(s.shear_modulus / s.density) for s in m.sections)
    return 0.99 * (m.length / case.cells) / c_max


def _agreement(a: dict, b: dict) -> dict:
    """Relative differences toolkit (a) against peer (b): the band's ends relative to the peer's
    band top max|τ|, the periods (the motor torque's and the mean spacing of the bit's slip onsets)
    relative to the peer's (0 if neither has one, inf if one only), the stuck fraction relative to
    the peer's, floored at 0.05 (a fraction near 0)."""
    scale = max(abs(b["torque_max"]), abs(b["torque_min"]), 1e-300)

    def rel(key):
        if a.get(key) is None and b.get(key) is None:
            return 0.0
        if a.get(key) is None or b.get(key) is None:
            return math.inf
        return abs(a[key] - b[key]) / b[key]
    out = {"torque_min": abs(a["torque_min"] - b["torque_min"]) / scale,
           "torque_max": abs(a["torque_max"] - b["torque_max"]) / scale, "period": rel("period"),
           "onset_period": rel("onset_period"),
           "stuck_fraction": abs(a["stuck_fraction"] - b["stuck_fraction"]) / max(b["stuck_fraction"], 0.05)}
    out["worst"] = max(out.values())
    return out


def _sampling(a: dict, b: dict, spread: dict | None = None) -> dict:
    """The differences toolkit (a) − peer (b) of the stuck fraction and the onset period against their
    sampling uncertainty: the standard errors over each run's whole cycles (``*_se`` of
    :class:`drill.metrics.StickSlipMeasures`), combined as independent, z = |Δ|/√(SE_a² + SE_b²),
    ``within``: z <= :data:`SAMPLING_Z` (None without both errors); the same with the batch-means errors
    (``*_batch``, runs of 9 cycles or more, which allow for correlated cycles); with ``spread`` (the long runs'
    window-to-window standard deviations, :func:`_window_spread`) the same against those."""
    out = {}
    for key, se in (("stuck_fraction", "stuck_fraction_se"), ("onset_period", "onset_period_se")):
        va, vb, sa, sb = a.get(key), b.get(key), a.get(se), b.get(se)
        e = {"toolkit": va, "peer": vb, "toolkit_se": sa, "peer_se": sb,
             "toolkit_cycles": a.get("n_cycles"), "peer_cycles": b.get("n_cycles"),
             "difference": None if va is None or vb is None else va - vb}

        def judge(ua, ub, tag):
            comb = None if ua is None or ub is None else math.hypot(ua, ub)
            z = None if comb is None or e["difference"] is None or comb == 0 else abs(e["difference"]) / comb
            e[f"combined_{tag}"], e[f"z_{tag}"] = comb, z
            e[f"within_{tag}"] = None if z is None else bool(z <= SAMPLING_Z)
        judge(sa, sb, "se")
        e["toolkit_se_batch"], e["peer_se_batch"] = a.get(f"{se}_batch"), b.get(f"{se}_batch")
        judge(e["toolkit_se_batch"], e["peer_se_batch"], "batch")
        if spread is not None and key in spread:
            e["toolkit_spread"], e["peer_spread"] = spread[key]["toolkit"], spread[key]["peer"]
            judge(e["toolkit_spread"], e["peer_spread"], "spread")
        out[key] = e
    return out


def _window_spread(runs: dict, case: FieldBenchCase, window: tuple, length: float) -> dict:
    """The spread of the figure's measures over the long runs: the stuck fraction and onset period of
    ``runs`` (``{"toolkit": result, "peer": result}``) on the disjoint windows of ``length`` s tiling
    ``window`` from its start, their standard deviations (n − 1; None below 2 windows) and values."""
    n = int(math.floor((window[1] - window[0]) / length + 1e-9))
    out = {"length": length, "windows": n}
    for key in ("stuck_fraction", "onset_period"):
        out[key] = {}
        for code, r in runs.items():
            vals = []
            for i in range(n):
                w = (window[0] + i * length, window[0] + (i + 1) * length)
                v = getattr(measure_stick_slip(r.t, -r.u, r.y, w, case.stick_speed, case.slip_speed), key)
                if v is not None:
                    vals.append(float(v))
            out[key][code] = float(np.std(vals, ddof=1)) if len(vals) >= 2 else None
            out[key][f"{code}_values"] = vals
    return out


def toolkit_run(case: FieldBenchCase) -> Callable[[], object]:
    """The toolkit's run of ``case`` as a call: ``drill.simulate`` on ``case.plant`` with
    ``case.drive.controller()`` on the peer's grid (:func:`_toolkit_dt`)."""
    from drill.simulation import simulate

    dt = _toolkit_dt(case)
    ctrl = case.drive.controller()

    def toolkit():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # the layered plant's note on the layering's length change
            return simulate(case.model, controller=ctrl, T=case.T, dt=dt, solver=case.plant,
                            cells=case.cells if case.plant == "pde" else None)
    return toolkit


def field_case_profile(cfg: dict) -> Callable[[], object]:
    """The toolkit run the bench profiles when a field-case figure falls short."""
    return toolkit_run(field_case(cfg))


#: the first toolkit/peer pair taking this many CPU seconds or more is not repeated
REPEAT_BELOW_S = 30.0


def run_field_case(case: FieldBenchCase, repeats: int = 1, log: Callable[[str], None] = lambda m: None) -> dict:
    """Time the toolkit (``drill.simulate`` on ``case.plant`` with ``case.drive.controller()``) and the
    explicit peer on ``case`` in alternation (``repeats`` pairs, one if the first takes
    :data:`REPEAT_BELOW_S` or more) and compare their measures."""
    toolkit = toolkit_run(case)

    def peer():
        return explicit_peer(case.model, case.drive, T=case.T, cells=case.cells)

    log(f"field case: {case.plant} plant against the explicit peer, {case.cells} cells, T = {case.T:g} s")
    iv = interleaved(toolkit, peer, repeats=repeats, keep=True, repeat_below=REPEAT_BELOW_S)
    rt, rp = iv.pop("results")
    mt, mp = (measure_stick_slip(r.t, -r.u, r.y, case.window, case.stick_speed, case.slip_speed).to_dict()
              for r in (rt, rp))
    agree = _agreement(mt, mp)
    return {"case": case.label, "plant": case.plant, "T": case.T, "cells_peer": int(rp.params["cells"]),
            "cells_toolkit": int(rt.params.get("cells", case.cells)) if np.isscalar(rt.params.get("cells"))
            else int(np.sum(rt.params.get("cells"))), "dt_toolkit": float(rt.params["dt"]), "dt_peer": rp.params["dt"],
            "courant_peer": rp.params["courant"], "window": list(case.window), "stick_speed": case.stick_speed,
            "slip_speed": case.slip_speed,
            "toolkit_cpu_s": iv["a_cpu_s"], "peer_cpu_s": iv["b_cpu_s"], "timing": iv,
            "toolkit_loop_cpu_s": rt.params.get("loop_cpu_s"), "peer_loop_cpu_s": rp.params["loop_cpu_s"],
            "measures": {"toolkit": mt, "peer": mp}, "agreement": agree, "sampling": _sampling(mt, mp),
            "max_abs_dz": float(np.max(np.abs(np.interp(rp.t, rt.t, rt.z) - rp.z)))}


def run_long_window(cfg: dict, law: str | None, T: float, window: tuple, sub_window: float,
                    log: Callable[[str], None] = lambda m: None) -> dict:
    """Both codes on the field case of ``cfg`` (``law``) for ``T`` s on the same grid, one run each (CPU
    of the whole call, reported only), measured over ``window``: the measures, their agreement
    (:func:`_agreement`, as the figure's), the spread of the figure's measures over the disjoint windows
    of ``sub_window`` s in ``window`` (:func:`_window_spread`) and the sampling comparison of the long
    window's measures (:func:`_sampling`)."""
    from drill._io import single_threaded

    case = field_case({**cfg, "fc_T": float(T)}, law)
    window = (float(window[0]), float(window[1]))
    if not (0.0 <= window[0] < window[1] <= case.T):
        raise ValueError(f"fc_long_window must satisfy 0 <= t0 < t1 <= fc_long_T = {case.T:g}, got {window}")
    case = replace(case, window=window)
    log(f"field case, long window: both codes for T = {case.T:g} s, measures over {window}")
    runs, cpu = {}, {}
    with single_threaded():
        for code, fun in (("toolkit", toolkit_run(case)),
                          ("peer", lambda: explicit_peer(case.model, case.drive, T=case.T, cells=case.cells))):
            runs[code], cpu[code], _ = cpu_time(fun)
    m = {k: measure_stick_slip(r.t, -r.u, r.y, window, case.stick_speed, case.slip_speed).to_dict()
         for k, r in runs.items()}
    spread = _window_spread(runs, case, window, sub_window)
    return {"T": case.T, "window": list(window), "cells": case.cells, "toolkit_cpu_s": cpu["toolkit"],
            "peer_cpu_s": cpu["peer"], "measures": m, "agreement": _agreement(m["toolkit"], m["peer"]),
            "sampling": _sampling(m["toolkit"], m["peer"]), "window_spread": spread}


def field_case_figure(cfg: dict, log: Callable[[str], None]) -> dict:
    """The section "field_case" of ``drill bench``: entries for ``bench.json`` (the case of ``fc_law`` and,
    below f_rat = 1, the second law ``fc_second_law`` as ``field_case_<law>_*``; with ``fc_long_T`` the
    long window of the first law, :func:`run_long_window` over ``fc_long_window``, under
    ``field_case["long"]`` with the keys ``field_case_long_agreement``, ``field_case_long_window``, and the
    first law's sampling comparison also against the long runs' window-to-window spread)."""
    out = {}
    laws = [cfg.get("fc_law", "linear")]
    second = cfg.get("fc_second_law", "stribeck")
    if second and second != laws[0] and float(cfg.get("fc_f_rat", 1.0)) != 1.0:
        laws.append(second)
    for i, law in enumerate(laws):
        sec = run_field_case(field_case(cfg, law), repeats=int(cfg.get("fc_repeats", 1)), log=log)
        sec["law"] = law
        pre = "field_case" if i == 0 else f"field_case_{law}"
        out.update({pre: sec, f"{pre}_ratio_vs_explicit": sec["toolkit_cpu_s"] / sec["peer_cpu_s"],
                    f"{pre}_realtime_factor": sec["T"] / sec["toolkit_cpu_s"]})
        if i == 0 and cfg.get("fc_long_T"):
            long = run_long_window(cfg, law, cfg["fc_long_T"], tuple(cfg["fc_long_window"]),
                                   sec["window"][1] - sec["window"][0], log)
            sec["long"] = long
            sp = long["window_spread"]
            sec["sampling"] = _sampling(sec["measures"]["toolkit"], sec["measures"]["peer"], spread=sp)
            out.update({"field_case_long_agreement": long["agreement"]["worst"],
                        "field_case_long_window": long["window"]})
    return out


def _prefixes(d: dict) -> list[str]:
    return [k for k in d if (k == "field_case" or (k.startswith("field_case_") and isinstance(d[k], dict)
                                                   and "agreement" in d[k]))]


def field_case_rows(d: dict, add) -> None:
    """The field case's lines of the figures table (one block per law)."""
    for pre in _prefixes(d):
        _case_rows(d, pre, add)


def _case_rows(d: dict, pre: str, add) -> None:
    s = d[pre]
    T = FIELD_TARGETS
    ratio, rtf, ag = d[f"{pre}_ratio_vs_explicit"], d[f"{pre}_realtime_factor"], s["agreement"]
    sp = s["timing"].get("ratio_spread")
    spread = f"; pairs {sp[0]:.3g}–{sp[1]:.3g}" if sp and s["timing"]["repeats"] > 1 else ""
    law = f", {s['law']} drop" if s.get("law") else ""
    add("25", f"field case{law}, {s['T']:g} s simulated, {s['plant']} plant / explicit peer, CPU ({s['cells_peer']} cells)",
        f"≤ {T['field_case_ratio_vs_explicit']:g}",
        f"{ratio:.3g}: toolkit {s['toolkit_cpu_s']:.3g} s, peer {s['peer_cpu_s']:.3g} s{spread}",
        ratio <= T["field_case_ratio_vs_explicit"])
    add("25", f"field case{law}: real-time factor of the toolkit (simulated time / CPU)",
        f"≥ {T['field_case_realtime_factor']:g} (goal)", f"{rtf:.3g}", rtf >= T["field_case_realtime_factor"])
    ok = ag["worst"] <= T["field_case_agreement"]
    verdict = "" if ok else f"fails (worst above {100 * T['field_case_agreement']:g} %): "
    add("25", f"field case{law}: band, period and stuck fraction, toolkit against the peer "
        f"({s['T']:g} s, window {s['window'][0]:g}–{s['window'][1]:g} s)", "within 10 %",
        f"{verdict}worst {100 * ag['worst']:.3g} % (band ends {100 * ag['torque_min']:.2g} / {100 * ag['torque_max']:.2g} %, "
        f"period {100 * ag['period']:.2g} %, slip onsets {100 * ag.get('onset_period', 0.0):.2g} %, stuck fraction "
        f"{100 * ag['stuck_fraction']:.3g} %)", ok)
    if "sampling" in s:
        add("25", f"field case{law}: sampling uncertainty of the {s['T']:g} s measures (reported, not a target)", "–",
            _sampling_text(s["sampling"]), None)
    lw = s.get("long")
    if lw:
        la = lw["agreement"]
        add("25", f"field case{law}: long window, both codes {lw['T']:g} s at {lw['cells']} cells, measures over "
            f"{lw['window'][0]:g}–{lw['window'][1]:g} s (reported, not a target)", "–",
            f"worst {100 * la['worst']:.3g} % (band ends {100 * la['torque_min']:.2g} / {100 * la['torque_max']:.2g} %, "
            f"period {100 * la['period']:.2g} %, slip onsets {100 * la['onset_period']:.2g} %, stuck fraction "
            f"{100 * la['stuck_fraction']:.3g} %); {_sampling_text(lw['sampling'], spread=False)}; CPU toolkit "
            f"{lw['toolkit_cpu_s']:.3g} s, peer {lw['peer_cpu_s']:.3g} s", None)


def _pm(v, e, spec=".3f") -> str:
    return "–" if v is None else (format(v, spec) + ("" if e is None else " ± " + format(e, spec)))


def _sampling_text(sm: dict, spread: bool = True) -> str:
    """The stuck fraction of both codes ± standard error (whole cycles), the difference in combined
    errors and the verdict (within SAMPLING_Z), and against the window-to-window spread when present."""
    e = sm["stuck_fraction"]
    txt = (f"stuck fraction toolkit {_pm(e['toolkit'], e['toolkit_se'])} ({e['toolkit_cycles']} cycles), "
           f"peer {_pm(e['peer'], e['peer_se'])} ({e['peer_cycles']} cycles)")
    if e.get("z_se") is not None:
        txt += (f": |Δ| = {abs(e['difference']):.3f} = {e['z_se']:.2g} × the combined SE, "
                f"{'within' if e['within_se'] else 'outside'} {SAMPLING_Z:g} SE")
    if e.get("z_batch") is not None:
        txt += (f"; batch-means SE ±{e['toolkit_se_batch']:.3f} / ±{e['peer_se_batch']:.3f}: |Δ| = {e['z_batch']:.2g} × "
                f"combined, {'within' if e['within_batch'] else 'outside'} {SAMPLING_Z:g}")
    if spread and e.get("z_spread") is not None:
        txt += (f"; window-to-window spread of the long runs ±{e['toolkit_spread']:.3f} / ±{e['peer_spread']:.3f}: "
                f"|Δ| = {e['z_spread']:.2g} × combined, {'within' if e['within_spread'] else 'outside'} {SAMPLING_Z:g}")
    p = sm["onset_period"]
    if p.get("z_se") is not None:
        txt += (f"; onset period {_pm(p['toolkit'], p['toolkit_se'], '.2f')} / {_pm(p['peer'], p['peer_se'], '.2f')} s, "
                f"|Δ| = {p['z_se']:.2g} × combined SE")
    return txt


def field_case_markdown(d: dict, fmt) -> list[str]:
    """The section's Markdown (one block per law)."""
    pres = _prefixes(d)
    if not pres:
        return []
    L = ["## 25. Field case: the toolkit against the explicit peer (the published method)\n"]
    for pre in pres:
        L += _case_markdown(d[pre], fmt)
    return L


def _case_markdown(s: dict, fmt) -> list[str]:
    L = [f"Case: {s['case']}; T = {s['T']:g} s; toolkit `drill.simulate(..., solver=\"{s['plant']}\")` with "
         f"{s['cells_toolkit']} cells, dt {s['dt_toolkit']:.4g} s; explicit peer (first-order upwind on the Riemann "
         f"invariants, Karnopp clipping, `drill.bench.explicit_peer`) with {s['cells_peer']} cells, dt "
         f"{s['dt_peer']:.4g} s (Courant {s['courant_peer']:.3f}).  CPU of whole calls, {s['timing']['repeats']} "
         f"alternating pair(s), one BLAS thread.  Measures over t ∈ [{s['window'][0]:g}, {s['window'][1]:g}] s, "
         f"stuck: |bit speed| ≤ {s['stick_speed']:.3g} rad/s, a slip ends a stick at {s.get('slip_speed', 0.0):.3g} rad/s "
         "(`drill.metrics.measure_stick_slip`).\n",
         "| run | CPU [s] | loop CPU [s] | torque min [N m] | torque max [N m] | mean [N m] | period [s] | "
         "slip onsets every [s] | stuck fraction |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for key, cpu, loop in (("toolkit", s["toolkit_cpu_s"], s.get("toolkit_loop_cpu_s")),
                           ("peer", s["peer_cpu_s"], s.get("peer_loop_cpu_s"))):
        m = s["measures"][key]
        L.append(f"| {key} | {fmt(cpu)} | {fmt(loop)} | {fmt(m['torque_min'], '.5g')} | {fmt(m['torque_max'], '.5g')} | "
                 f"{fmt(m['torque_mean'], '.5g')} | {fmt(m['period'], '.3g')} | {fmt(m.get('onset_period'), '.3g')} | "
                 f"{fmt(m['stuck_fraction'], '.3f')} |")
    L.append(f"\nmax|Δz| (top speed, toolkit − peer on the peer's times) = {fmt(s.get('max_abs_dz'), '.2e')} rad/s.\n")
    ag = s["agreement"]
    if ag["worst"] > FIELD_TARGETS["field_case_agreement"]:
        L.append(f"The {s['T']:g} s figure fails: the worst relative difference is {100 * ag['worst']:.3g} % "
                 f"(target {100 * FIELD_TARGETS['field_case_agreement']:g} %).\n")
    if "sampling" in s:
        L.append(f"Sampling uncertainty (reported, not a target; standard errors over whole cycles, "
                 f"`drill.metrics.cycle_statistics`): {_sampling_text(s['sampling'])}.\n")
    lw = s.get("long")
    if lw:
        L += [f"Long window (reported, not a target): both codes for {lw['T']:g} s on the same grid ({lw['cells']} cells), "
              f"one run each, measures over t ∈ [{lw['window'][0]:g}, {lw['window'][1]:g}] s; worst relative difference "
              f"{100 * lw['agreement']['worst']:.3g} %.\n",
              "| run | CPU [s] | torque min [N m] | torque max [N m] | period [s] | slip onsets every [s] | "
              "stuck fraction ± SE | batch-means SE | cycles | stuck time per cycle: mean, min–max [s] | lag-1 corr. |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|"]
        for key in ("toolkit", "peer"):
            m, du = lw["measures"][key], lw["measures"][key]["stuck_durations"]
            dur = f"{np.mean(du):.2f}, {min(du):.2f}–{max(du):.2f}" if du else "–"
            L.append(f"| {key} | {fmt(lw[f'{key}_cpu_s'])} | {fmt(m['torque_min'], '.5g')} | {fmt(m['torque_max'], '.5g')} | "
                     f"{fmt(m['period'], '.3g')} | {_pm(m['onset_period'], m['onset_period_se'], '.3g')} | "
                     f"{_pm(m['stuck_fraction'], m['stuck_fraction_se'])} | {fmt(m.get('stuck_fraction_se_batch'), '.3f')} | "
                     f"{m['n_cycles']} | {dur} | "
                     f"{fmt(m.get('stuck_lag1_correlation'), '.2f')} |")
        sp = lw["window_spread"]
        vals = lambda k: ", ".join(f"{v:.3f}" for v in sp["stuck_fraction"][f"{k}_values"])
        L.append(f"\nStuck fraction on the {sp['windows']} disjoint {sp['length']:g} s windows of the long window: "
                 f"toolkit {vals('toolkit')} (sd {fmt(sp['stuck_fraction']['toolkit'], '.3f')}); peer {vals('peer')} "
                 f"(sd {fmt(sp['stuck_fraction']['peer'], '.3f')}).\n")
    return L
