"""Reproduce the simulations of §5 (ℓ = 1 and ℓ = 10, Table 1) and write figures and data;
:func:`paper_report` (``drill report``) runs both lengths × both controller modes into one report.

    python -m drill.studies.reproduce --length 1 --out results/paper-l1 [--mode oracle|measured] [--k K]
        [--quick] [--solver NAME] [--damping auto|on|off]

writes ``DIR/summary.json`` (funnel_held, max_abs_e, y_final, T, dt, cells, mode, wall_s, ...),
``DIR/result.npz`` (arrays t, y, z, u, v, e, w, psi, I) and PNG figures (y against y_ref, w
inside ±ψ, u and v, I, e; see :mod:`drill.plotting.funnel`).

Measured mode with the paper's k = 1 violates k > 2‖ψ‖∞/c (threshold ≈ 43.7 for ℓ = 1: ψ lives
on [−ω, ∞) and ψ(−1) = 8e + 0.1): :func:`reproduce_paper` raises the controller's ValueError and
the command prints it; pass ``--k`` above the threshold to run it.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from drill.presets import paper as paper_preset
from drill._io import FIGURE_FORMATS, atomic_write, dump_json, output_lock, output_set, progress_bar, provenance, show_path
from drill.control.closed_loop import funnel_check, simulate_closed_loop
from drill.errors import SolverFailure

__all__ = ["reproduce_paper", "paper_report", "main"]

PAPER_NOTES = [
    "Table 1 gives v_hat = 1; the formula v_hat = G phi_xi(0,0) - v0(0)/c gives 0 for zero data (preset uses 1).",
    "The bump printed in §5, exp(-1/(tau(1-tau))), has p(0) = 0 and max e^-4, contradicting p(0) = 1 of §4 "
    "(preset uses the §5 bump; the library default has p(0) = 1).",
    "(FC) has dI/dt = -alpha I - beta(v(t) - v(t-2 omega)); the display (4.3) prints +beta; (FC) is used.",
    "For l = 10 the paper uses alpha = beta = 1.2, not the values of Theorem 4.1 (warning issued).",
    "The bit law of §5 is not monotone (Stribeck dip): Assumption 4.1 (i) fails (warning issued).",
    "Table 1's k = 1 is below the measured-mode threshold 2 sup psi / c over [-omega, inf): "
    "the paper's simulation used the true y(t - omega) (oracle mode).",
]


def reproduce_paper(length: float = 1.0, mode: str = "oracle", out: str | Path | None = None,
                    quick: bool = False, k: float | None = None, solver: str | None = None,
                    figures: bool = True, damping: bool | None = None) -> dict:
    """Run the §5 simulation for ``length`` (1 or 10) and write results to ``out``.

    ``quick`` halves the resolution in time and space (for smoke tests).  ``k`` overrides the
    paper's k = 1 (needed for ``mode="measured"``).  ``solver``: "pde" (default for oracle) or
    "characteristics" (default, and required, for measured mode).  ``damping``: keep Table 1's
    F_d = 0.3 arctan; default (None) True on the PDE and False on the characteristics solver (the
    exact Riemann-invariant loop, F_d = 0, where the measured reconstruction is exact; recorded in
    the summary's ``note``); ``damping=True`` with the characteristics solver runs the
    characteristic grid with damping.  Returns the summary dict (also written to
    ``out/summary.json``).

    Raises ValueError (with the controller's message) when the configuration violates a hypothesis
    the controller checks, e.g. measured mode with k below the threshold.  If the loop stops with a
    :class:`~drill.control.funnel.FunnelViolation` (e.g. measured mode with k = 50: the damping defect of the
    reconstruction, up to ωF_dmax ≈ 0.47, exceeds ψ → 0.1), the partial result is written and the
    summary has ``funnel_held = False`` and ``failure`` = the message.
    """
    length = float(length)
    if out is None:
        out = Path("results") / f"paper-l{int(length)}" if length.is_integer() else Path("results") / "paper"
    out = Path(out)
    from drill.control.funnel import FunnelViolation

    if solver is None:
        solver = "characteristics" if mode == "measured" else "pde"
    model, ctrl, cfg = paper_preset(length=length, mode=mode, k=k)
    if damping is None:
        damping = solver != "characteristics"
    note = None
    if not damping:
        from drill.model.drill_string import DrillString

        model = DrillString(model.length, 1.0, 1.0, model.bit_inertia, model.Gamma, model.bit_friction)
        note = "distributed friction F_d of Table 1 dropped (F_d = 0: exact characteristics, exact reconstruction)"
    ctrl.bind(model, T=cfg["T"], warn=False)        # raises the controller's ValueError early
    if quick:
        cfg = dict(T=cfg["T"], dt=2 * cfg["dt"], cells=max(10, cfg["cells"] // 2))
    from drill.numerics.plant import PDEPlant, plant_class

    # Table 1's cells are the staggered grid's; the characteristics and layered plants take none
    # (the layered plant's layering follows from dt)
    cells = cfg["cells"] if issubclass(plant_class(solver)[0], PDEPlant) else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t0 = time.perf_counter()
        failure = None
        try:
            res = simulate_closed_loop(model, ctrl, T=cfg["T"], dt=cfg["dt"],
                                       cells=cells, solver=solver)
        except FunnelViolation as exc:
            res, failure = exc.result, str(exc)
            res.params.update({"dt": cfg["dt"], "cells": cells,
                               "controller": ctrl.bind(model, T=cfg["T"], warn=False).summary()})
        wall = time.perf_counter() - t0
    chk = funnel_check(res, ctrl.psi, model.delay)
    summary = {
        "case": f"paper §5, l = {length:g}",
        "length": length,
        "mode": mode,
        "solver": solver,
        "damping": bool(damping),
        "note": note,
        "funnel_held": bool(chk.held and failure is None),
        "failure": failure,
        "max_abs_e": chk.max_abs_e,
        "max_w_over_psi": chk.ratio_e,
        "max_w_over_psi_independent": chk.ratio_independent,
        "max_abs_v": chk.max_abs_v,
        "y_final": float(res.y[-1]),
        "yref": 5.0,
        "T": float(cfg["T"]),
        "dt": float(res.params["dt"]),
        "cells": res.params.get("cells", cells),
        "t_final_reached": float(res.t[-1]),
        "quick": bool(quick),
        "wall_s": wall,
        "controller": res.params["controller"],
        "warnings": sorted({str(w.message) for w in caught}),
        "paper_notes": PAPER_NOTES,
    }
    summary["provenance"] = provenance({"case": "paper", "length": length, "mode": mode, "k": k, "solver": solver,
                                        "damping": damping, "quick": bool(quick), "figures": bool(figures)})
    # the set (result.npz, the figures, summary.json) replaces an earlier one as a whole (drill._io.output_set)
    with output_lock(out, f"drill reproduce paper l = {length:g} {mode}"), output_set(out) as stage:
        with atomic_write(os.path.join(stage, "result.npz"), "wb") as fh:
            np.savez_compressed(fh, t=res.t, y=res.y, z=res.z, u=res.u, v=res.v, e=res.e, w=res.w,
                                psi=res.psi, I=res.I, yref=res.diagnostics["yref"])
        if figures:
            from drill.plotting.funnel import save_figures

            title = f"l = {length:g}, {mode} mode" + ("" if damping else ", F_d = 0 (Table 1's F_d dropped)")
            summary["figures"] = [Path(p).name for p in save_figures(res, stage, title=title)]
        with atomic_write(os.path.join(stage, "summary.json"), "w") as f:
            dump_json(summary, f)
    return summary


def paper_report(out: str, *, quick: bool = False, progress: bool = True) -> str:
    """``drill report``: run :func:`reproduce_paper` for ℓ ∈ {1, 10} × mode ∈ {oracle, measured}
    with the plants :func:`reproduce_paper` chooses (oracle: the PDE scheme with
    Table 1; measured: the exact characteristics loop, where the §4 reconstruction is exact),
    the measured mode with k = 1.5 × its threshold 2‖ψ‖∞/c (Table 1's k = 1 is below it), and
    the measured mode with Table 1's F_d (the reconstruction then carries the
    damping defect); write DIR/report.md, DIR/report.html and DIR/report.json with the figures
    and a summary table.  A run that stops or is refused is reported with its reason.
    ``progress``: a ``tqdm`` bar over the runs on stderr (:func:`drill._io.progress_bar`)."""
    os.makedirs(out, exist_ok=True)
    rows = []
    runs = [(L, m, {}) for L in (1.0, 10.0) for m in ("oracle", "measured")]
    # the measured mode with Table 1's F_d: the reconstruction carries a defect
    runs += [(L, "measured", {"damping": True}) for L in (1.0, 10.0)]
    for length, mode, extra in runs:     # the runs are written inside DIR only: never through a link
        sub = _report_dir(out, length, mode, extra)
        if os.path.islink(sub) or (os.path.lexists(sub) and not os.path.isdir(sub)):
            raise ValueError(f"{show_path(sub)} is {'a symbolic link' if os.path.islink(sub) else 'not a directory'}; "
                             "drill report writes its runs only into directories inside --out (remove it or "
                             "choose another --out)")
    with progress_bar(len(runs), label="report", unit="run", enabled=progress) as bar:
        for length, mode, extra in runs:
            bar.set_postfix_str(f"l = {length:g}, {mode}" + (", damping" if extra else ""))
            rows.append(_report_run(out, length, mode, extra, quick))
            bar.update()
    return _write_report(out, rows, quick)


def _report_dir(out: str, length: float, mode: str, extra: dict) -> str:
    return os.path.join(out, f"l{int(length)}_{mode}" + ("_damping" if extra else ""))


def _report_run(out: str, length: float, mode: str, extra: dict, quick: bool) -> dict:
    """One run of :func:`paper_report` (its row of the report)."""
    sub = _report_dir(out, length, mode, extra)
    k, note = None, ""
    if mode == "measured":
        # Table 1's k = 1 is below the measured-mode threshold 2‖ψ‖∞/c (§4; DESIGN.md):
        # run with k = 1.5 × threshold and say so.
        m, c, cfg = paper_preset(length=length, mode="oracle")
        thr = c.bind(m, T=cfg["T"], warn=False).threshold
        k = 1.5 * thr
        note = f"k = {k:.4g} = 1.5 x threshold 2 sup psi / c = {thr:.4g} (Table 1's k = 1 is below it)"
    try:
        s = dict(reproduce_paper(length=length, mode=mode, out=sub, quick=quick, k=k, **extra))
        fail = s.get("failure")
        s["status"] = ("ok" if not fail else f"stopped: {fail}") + (f"; {note}" if note else "")
    except ValueError as exc:
        s = {"status": f"not run: {exc}" + (f" ({note})" if note else "")}
    except SolverFailure as exc:
        s = {"status": f"failed numerically: {exc}" + (f" ({note})" if note else "")}
    s["length"], s["mode"], s["dir"] = length, mode, os.path.relpath(sub, out)
    solver = s.get("solver", "?")
    damping = s.get("damping", solver == "pde")
    s["plant"] = f"{solver}, " + ("F_d = 0.3 arctan (Table 1)" if damping else "F_d = 0")
    s["figures"] = (sorted(f for f in os.listdir(sub) if f.rpartition(".")[2] in FIGURE_FORMATS)
                    if os.path.isdir(sub) else [])
    return s


def _write_report(out: str, rows: list[dict], quick: bool) -> str:
    """report.md, report.html and report.json of :func:`paper_report`; returns the .md path."""
    cols = ["length", "mode", "plant", "status", "funnel_held", "max_abs_e", "y_final", "T", "dt", "cells", "wall_s"]
    md = ["# Paper reproduction (Berger et al., section 5)", "",
          "Funnel loop (FC) on the drill string, Table 1; both lengths, both controller modes "
          "(oracle: true y(t-omega); measured: reconstructed from z, section 4)." + (" Quick run." if quick else ""), "",
          "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for s in rows:
        md.append("| " + " | ".join(_cell(s.get(c, "")) for c in cols) + " |")
    for s in rows:
        md += ["", f"## l = {s['length']:g}, {s['mode']}, {s['plant']}", "", f"status: {s['status']}", ""]
        md += [f"![{f}]({s['dir']}/{f})" for f in s["figures"]]
    html = ["<!doctype html><html><head><meta charset='utf-8'><title>Paper reproduction</title>",
            "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
            "td,th{border:1px solid #999;padding:3px 8px}img{max-width:100%}</style></head><body>",
            "<h1>Paper reproduction (Berger et al., section 5)</h1>", "<table><tr>" + "".join(f"<th>{c}</th>" for c in cols) + "</tr>"]
    for s in rows:
        html.append("<tr>" + "".join(f"<td>{_cell(s.get(c, ''))}</td>" for c in cols) + "</tr>")
    html.append("</table>")
    for s in rows:
        html.append(f"<h2>l = {s['length']:g}, {s['mode']}, {s['plant']}</h2><p>status: {s['status']}</p>")
        html += [f"<img src='{s['dir']}/{f}' alt='{f}'>" for f in s["figures"]]
    html.append("</body></html>")
    with output_lock(out, "drill report"), output_set(out) as stage:   # the three files as one set
        with atomic_write(os.path.join(stage, "report.md"), "w") as fh:
            fh.write("\n".join(md) + "\n")
        with atomic_write(os.path.join(stage, "report.html"), "w") as fh:
            fh.write("\n".join(html))
        with atomic_write(os.path.join(stage, "report.json"), "w") as fh:
            dump_json(rows, fh)    # a non-finite number is null (drill._io.NULL_WHY)
    return os.path.join(out, "report.md")


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v).replace("|", "/")


def main(argv=None) -> int:
    """Command line: ``python -m drill.studies.reproduce --length 1 --out DIR --mode oracle``."""
    ap = argparse.ArgumentParser(prog="python -m drill.studies.reproduce",
                                 description="Reproduce the funnel-control simulations of §5 (Table 1).")
    ap.add_argument("--length", type=float, default=1.0, help="string length: 1 or 10 (§5)")
    ap.add_argument("--out", default=None, help="output directory (default results/paper-l<length>)")
    ap.add_argument("--mode", choices=["oracle", "measured"], default="oracle")
    ap.add_argument("--k", type=float, default=None, help="override k (measured mode needs k > 2 sup psi / c)")
    ap.add_argument("--solver", choices=["pde", "characteristics"], default=None,
                    help="plant solver (default: pde for oracle, characteristics for measured)")
    ap.add_argument("--quick", action="store_true", help="coarser grid (smoke test)")
    ap.add_argument("--damping", choices=["auto", "on", "off"], default="auto",
                    help="Table 1's distributed damping F_d: auto = on for pde, off for characteristics")
    ap.add_argument("--no-figures", action="store_true")
    a = ap.parse_args(argv)
    try:
        s = reproduce_paper(length=a.length, mode=a.mode, out=a.out, quick=a.quick, k=a.k, solver=a.solver,
                            figures=not a.no_figures, damping={"auto": None, "on": True, "off": False}[a.damping])
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SolverFailure as exc:
        print(f"the run failed numerically: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    print(f"l = {s['length']:g}, {s['mode']} mode ({s['solver']}): funnel_held = {s['funnel_held']}, "
          f"max|e| = {s['max_abs_e']:.4f}, y(T) = {s['y_final']:.4f}, max|v| = {s['max_abs_v']:.3f}, "
          f"wall {s['wall_s']:.2f} s (dt = {s['dt']:g}, cells = {s['cells']})")
    if s["note"]:
        print(f"note: {s['note']}")
    if s["failure"]:
        print(f"stopped: {s['failure']}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
