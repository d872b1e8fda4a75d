"""The report of ``drill bench``: the figures table with its verdicts, and the Markdown.

:func:`figures` turns a bench result dictionary (``bench.json``) into the figures table,
each figure judged against :data:`drill.bench.cases.TARGETS`; :func:`render_markdown` writes
the tables of every section; :class:`BenchReport` is what :func:`drill.bench.harness.run_bench` returns.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drill.bench.cases import FIGURES, MOL_CAP_S, TARGETS, Figure

__all__ = ["BenchReport", "render_markdown", "figures", "status", "fmt"]


def status(ok) -> str:
    """The verdict of a figure: "n/a" (reported only), "PASS" or "FALL SHORT"."""
    if ok is None:
        return "n/a"
    return "PASS" if ok else "FALL SHORT"


@dataclass
class BenchReport:
    """The measured figures (``data``, as written to ``bench.json``) and the output paths."""

    data: dict
    json_path: Path
    md_path: Path
    md_text: str = field(default="", repr=False)

    def markdown(self) -> str:
        """The Markdown report (as written to ``bench.md``)."""
        return self.md_text or render_markdown(self.data)


def fmt(x, spec=".3g", none="–") -> str:
    """``x`` formatted with ``spec``; ``none`` for None and non-finite numbers."""
    if x is None:
        return none
    if isinstance(x, float) and not math.isfinite(x):
        return none
    if isinstance(x, (int, float, np.floating)):
        return format(float(x), spec)
    return str(x)


def render_markdown(d: dict) -> str:
    """Markdown tables of a bench result dictionary."""
    m = d.get("machine", {})
    L: list[str] = []
    L.append(f"# drill bench ({d.get('scale', '?')})\n")
    L.append(f"Command: `{d.get('command', '?')}`  ")
    L.append(f"Date: {m.get('date_utc', '?')}; machine: {m.get('nproc', '?')} cores, {m.get('cpu_model', '?')}; "
             f"load average at start {m.get('load_average', '?')}; Python {m.get('python', '?')}, numpy "
             f"{m.get('numpy', '?')}, scipy {m.get('scipy', '?')}; commit {m.get('git_commit', '?')}  ")
    blas = m.get("blas")
    if blas:
        L.append("BLAS: " + "; ".join(f"{b.get('internal_api', '?')} {b.get('version', '?')} "
                                      f"({b.get('num_threads', '?')} threads, {b.get('threading_layer', '?')})"
                                      for b in blas) + "  ")
    if d.get("finished_utc"):
        L.append(f"Total run time {fmt(d.get('total_wall_s'), '.1f')} s wall.")
    L.append("")
    L.append("CPU = `time.process_time()` of the process, the median of 3 runs for runs under 1 s, one BLAS "
             "thread (`drill.bench.timing`). Ratios are toolkit/peer (< 1: the toolkit is faster), both measured "
             "in this run; figure 1b from alternating toolkit and peer runs (median ratio, spread in section 1).\n")
    L.append("| # | figure | target | measured | status |")
    L.append("|---|---|---|---|---|")
    for f in d.get("figures", []):
        L.append(f"| {f['id']} | {f['name']} | {f['target']} | {f['measured']} | {f['status']} |")
    L.append("")
    ol = d.get("openloop")
    if ol:
        L.append("## 1. Open loop: accuracy per cost\n")
        r = ol.get("reference", {})
        L.append(f"Reference: `drill.numerics.characteristics.simulate` ({r.get('scheme')}, dt = {r.get('dt')}); "
                 f"its distance to dt = {r.get('check_dt')} is {fmt(r.get('check_diff'), '.1e')}.  Error = sup over "
                 f"the output times (accepted RK steps for the peer, every step for the toolkit) of |y − y_ref|.\n")
        L.append("| method | setting | CPU [s] | wall [s] | steps | error | note |")
        L.append("|---|---|---:|---:|---:|---:|---|")
        for row in ol.get("mol_ladder", []):
            L.append(f"| paper MOL (RK23) | N = {row['N']}, rtol {row['rtol']:g}, ε {row['eps']:g} | {fmt(row['cpu_s'])} | "
                     f"{fmt(row['wall_s'])} | {row['steps']} | {fmt(row.get('error'), '.2e')} | {row.get('note', '')} |")
        for row in ol.get("toolkit_ladder", []):
            s = row["settings"]
            L.append(f"| toolkit PDE (`drill.simulate`) | {s['cells']} cells, dt {s['dt']:.4g}, {s['scheme']} | "
                     f"{fmt(row['cpu_s'])} | {fmt(row['wall_s'])} | {row['steps']} | {fmt(row['error'], '.2e')} | |")
        for row in ol.get("characteristics", []):
            L.append(f"| toolkit characteristics (extra) | dt {row['dt']:g}, {row['scheme']} | {fmt(row['cpu_s'])} | "
                     f"{fmt(row['wall_s'])} | {row['steps']} | {fmt(row['error'], '.2e')} | |")
        ex = ol.get("mol_next")
        if ex:
            L.append(f"\nPeer's next rung: {ex.get('text')}")
        mb = ol.get("mol_best")
        if mb:
            L.append(f"\nPeer's smallest error within {MOL_CAP_S:g} s: {fmt(mb.get('error'), '.2e')} "
                     f"(N = {mb.get('N')}, rtol {mb.get('rtol')}, ε {mb.get('eps')}, {fmt(mb.get('cpu_s'))} s CPU).")
        L.append("")
    fu = d.get("funnel")
    if fu:
        L.append("## 2. The paper's funnel cases end to end\n")
        for key, title in (("l1", "ℓ = 1, T = 10"), ("l10", "ℓ = 10, T = 100")):
            s = fu.get(key)
            if not s:
                continue
            plant_txt = ("characteristic-grid plant, `solver=\"characteristics\"`: exact transport, F_d by splitting, "
                         "N = ω/dt" if s.get("plant") == "characteristics" else "PDE fast path")
            L.append(f"**{title}** (`drill.presets.paper({1.0 if key == 'l1' else 10.0})`, implicit (FC), "
                     f"{plant_txt}).  Reference: {s.get('reference', '?')}.  Criterion: {s.get('criterion', '?')}\n")
            L.append("| cells | dt | CPU [s] | wall [s] | y(T) | max\\|e\\| | sup\\|y − y_ref\\| (at t) | "
                     "rel. L2 | sup\\|Δy\\| to next | order | meets |")
            L.append("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
            for row in s.get("ladder", []):
                L.append(f"| {row['cells']} | {row['dt']:.4g} | {fmt(row['cpu_s'])} | {fmt(row['wall_s'])} | "
                         f"{fmt(row['y_T'], '.6f')} | {fmt(row['max_abs_e'], '.5f')} | {fmt(row.get('err_ref'), '.2e')} "
                         f"({fmt(row.get('err_ref_at'), '.4g')}) | {fmt(row.get('err_ref_l2_rel'), '.1e')} | "
                         f"{fmt(row.get('diff_next'), '.2e')} | {fmt(row.get('order'), '.2f')} | "
                         f"{'yes' if row.get('meets') else 'no'} |")
            sp = s.get("split")
            if sp:
                L.append(f"\nWhich refinement matters (from {sp['base']['cells']} cells, dt {sp['base']['dt']:.4g}): "
                         f"doubling the cells changes y by sup {fmt(sp['cells_x2']['sup_diff'], '.2e')} "
                         f"(at t = {fmt(sp['cells_x2']['at'], '.4g')}), halving dt by sup "
                         f"{fmt(sp['dt_half']['sup_diff'], '.2e')} (at t = {fmt(sp['dt_half']['at'], '.4g')}).")
            ch = s.get("chosen")
            if ch:
                L.append(f"\nChosen (coarsest rung meeting the criterion): {ch['cells']} cells, dt {ch['dt']:.4g}: "
                         f"{fmt(ch['cpu_s'])} s CPU, {fmt(ch['wall_s'])} s wall (median of {ch['runs']})"
                         f"{'; this rung is part of the reference, so the check is weaker' if ch['in_reference'] else ''}.\n")
            else:
                L.append("\nChosen: no rung met the criterion.\n")
        for key, title in (("mol_l1", "ℓ = 1"), ("mol_l10", "ℓ = 10"), ("mol_l10_rtol1e-4", "ℓ = 10")):
            s = fu.get(key)
            if s:
                L.append(f"Paper's method, {title} ({s.get('setting')}): reached t = {fmt(s.get('reached'), '.4g')} of "
                         f"{s.get('T')} in {fmt(s.get('cpu_s'))} s CPU ({s.get('message')}); max|e| = "
                         f"{fmt(s.get('max_abs_e'), '.4f')}, funnel {'held' if s.get('held') else 'NOT held'}; "
                         f"y(T) = {fmt(s.get('y_T'), '.5f')}, sup|y − y_ref| = {fmt(s.get('err_ref'), '.2e')} "
                         f"against the toolkit's reference.  ")
        L.append("")
    ps = d.get("per_step")
    if ps:
        L.append("## 3. Per-step cost of the fast path\n")
        L.append(f"{ps.get('steps')} implicit Euler steps, dt = {ps.get('dt')}, open-loop string with initial "
                 f"velocity {ps.get('initial_velocity')}, u = −min(t, 1); timing: {ps.get('timing_source')}.\n")
        L.append("| friction | cells | loop CPU [s] | ns per cell-step | newton_iterations/step (simulator's count) |")
        L.append("|---|---:|---:|---:|---:|")
        for row in ps.get("rows", []):
            L.append(f"| {row['case']} | {row['cells']:,} | {fmt(row['loop_cpu_s'])} | {fmt(row['ns_per_cell_step'], '.1f')} "
                     f"| {fmt(row.get('newton_per_step'), '.2f')} |")
        L.append(f"\nLog-log slope of loop time vs N (Coulomb bit): {fmt(ps.get('scaling_slope'), '.3f')}; "
                 f"distributed Coulomb: {fmt(ps.get('scaling_slope_distributed'), '.3f')}.\n")
        dl = ps.get("distributed_long")
        if dl:
            L.append(f"Diagnostic: the distributed-Coulomb string at {dl['cells']:,} cells over {dl['steps']} steps "
                     f"costs {fmt(dl['ns_per_cell_step'], '.1f')} ns per cell-step (simulator's Newton count "
                     f"{dl.get('newton_iterations')}).\n")
    rp = d.get("resolvent_paths")
    if rp:
        L.append("## 4. Resolvent paths: clarabel against fast on the same steps\n")
        L.append("| case | steps | fast CPU [s] | clarabel CPU [s] | clarabel/fast | max\\|Δy\\| | max\\|Δz\\| |")
        L.append("|---|---:|---:|---:|---:|---:|---:|")
        for row in rp.get("rows", []):
            L.append(f"| {row['case']} | {row['steps']} | {fmt(row['fast_cpu_s'])} | {fmt(row['clarabel_cpu_s'])} | "
                     f"{fmt(row['ratio'], '.1f')} | {fmt(row['max_dy'], '.1e')} | {fmt(row['max_dz'], '.1e')} |")
        L.append("")
    sc = d.get("siconos")
    if sc:
        L.append("## 5. Siconos\n")
        if sc.get("available"):
            L.append(f"Siconos {sc.get('version')}: {sc.get('setting')}; loop {fmt(sc.get('siconos_per_step_us'), '.1f')} "
                     f"µs/step (wall; CPU {fmt(sc.get('siconos_cpu_per_step_us'), '.1f')}), toolkit "
                     f"{fmt(sc.get('toolkit_per_step_us'), '.2f')} µs/step (CPU, same grid and dt); "
                     f"max|Δy| = {fmt(sc.get('max_dy'), '.1e')}.  siconos_ratio = toolkit/Siconos per step = "
                     f"{fmt(sc.get('ratio'), '.4f')}.\n")
        else:
            L.append(f"Skipped: {sc.get('reason')}\n")
    lf = d.get("layered_funnel")
    if lf:
        L += _layered_funnel_markdown(lf)
    for fig in FIGURES:
        if fig.markdown:
            L += Figure.resolve(fig.markdown)(d, fmt)
    rs = d.get("resolvent_solves")
    if rs:
        from drill.bench.resolvent_solves import render_resolvent_solves

        L.append("## Resolvent solves of `monotone`: clarabel against the closed forms\n")
        L.append("CPU per solve (median), clarabel built once and re-solved with a new x; × fast = ratio to "
                 "the closed form / LU solve of the same case and size; max err of the raw value against the "
                 "exact (polished) resolvent.\n")
        L += render_resolvent_solves(rs.get("rows", []), fmt)
        L.append("")
    sf = d.get("shortfalls", [])
    L.append("## Figures that fall short\n")
    if not sf:
        L.append("None.\n")
    for s in sf:
        L.append(f"**{s['figure']}** — {s['what']}.  {s.get('limit', '')}\n")
        if s.get("profile"):
            L.append("| function | calls | own [s] | share | cumulative [s] |")
            L.append("|---|---:|---:|---:|---:|")
            for p in s["profile"]:
                L.append(f"| `{p['function']}` | {p['calls']} | {p['own_s']:.3f} | {100 * p['own_share']:.0f} % | "
                         f"{p['cum_s']:.3f} |")
            L.append("")
    if d.get("errors"):
        L.append("## Errors\n")
        for k, v in d["errors"].items():
            L.append(f"* {k}: {v}")
    return "\n".join(L) + "\n"


def _layered_funnel_markdown(s: dict) -> list[str]:
    L = ["## 6. Funnel loop on sections: layered exact transport against the PDE plant\n"]
    r = s.get("reference", {})
    L.append(f"Case: {s.get('case')}.  Reference: {r.get('text')} ({r.get('cells')} cells), estimated error "
             f"{fmt(r.get('estimated_error'), '.1e')}; max|y_R| = {fmt(s.get('y_max'), '.4f')}, 1 % = "
             f"{fmt(s.get('target_error'), '.4f')}.  Error = sup over each run's grid of |y − y_R|; CPU = whole "
             "call (setup included), median of 3 under 1 s.\n")
    L.append("| plant | cells | steps | CPU [s] | sup\\|y − y_R\\| | % of max\\|y\\| | order | funnel held |")
    L.append("|---|---:|---:|---:|---:|---:|---:|---|")
    names = {"layered": "layered (`solver=\"layered\"`)", "pde": "PDE, dt = Δξ/c", "pde_dt/4": "PDE, dt = Δξ/(4c)"}
    for key, lad in s.get("ladders", {}).items():
        for row in lad.get("rows", []):
            L.append(f"| {names.get(key, key)} | {row['cells']} | {row['steps']} | {fmt(row['cpu_s'])} | "
                     f"{fmt(row['error'], '.3e')} | {fmt(100 * row['error_rel'], '.2f')} | {fmt(row.get('order'), '.2f')} | "
                     f"{'yes' if row.get('funnel_held') else 'no'} |")
    c = s.get("cpu_at_target", {})
    L.append(f"\nCPU to reach 1 % of max|y| (log-log interpolation on the ladder): layered {fmt(c.get('layered'), '.4f')} s, "
             f"PDE plant (cheaper ladder) {fmt(c.get('pde'), '.4f')} s; ratio PDE/layered {fmt(s.get('ratio'), '.1f')}.\n")
    return L


def figures(d: dict) -> list[dict]:
    """The figures table of a bench result dictionary: id, name, target, measured and the verdict
    (PASS / FALL SHORT against :data:`drill.bench.cases.TARGETS`, n/a for reported figures)."""
    F: list[dict] = []

    def add(fid, name, target, measured, ok):
        F.append({"id": fid, "name": name, "target": target, "measured": measured, "status": status(ok)})

    if "openloop_error" in d:
        e, c = d["openloop_error"], d["openloop_cpu_s"]
        s = d["openloop_settings"]
        add("1a", "open loop: error ≤ 1e-3 within 0.05 s CPU", "error ≤ 1e-3 in ≤ 0.05 s",
            f"{e:.2e} in {c:.3f} s ({s['cells']} cells, dt {s['dt']:.4g}, {s['scheme']})",
            e <= TARGETS["openloop_error"] and c <= TARGETS["openloop_cpu_s"])
    if "openloop_ratio_vs_mol" in d:
        vs = d["openloop"].get("vs_mol", {})
        mb = vs.get("mol") or {}
        tk = vs.get("toolkit") or {}
        ratio = d["openloop_ratio_vs_mol"]
        meas = (f"ratio {ratio:.4f}: peer {mb.get('error', float('nan')):.2e} in {mb.get('cpu_s', float('nan')):.2f} s "
                f"(N = {mb.get('N')}, rtol {mb.get('rtol')}, ε {mb.get('eps')}), toolkit {tk.get('error', float('nan')):.2e} in "
                f"{tk.get('cpu_s', float('nan')):.3f} s") if ratio is not None else "toolkit did not reach it"
        iv = vs.get("interleaved")
        if ratio is not None and iv and iv.get("ratio_spread"):
            lo, hi = iv["ratio_spread"]
            meas += f"; {iv['repeats']} alternating runs, pairwise ratios {lo:.4f}–{hi:.4f}"
        add("1b", "open loop: CPU toolkit/peer at the peer's smallest error (≤ 60 s)", "≤ 0.01", meas,
            ratio is not None and ratio <= TARGETS["openloop_ratio_vs_mol"])
    fu = d.get("funnel", {})
    for key, tgt, name in (("l1", TARGETS["funnel_l1_s"], "funnel ℓ = 1, T = 10, converged resolution"),
                           ("l10", TARGETS["funnel_l10_s"], "funnel ℓ = 10, T = 100, converged resolution")):
        if key in fu:
            ch = fu[key].get("chosen")
            fin = fu[key]["ladder"][-1] if fu[key].get("ladder") else {}
            meas = (f"{ch['cpu_s']:.2f} s CPU ({ch['cells']} cells, dt {ch['dt']:.4g}"
                    f"{', part of the reference' if ch['in_reference'] else ''})") if ch else (
                f"no rung met the criterion (finest, {fin.get('cells')} cells in {fin.get('cpu_s', 0):.2f} s: "
                f"sup|y − y_ref| = {fin.get('err_ref', float('nan')):.2e} at t = {fin.get('err_ref_at', float('nan')):.4g}, "
                f"rel. L2 {fin.get('err_ref_l2_rel', float('nan')):.1e})")
            add("2", name, f"≤ {tgt:g} s", meas, bool(ch) and ch["cpu_s"] <= tgt)
    for key, name in (("mol_l1", "paper's method, funnel ℓ = 1 (reported)"),
                      ("mol_l10", "paper's method, funnel ℓ = 10 (reported)"),
                      ("mol_l10_rtol1e-4", "paper's method, funnel ℓ = 10, rtol 1e-4 (reported)")):
        if key in fu:
            s = fu[key]
            add("2", name, f"report progress within {s['cap_s']:g} s",
                f"reached t = {s['reached']:.4g} of {s['T']:g} in {s['cpu_s']:.2f} s, funnel "
                f"{'held' if s['held'] else 'NOT held'} (max|e| = {s['max_abs_e']:.3f})", None)
    if d.get("scaling_slope") is not None:
        add("3", "per-step cost: log-log slope of loop time vs N (1e3 … 1e6)" if 1_000_000 in
            [r["cells"] for r in d["per_step"]["rows"]] else "per-step cost: log-log slope (N = 1e6 not run)",
            "≤ 1.1", f"{d['scaling_slope']:.3f}", d["scaling_slope"] <= TARGETS["scaling_slope"])
    if d.get("ns_per_cell_step_1e5") is not None:
        v = d["ns_per_cell_step_1e5"]
        add("3", "ns per cell-step at N = 1e5, Coulomb bit", "≤ 60 ns", f"{v:.1f} ns",
            v <= TARGETS["ns_per_cell_step_1e5"])
    if d.get("ns_per_cell_step_distributed_coulomb_1e5") is not None:
        v = d["ns_per_cell_step_distributed_coulomb_1e5"]
        b = d.get("ns_per_cell_step_1e5")
        add("3", "ns per cell-step at N = 1e5, Coulomb at every node", "≤ 10 × the Coulomb-bit figure",
            f"{v:.1f} ns ({v / b:.1f} ×)" if b else f"{v:.1f} ns",
            bool(b) and v <= TARGETS["distributed_factor"] * b)
    if d.get("clarabel_over_fast") is not None:
        add("4", "clarabel vs fast on the same steps", "identical to 1e-7; ratio reported",
            f"max|Δy| = {d['clarabel_max_dy']:.1e}; clarabel/fast = {d['clarabel_over_fast']:.1f}",
            d["clarabel_max_dy"] <= TARGETS["clarabel_identical"])
    if "siconos" in d:
        s = d["siconos"]
        add("5", "Siconos, same system, per-step time (toolkit/Siconos)", "reported (optional)",
            f"{s['ratio']:.4f} (max|Δy| = {s['max_dy']:.1e})" if s.get("available") else f"skipped: {s.get('reason')}",
            None)
    if "layered_funnel" in d:
        s = d["layered_funnel"]
        c = s.get("cpu_at_target", {})
        ratio = s.get("ratio")
        meas = (f"ratio {ratio:.1f}: layered {c['layered']:.4f} s, PDE plant {c['pde']:.4f} s" if ratio is not None
                else "not bracketed: " + ", ".join(f"{k} {'did not reach 1 %' if c.get(k) is None else f'{c[k]:.4f} s'}"
                                                   for k in ("layered", "pde")) + " on its ladder")
        add("6", "funnel loop on sections (pipe + collars, F_d): CPU to 1 % of max|y|, PDE plant/layered",
            f"≥ {TARGETS['layered_funnel_ratio']:g}", meas,
            ratio is not None and ratio >= TARGETS["layered_funnel_ratio"])
    for fig in FIGURES:                     # the registered figure sections
        if fig.rows:
            n0 = len(F)
            Figure.resolve(fig.rows)(d, add)
            for row in F[n0:]:
                row["section"] = fig.section
    return F
