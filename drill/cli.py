"""The ``drill`` command: reproduce the paper, run configured simulations and studies.

    drill reproduce paper --length 1 --mode oracle --out DIR [--quick]
    drill simulate CONFIG.toml --out DIR
    drill converge CONFIG.toml --out DIR [--quick]
    drill stickslip --out DIR [--quick]
    drill fieldscale --out DIR [--quick]
    drill fieldcase CONFIG.toml --out DIR [--quick]
    drill compare-controllers --out DIR [--quick]
    drill sweep CONFIG.toml --set KEY=V1,V2,... --out DIR
    drill report --out DIR [--quick]
    drill bench --out DIR [--quick]

Every study takes ``--quick`` (a reduced run; ``drill converge --help`` says what its quick run costs); the sweeping ones also take
``--workers N``, ``--dask ADDRESS``, ``--resume``, ``--overwrite`` and ``--no-progress``.
Heavy imports happen inside the subcommands so that ``drill --help`` is instant.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Sequence

__all__ = ["main", "build_parser"]


def _sweep_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("sweep execution")
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: all cores; 1 = in-process)")
    g.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run the cases on a dask.distributed scheduler, e.g. tcp://host:8786 "
                        "(needs the optional extra dask[distributed])")
    g.add_argument("--resume", action="store_true",
                   help="continue an interrupted run in DIR: finished cases are read back, not recomputed")
    g.add_argument("--overwrite", action="store_true", help="discard earlier results in DIR")
    g.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def _progress_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="a progress bar over the time steps of each simulation on stderr (default: only on a "
                        "terminal, once a run has taken 2 s; drill.numerics.progress)")


def _figure_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("figures")
    g.add_argument("--format", choices=["png", "pdf", "svg"], default=None,
                   help="figure format (default png)")
    g.add_argument("--dpi", type=float, default=None, metavar="DPI",
                   help="figure resolution in dots per inch, 10-2400 (default 110-120; pdf/svg: embedded images)")


def _sweep_kw(a) -> dict:
    if a.workers is not None and a.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {a.workers}")
    return {"workers": a.workers, "dask": a.dask, "resume": a.resume, "overwrite": a.overwrite,
            "progress": not a.no_progress}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="drill",
        description="Nonlinear drill strings with set-valued friction and funnel control "
                    "(Berger, Govindaraj, Mitra, Reis): reproduce the paper's simulations, run "
                    "configured open- and closed-loop cases, and the research studies "
                    "(mesh convergence, stick-slip, field scale).",
        epilog="Run 'drill SUBCOMMAND --help' for the options of each subcommand.")
    ap.add_argument("--version", action="version", version="drill " + __import__("drill").__version__)
    sub = ap.add_subparsers(dest="command", metavar="SUBCOMMAND")

    p = sub.add_parser("reproduce", help="reproduce the paper's section 5 simulations",
                       description="Reproduce a simulation of the paper (section 5, Table 1): the "
                                   "funnel loop (FC) on the drill string, writing PNG figures "
                                   "(y vs y_ref, w inside ±psi, u, I, e), summary.json and result.npz.")
    p.add_argument("case", choices=["paper"], metavar="CASE",
                   help="the case to reproduce: 'paper' (the paper's section 5, Table 1)")
    p.add_argument("--length", type=float, choices=[1.0, 10.0], default=1.0,
                   help="string length l (1 or 10, the paper's two cases; default 1)")
    p.add_argument("--mode", choices=["oracle", "measured"], default="oracle",
                   help="oracle: controller reads the true y(t-omega) (as the paper); measured: "
                        "it reconstructs it from z and its own inputs (section 4)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--k", type=float, default=None,
                   help="override the barrier gain k = 1 of Table 1 (measured mode needs k > 2 sup psi / c)")
    p.add_argument("--solver", default=None, metavar="NAME",
                   help="plant solver, a name of the one registry drill.numerics.plant.SOLVERS: pde (the "
                        "staggered PDE scheme), characteristics (exact transport), clarabel, monotone, ... "
                        "(default: pde for oracle, characteristics for measured mode)")
    p.add_argument("--quick", action="store_true", help="reduced run (coarser grid) for a smoke test")
    p.add_argument("--no-plots", action="store_true", help="no figures (summary.json and result.npz only)")
    _progress_option(p)
    _figure_options(p)

    p = sub.add_parser("simulate", help="run one open- or closed-loop case from a TOML file",
                       description="Run one simulation described by a TOML file (string sections, "
                                   "friction laws, torque input or funnel controller, numerics; see "
                                   "experiments/configs/ and drill.studies.config).  Writes result.npz, "
                                   "timeseries.csv, summary.json and simulation.png to DIR.")
    p.add_argument("config", metavar="CONFIG.toml")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    p.add_argument("--quick", action="store_true", help="coarsen dt and cells by 4 for a smoke test")
    p.add_argument("--no-plots", action="store_true", help="write data only")
    _progress_option(p)
    _figure_options(p)

    p = sub.add_parser("converge", help="mesh-refinement convergence study (time, space, joint)",
                       description="Mesh-refinement convergence study for the case in CONFIG and its "
                                   "[convergence] table: refinement in time, in space and jointly; "
                                   "smooth compatible data (strong solutions, Thm 3.4 a) and rough L2 "
                                   "data (generalised solutions, Thm 3.4 b); errors in sup_t of the "
                                   "energy norm (3.3) and of the bit velocity, against the exact "
                                   "characteristics solution where it applies (uniform string, F_d = 0) "
                                   "and by self-refinement otherwise; observed orders.  Writes "
                                   "DIR/convergence.csv and DIR/convergence.png.")
    p.add_argument("config", metavar="CONFIG.toml", help="e.g. experiments/configs/convergence_open_loop.toml")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    p.add_argument("--quick", action="store_true",
                   help="quick_levels levels (default 3) of each path (time, space, joint) and data kind (smooth, "
                        "rough): 18 runs and their references on T = min(T, 2), refined from the config's own dt "
                        "and cells.  The cost follows [numerics]: experiments/configs/convergence_open_loop.toml "
                        "(dt 0.02, 16 cells) is about 1e6 cell-steps, 6.6 s of CPU for the whole command; a config without [convergence] "
                        "on a fine grid, e.g. open_loop_coulomb.toml (dt 1e-3, 200 cells), is 2.4e8 cell-steps, "
                        "9 minutes of CPU (540 s measured).  The plan and its cell-steps are printed before the study starts")
    p.add_argument("--no-plots", action="store_true", help="no figure (the CSV files only)")
    _sweep_options(p)
    _figure_options(p)

    p = sub.add_parser("compare-controllers", help="stick-slip controllers side by side: PI, SoftTorque, ZTorque, FC",
                       description="The four top-drive controllers (stiff PI speed loop, SoftTorque, ZTorque "
                                   "impedance matching, the funnel controller) on the unit string and the field-scale "
                                   "pipe + collars string with a set-valued Stribeck bit: regime maps over target "
                                   "speed x static friction, bit speed and top torque side by side, a metrics table. "
                                   "Writes CSVs, a Markdown table and PNGs to DIR.")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    p.add_argument("--quick", action="store_true",
                   help="coarse maps and short runs (about 16 s of CPU; 75-102 s of wall time at load 8-10 on 2 cores)")
    p.add_argument("--no-plots", action="store_true", help="no figures (the CSV and Markdown files only)")
    _sweep_options(p)
    _figure_options(p)

    p = sub.add_parser("stickslip", help="stick-slip study: set-valued vs regularised friction, regime map",
                       description="Stick-slip study at the bit: set-valued Coulomb against the "
                                   "regularised law v/sqrt(v^2+eps^2) for a range of eps (sticking time "
                                   "fraction, creep velocity, cost per simulated second); the set-valued "
                                   "Stribeck law and the paper's regularised Stribeck bit law (torsional "
                                   "stick-slip limit cycles); a regime map over top torque and friction "
                                   "level (sticking / stick-slip / pure slip).  Writes CSVs and PNGs to DIR.")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    p.add_argument("--quick", action="store_true",
                   help="coarse map and short runs (about 7 s of CPU; 28-47 s of wall time at load 8-10 on 2 cores)")
    p.add_argument("--no-plots", action="store_true", help="no figures (the CSV files only)")
    _sweep_options(p)
    _figure_options(p)

    p = sub.add_parser("fieldscale", help="field-scale case: 2000 m steel string, pipe + BHA",
                       description="Field-scale case: a 2000 m string of steel drill pipe and collars "
                                   "(piecewise-constant sections, physical units), open loop under a "
                                   "rotary-table torque, the funnel loop on the uniform pipe and the funnel "
                                   "loop on the sections.  Writes fieldscale.json, CSV time series and PNGs "
                                   "to DIR.  Exits 1 when a run failed (non-finite, left its funnel, or a "
                                   "bit speed above 50 rad/s); fieldscale.json says which and why.")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    p.add_argument("--quick", action="store_true",
                   help="shorter horizon and coarser grid (about 4 s of CPU; 14-22 s of wall time at load 8-10 on 2 cores)")
    p.add_argument("--no-plots", action="store_true", help="no figures (the JSON and CSV files only)")
    _progress_option(p)
    _figure_options(p)

    p = sub.add_parser("fieldcase", help="off-bottom start-up of a deviated well (Aarsnes & Shor 2018)",
                       description="Field case: the start-up from rest of a string in a surveyed well "
                                   "(pipe + collars, Coulomb side-force friction along the string, static > "
                                   "kinetic), a PI top drive with its rotor inertia, the bit off bottom; the "
                                   "analytic break-off torque, band and period of Aarsnes & Shor (2018) beside "
                                   "the simulated ones.  Writes summary.json, timeseries.csv, profiles.npz, "
                                   "startup.png and profiles.png to DIR; exits 1 if the run failed.")
    p.add_argument("config", metavar="CONFIG", help="field-case TOML file (e.g. experiments/configs/well_b.toml)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    p.add_argument("--quick", action="store_true", help="coarse grid (dt 0.02 s: 45 layered cells; 50 PDE cells) and T = 12 s")
    p.add_argument("--solver", default=None, metavar="NAME", help="plant (default: the config's, pde)")
    p.add_argument("--cells", type=int, default=None, help="override numerics.cells")
    p.add_argument("--dt", type=float, default=None, help="override numerics.dt")
    p.add_argument("--T", type=float, default=None, help="override numerics.T")
    _progress_option(p)
    _figure_options(p)

    p = sub.add_parser("sweep", help="parameter sweep over keys of a TOML config",
                       description="Sweep a TOML run config over a grid of values: each --set KEY=V1,V2,.. "
                                   "(dotted key path, e.g. model.bit_friction.level=0.3,0.5 or "
                                   "torque.value=-1,-2) adds an axis; all combinations run as cases, "
                                   "one CSV row per finished case in DIR/sweep.csv (summary numbers of "
                                   "each run), resumable with --resume.")
    p.add_argument("config", metavar="CONFIG.toml")
    p.add_argument("--set", dest="sets", action="append", required=True, metavar="KEY=V1,V2,...",
                   help="an axis of the sweep (repeatable)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    p.add_argument("--max-cases", type=int, default=10_000, metavar="N",
                   help="refuse a sweep of more than N cases (the product of the axes' lengths; default 10000)")
    p.add_argument("--keep-trajectories", action="store_true",
                   help="also write every case's whole run to DIR/trajectories/<case_id>.npz "
                        "(drill.SimulationResult.load_npz reads it; the row's case_id names the file)")
    _sweep_options(p)

    p = sub.add_parser("report", help="paper reproduction report: both lengths, both modes",
                       description="Run the paper reproduction for l = 1 and l = 10 in oracle and "
                                   "measured mode and collect figures and summary tables in "
                                   "DIR/report.md and DIR/report.html.")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    p.add_argument("--quick", action="store_true", help="reduced runs")
    _figure_options(p)

    p = sub.add_parser("bench", help="benchmarks against the paper's method of lines (and Siconos)",
                       description="Measure the toolkit against the paper's own numerical method "
                                   "(drill.bench.baselines.method_of_lines) in the same run: accuracy per "
                                   "CPU second in open loop, the paper's funnel cases end to end, "
                                   "per-step cost and scaling, clarabel vs fast resolvent path, and "
                                   "Siconos when available.  Writes DIR/bench.json and DIR/bench.md.")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created if missing)")
    p.add_argument("--quick", action="store_true", help="reduced run (under 3 minutes)")
    return ap


# ----------------------------------------------------------------------------------------------
def _cmd_reproduce(a) -> int:
    from drill.studies.reproduce import reproduce_paper

    kw = {} if a.solver is None else {"solver": a.solver}
    s = reproduce_paper(length=a.length, mode=a.mode, out=a.out, quick=a.quick, k=a.k, figures=not a.no_plots, **kw)
    print(f"l = {s['length']:g}, {s['mode']} mode ({s.get('solver', '')} plant): funnel_held = {s['funnel_held']}, "
          f"max|e| = {s['max_abs_e']:.4f}, y(T) = {s['y_final']:.4f} (y_ref = {s.get('yref', 5.0):g}), "
          f"T = {s['T']:g}, dt = {s['dt']:g}, cells = {s['cells']}, wall {s['wall_s']:.2f} s")
    if s.get("note"):
        print(f"note: {s['note']}")
    print(f"wrote {a.out}: summary.json, result.npz" + (", " + ", ".join(s["figures"]) if s.get("figures") else ""))
    if s["funnel_held"]:
        return 0
    why = s.get("failure") or (f"the error left the funnel: max |w|/ψ = {s.get('max_w_over_psi', float('nan')):.6g} "
                               f">= 1 (funnel check of the stored trajectory)")
    print(f"drill {a.command}: {NUMERICAL}: {why}; the partial run is in {a.out}", file=sys.stderr)
    return 1


def _cmd_simulate(a) -> int:
    from drill.studies import run_config

    summary = run_config(a.config, a.out, quick=a.quick, plots=not a.no_plots)
    print(_simulate_line(summary))
    _print_written(a.out)
    if summary.get("failed"):
        print(f"drill {a.command}: {NUMERICAL}: {summary['failure']}; the run is in {a.out}", file=sys.stderr)
        return 1
    return 0


def _simulate_line(s: dict) -> str:
    """The short summary of ``drill simulate`` (summary.json has the rest)."""
    def num(k):
        v = s.get(k)
        return f"{v:.6g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else "?"

    state = "FAILED: " + str(s.get("failure")) if s.get("failed") else "ok"
    loop = f", funnel held: {s['funnel_held']}" if "funnel_held" in s else ""
    return (f"{s.get('title') or 'run'}: {state}{loop}; T = {num('T')}, dt = {num('dt')}, {s.get('steps', '?')} steps, "
            f"{s.get('solver', '?')} plant, cells = {s.get('cells')}; y(T) = {num('y_final')}, y in [{num('y_min')}, "
            f"{num('y_max')}], sticking {num('stick_time')} s; wall {num('wall_s_total')} s")


def _cmd_converge(a) -> int:
    from drill.studies import convergence_from_config

    res = convergence_from_config(a.config, a.out, quick=a.quick, plots=not a.no_plots, **_sweep_kw(a))
    print(res.table())
    _print_written(a.out)
    return 0


def _cmd_stickslip(a) -> int:
    from drill.studies import stickslip_study

    res = stickslip_study(a.out, quick=a.quick, plots=not a.no_plots, **_sweep_kw(a))
    print(res.text())
    _print_written(a.out)
    return 0


def _cmd_compare_controllers(a) -> int:
    from drill.studies.controllers import compare_controllers

    res = compare_controllers(a.out, quick=a.quick, plots=not a.no_plots, **_sweep_kw(a))
    print(res.table())
    print("\n".join(f"wrote {f}" for f in res.files))
    bad = res.failed()
    # a failed case is a result of this study (counted in the table, its reason in the map's note);
    # the command says how many, and exits 0: its point is the comparison, not one run
    print(f"{len(bad)} of {len(res.rows)} cases failed (diverged, left the funnel or the solver failed)"
          + "".join(f"\n  {r['string']} {r['controller']} target {r['target']:g}, mu_s {r['mu_s']:g}: {r['note']}"
                    for r in bad[:10]) + ("\n  ..." if len(bad) > 10 else ""))
    return 0


def _cmd_fieldscale(a) -> int:
    from drill.studies import fieldscale_study
    from drill.studies.fieldscale import RUNS, failed_runs

    from drill._io import output_lock, output_set

    # its files as one output set: a rerun with --no-plots leaves no old figure, an interrupted one the old set
    with output_lock(a.out, "drill fieldscale"), output_set(a.out) as stage:
        summary = fieldscale_study(stage, quick=a.quick, plots=not a.no_plots, progress=a.progress is not False)
    for name in RUNS:   # one line per run; fieldscale.json has the rest
        r = summary.get(name, {})
        state = "skipped: " + r["skipped"] if "skipped" in r else ("FAILED: " + r["failure"] if r.get("failed") else "ok")
        print(f"{name}: {r.get('plant', '')}, T = {r.get('T', float('nan')):g} s: {state}")
    _print_written(a.out)
    bad = failed_runs(summary)
    if not bad:
        return 0
    print(f"drill {a.command}: {NUMERICAL}: " + "; ".join(f"{k}: {v}" for k, v in bad.items())
          + f" (docs/numerical_notes.md §5); the runs are in {a.out}", file=sys.stderr)
    return 1


def _cmd_fieldcase(a) -> int:
    from drill.studies.fieldcase_io import fieldcase_study

    summary, res = fieldcase_study(a.config, a.out, quick=a.quick, solver=a.solver, cells=a.cells, dt=a.dt, T=a.T)
    an, me = summary.get("analytics") or {}, summary.get("measured") or {}

    def num(d, k, fmt=".4g"):
        v = d.get(k)
        return format(v, fmt) if isinstance(v, (int, float)) and not isinstance(v, bool) else "n/a"

    print(f"{summary.get('status', '?')}{': ' + summary['reason'] if summary.get('reason') else ''}; "
          f"{summary.get('plant', '?')}, cells = {summary.get('cells')}; motor torque band "
          f"[{num(me, 'torque_min')}, {num(me, 'torque_max')}] N m against the analytic "
          f"[{num(an, 'band_low')}, {num(an, 'band_high')}]; period {num(me, 'period')} s against "
          f"{num(an, 'period')} s; stuck fraction {num(me, 'stuck_fraction', '.3f')} (summary.json has the rest)")
    _print_written(a.out)
    if res.failed:
        print(f"drill fieldcase: the run failed: {res.reason}", file=sys.stderr)
        return 1
    return 0


def _cmd_sweep(a) -> int:
    from drill.studies import config_sweep
    from drill.studies.config_runs import parse_axes

    axes = parse_axes(a.sets)
    res = config_sweep(a.config, axes, a.out, max_cases=a.max_cases, keep_trajectories=a.keep_trajectories,
                       **_sweep_kw(a))
    print(f"{len(res.rows)} cases in {res.path} ({len(res.computed)} computed now, {len(res.reused)} reused)")
    bad = [r for r in res.rows if str(r.get("failed", "")).lower() in ("true", "1")]
    if bad:     # cases that ran but failed their verdict (left the funnel, non-finite): as failed cases
        print(f"drill {a.command}: {len(bad)} sweep case(s) failed: "
              + "; ".join(f"{r.get('case_id', '?')}: {r.get('failure', '')}" for r in bad[:5])
              + ("; ..." if len(bad) > 5 else "") + f" (column 'failure' of {res.path})", file=sys.stderr)
        return 1
    return 0


def _cmd_report(a) -> int:
    from drill.studies import paper_report

    paper_report(a.out, quick=a.quick)
    _print_written(a.out)
    return 0


def _cmd_bench(a) -> int:
    from drill.bench.harness import run_bench

    report = run_bench(a.out, quick=a.quick)
    print(_bench_lines(report))
    print(f"wrote {report.json_path} and {report.md_path} (the tables)")
    errors = report.data.get("errors") or {}
    if errors:   # a section whose runs failed has no figure: the bench did not do its job
        print(f"drill {a.command}: {len(errors)} section(s) failed: "
              + "; ".join(f"{k}: {v}" for k, v in errors.items()) + f" (recorded in {report.json_path})",
              file=sys.stderr)
        return 1
    return 0


def _bench_lines(report) -> str:
    """The short summary of ``drill bench``: one line per figure (its verdict, id and name) and the
    counts; bench.md has the tables and the measurements."""
    from drill.bench.report import figures

    rows = figures(report.data)
    states = [r["status"] for r in rows]
    lines = [f"  {r['status']:>10}  {r['id']} {r['name']}" for r in rows]
    return "\n".join([f"bench: {states.count('PASS')} figures pass, {states.count('FALL SHORT')} fall short, "
                       f"{states.count('n/a')} reported only"] + lines)


def _one_line(exc: BaseException) -> str:
    """The exception's own message on one line, control characters escaped (a config key or a
    path may carry terminal escapes: :func:`drill._io.show_text`)."""
    from drill._io import show_text

    return show_text(" ".join(str(exc).splitlines()).strip()) or type(exc).__name__


def _print_written(out: str) -> None:
    """The closing line of a command: where it wrote what (files, then sub-directories)."""
    names = sorted(n for n in os.listdir(out) if not n.startswith("."))
    files = [n for n in names if os.path.isfile(os.path.join(out, n))]
    dirs = [n + "/" for n in names if os.path.isdir(os.path.join(out, n))]
    print(f"wrote {out}: " + ", ".join(files + dirs))


#: the compiled kernels whose numba cache files (``<module>.<function>-<line>.pyXY.nbi``) tell a
#: warm cache from a cold one: the banded engine's, which every run on the PDE grid compiles
_KERNELS = (("monotone", "solvers/banded/kernels"),)


def _kernel_cache_cold() -> bool:
    """Whether numba has no cache of the banded kernels yet (no ``.nbi`` index in their
    ``__pycache__`` or under ``NUMBA_CACHE_DIR``): the first run then compiles them."""
    import glob
    import importlib.util

    for pkg, rel in _KERNELS:
        spec = importlib.util.find_spec(pkg)     # a top-level package: found, not imported
        if spec is None or not spec.submodule_search_locations:
            return False
        base = os.path.join(list(spec.submodule_search_locations)[0], os.path.dirname(rel))
        stem = os.path.basename(rel)
        where = [os.path.join(base, "__pycache__")]
        if os.environ.get("NUMBA_CACHE_DIR"):
            where.append(os.path.join(os.environ["NUMBA_CACHE_DIR"], "**"))
        if any(glob.glob(os.path.join(w, f"{stem}.*.nbi"), recursive=True) for w in where):
            return False
    return True


_ANNOUNCED = False


def _announce_compile() -> None:
    """Say once, on stderr, that the first run compiles the numerical kernels (numba; about 10 s,
    then cached): a silent pause of that length looks like a hang."""
    global _ANNOUNCED
    if _ANNOUNCED:
        return
    _ANNOUNCED = True
    try:
        cold = _kernel_cache_cold()
    except (OSError, ValueError, ImportError):   # pragma: no cover - an unusual installation
        return
    if cold:
        print("drill: compiling the numerical kernels (numba, once: about 10 s; cached for later runs)",
              file=sys.stderr, flush=True)


def _suggest_subcommand(argv: Sequence[str]) -> str | None:
    """'unknown subcommand X; did you mean Y?' for a misspelt subcommand, else None."""
    import difflib

    first = next((x for x in argv if not x.startswith("-")), None)
    if first is None or first in _COMMANDS:
        return None
    close = difflib.get_close_matches(first, list(_COMMANDS), n=1, cutoff=0.5)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return f"drill: error: invalid choice: '{first}' (the subcommands are {', '.join(_COMMANDS)}){hint}"


_COMMANDS = {"reproduce": _cmd_reproduce, "simulate": _cmd_simulate, "converge": _cmd_converge,
             "stickslip": _cmd_stickslip, "compare-controllers": _cmd_compare_controllers, "fieldscale": _cmd_fieldscale,
             "fieldcase": _cmd_fieldcase, "sweep": _cmd_sweep,
             "report": _cmd_report, "bench": _cmd_bench}


#: the commands whose files are written as one output set at the end (drill._io.output_set)
_OUTPUT_SETS = {"simulate", "reproduce", "fieldscale", "fieldcase"}

#: the two kinds of failure the command tells apart (first words of its one-line message)
BAD_INPUT = "bad input"
NUMERICAL = "the run failed numerically"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``drill`` console script.  Returns the exit status:

    * 0 on success;
    * 2 on bad input (a ``ValueError``, an unusable path, an argparse usage error): one line
      ``drill CMD: error: <message naming the parameter or the path> (bad input)``;
    * 1 when the run failed numerically (a :class:`monotone.errors.SolverFailure`: non-finite
      values, a step that could not be solved, a resolvent that did not converge, the closed loop
      leaving its funnel, Theorem 4.1): one line
      ``drill CMD: the run failed numerically: <ExceptionClass>: <its message>``; also 1 when
      sweep cases failed (the finished ones are saved) or a reproduction left the funnel;
    * 130 on Ctrl-C."""
    ap = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    wrong = _suggest_subcommand(argv) if argv and not argv[0].startswith("-") else None
    if wrong:
        print(wrong, file=sys.stderr)
        return 2
    a = ap.parse_args(argv)
    if a.command is None:
        ap.print_help()
        return 2
    if getattr(a, "resume", False) and getattr(a, "overwrite", False):
        ap.error("--resume and --overwrite are mutually exclusive")
    from monotone.errors import SolverFailure  # here, not above: importing monotone costs ~0.5 s (--help)

    from drill._io import figure_options, set_command_line

    set_command_line(["drill"] + argv)           # the provenance of every summary.json
    t0 = time.perf_counter()
    import warnings

    shown = warnings.formatwarning     # the format only: where warnings go (stderr, a test's recorder) is kept
    warnings.formatwarning = lambda message, category, *rest, **kw: (   # not Python's "path:line: Category"
        f"drill {a.command}: warning: {_one_line(message)} ({category.__name__})\n")
    from drill.numerics.progress import progress_default

    # --progress / --no-progress: every simulation's bar over its steps (a sweep's --no-progress: none either)
    bars = False if getattr(a, "no_progress", False) else getattr(a, "progress", None)
    try:
        _announce_compile()
        with figure_options(getattr(a, "format", None), getattr(a, "dpi", None)), progress_default(bars):
            rc = _COMMANDS[a.command](a)
    except ValueError as exc:   # first: a FunnelAssumptionError is bad input (and a FunnelViolation)
        print(f"drill {a.command}: error: {_one_line(exc)} ({BAD_INPUT})", file=sys.stderr)
        return 2
    except SolverFailure as exc:
        print(f"drill {a.command}: {NUMERICAL}: {type(exc).__name__}: {_one_line(exc)}", file=sys.stderr)
        return 1
    except (FileNotFoundError, NotADirectoryError, IsADirectoryError, PermissionError, FileExistsError) as exc:
        # a bad path on the command line (--out under a missing or read-only directory, …)
        from drill._io import show_path

        where = f" {show_path(exc.filename)}" if getattr(exc, "filename", None) else ""
        print(f"drill {a.command}: error: cannot use the path{where}: {exc.strerror or exc} ({BAD_INPUT})",
              file=sys.stderr)
        return 2
    except OSError as exc:  # disk full, read-only file system, I/O error: path and errno, one line
        import errno

        from drill._io import os_error_message, show_path

        if exc.errno in (errno.ENAMETOOLONG, errno.ELOOP):   # the path given is unusable: bad input
            where = f" {show_path(exc.filename)}" if getattr(exc, "filename", None) else ""
            print(f"drill {a.command}: error: cannot use the path{where}: {exc.strerror or exc} ({BAD_INPUT})",
                  file=sys.stderr)
            return 2
        print(f"drill {a.command}: error: {os_error_message(exc)}", file=sys.stderr)
        return 1
    except RecursionError:   # input nested past every guard (never a run failure)
        print(f"drill {a.command}: error: the input is nested too deeply to be read ({BAD_INPUT})", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # SweepError: some cases failed, the others are on disk
        print(f"drill {a.command}: {_one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        if hasattr(a, "resume"):
            why = "finished cases are saved, rerun with --resume"
        elif a.command in _OUTPUT_SETS:   # drill._io.output_set: the new set is installed only at the end
            why = f"nothing of this run was written, {getattr(a, 'out', 'the output folder')} holds what it held before"
        else:
            why = "stopped"
        print(f"\ndrill {a.command}: interrupted; {why}", file=sys.stderr)
        return 130
    finally:
        warnings.formatwarning = shown
    if os.environ.get("DRILL_TIMING"):
        print(f"[{a.command}: {time.perf_counter() - t0:.2f} s]", file=sys.stderr)
    return rc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
