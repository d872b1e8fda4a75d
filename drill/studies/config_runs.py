"""Runs of a TOML configuration (:mod:`drill.studies.config`): ``drill simulate CONFIG`` (:func:`run_config`)
and ``drill sweep CONFIG --set KEY=V1,V2 ...`` (:func:`config_sweep`, every combination a case of
:func:`drill.studies.sweep.run_sweep`).
"""
from __future__ import annotations

import functools
import itertools
import json
import math
import os
import re
import time
import warnings
from typing import Mapping, Sequence

import numpy as np

from monotone.numbers import boolean, integer

from drill._io import atomic_write, dump_json, output_lock, output_set, provenance, show_path, show_text
from drill.numerics.pipeline import check as check_run_plan
from drill.result import SUMMARY_KEYS
from drill.simulation import simulate
from drill.studies.config import parse_config, read_toml
from drill.studies.sweep import SweepResult, case_id, run_sweep
from drill.studies.verdict import RunVerdict, run_verdict

__all__ = ["run_config", "config_case", "config_sweep", "quick_numerics", "parse_axes", "check_unread", "MAX_CASES",
           "CASE_COLUMNS"]


def quick_numerics(kw: Mapping) -> tuple[dict, dict]:
    """The numerics of ``--quick`` for the simulate keywords ``kw``: about 4 times coarser in time
    and space, the user's horizon ``T`` kept exactly (dt = T / round(T / (4 dt))) and ``cells``
    never raised (max(cells // 4, min(cells, 4))).  Returns (new keywords, report) where the
    report maps each changed key to ``{"config": old, "quick": new}`` (written into the summary)."""
    new = dict(kw)
    T, dt = float(kw["T"]), float(kw["dt"])
    n = max(1, round(T / (4.0 * dt)))
    new["dt"] = T / n
    if kw.get("cells") is not None:
        c = int(kw["cells"])
        new["cells"] = max(c // 4, min(c, 4))
    report = {k: {"config": kw[k], "quick": new[k]} for k in ("dt", "cells") if k in kw and new[k] != kw[k]}
    return new, report


def run_config(path: str, out: str, *, quick: bool = False, plots: bool = True) -> dict:
    """`drill simulate CONFIG --out DIR`: run the configured case with :func:`drill.simulate`,
    write result.npz, timeseries.csv, summary.json, (optionally) simulation.png and, last,
    manifest.json.  The summary's ``failed`` / ``failure`` are the run's verdict
    (:func:`drill.studies.verdict.run_verdict`: non-finite, or a funnel loop that left its funnel);
    ``drill simulate`` exits 1 on a failed run, after writing it.  The set is written as a whole or not at all (:func:`drill._io.output_set`): a
    failure (disk full, read-only file system) leaves an earlier result in DIR untouched.  With
    ``quick`` the numerics are coarsened by :func:`quick_numerics` and the summary's ``quick``
    entry says which values were changed (T is never changed)."""

    data = read_toml(path)
    try:
        cfg = parse_config(json.loads(json.dumps(data)), source=str(path))
    except ValueError as exc:
        raise ValueError(f"{show_path(path)}: {exc}") from None
    check_unread(cfg)
    kw = cfg.simulate_kwargs()
    changed: dict = {}
    if quick:
        kw, changed = quick_numerics(kw)
    t0 = time.perf_counter()
    res = simulate(**kw)
    wall = time.perf_counter() - t0
    summary = res.summary()
    summary.update({"config": os.path.abspath(path), "title": cfg.title, "wall_s_total": wall})
    if quick:
        summary["quick"] = changed
    if res.closed_loop:
        summary["funnel_held"] = bool(np.all(np.abs(res.w) < res.psi))
    summary.update(run_verdict(res).as_dict())      # non-finite or left the funnel: drill simulate exits 1
    summary["provenance"] = provenance(data, config_path=os.path.abspath(path), quick=bool(quick))
    with output_lock(out, f"drill simulate {os.path.basename(path)}"), output_set(out) as stage:
        res.save_npz(os.path.join(stage, "result.npz"))
        df = res.to_pandas()
        with atomic_write(os.path.join(stage, "timeseries.csv"), "w", newline="") as fh:
            df.to_csv(fh)
        with atomic_write(os.path.join(stage, "summary.json"), "w") as fh:
            dump_json(summary, fh)
        if plots:
            from drill.plotting.studies import plot_simulation

            plot_simulation(res, os.path.join(stage, "simulation.png"), title=cfg.title)
    return summary


def _set_path(d: dict, dotted: str, value) -> None:
    """Set ``d[a][b]...[z] = value`` for ``--set a.b[i].z=...``; a table or list the config does
    not have, an index that is not a non-negative integer or beyond the list is a ValueError
    naming the key (never a KeyError or IndexError)."""
    keys = dotted.split(".")
    cur = d
    for i, k in enumerate(keys[:-1]):
        where = ".".join(keys[:i + 1])
        if k.endswith("]") and "[" in k:
            name, _, idx = k[:-1].partition("[")
            if not re.fullmatch(r"[0-9]+", idx):
                raise ValueError(f"--set {dotted}: the index in [{where}] must be a non-negative integer, got {idx!r}")
            seq = cur.get(name) if isinstance(cur, dict) else None
            if not isinstance(seq, list):
                raise ValueError(f"--set {dotted}: [{'.'.join(keys[:i] + [name])}] is not a list of the config "
                                 f"(the config has no {name!r} here)")
            j = int(idx)
            if j >= len(seq):
                raise ValueError(f"--set {dotted}: index {j} is beyond the list {name!r} of {len(seq)} entries "
                                 f"(indices 0..{len(seq) - 1})")
            cur = seq[j]
            if not isinstance(cur, dict):
                raise ValueError(f"--set {dotted}: [{where}] is not a table of the config")
        else:
            if k not in cur or not isinstance(cur[k], dict):
                raise ValueError(f"--set {dotted}: [{where}] is not a table of the config")
            cur = cur[k]
    cur[keys[-1]] = value


def _parse_value(s: str):
    for cast in (int, float):
        try:
            return cast(s)
        except ValueError:
            pass
    return s


def config_case(p: dict, trajectories: str | None = None) -> dict:
    """One case of :func:`config_sweep` (sweep worker): the case's config (``p["config_json"]``,
    with the case's keys set, which are set again here), simulated; the numbers of
    :meth:`SimulationResult.summary`, with the run's verdict (``failed``, ``failure``:
    :func:`drill.studies.verdict.run_verdict`).  With ``trajectories`` (a folder; ``drill sweep
    --keep-trajectories``) the whole run is also written there as ``<case_id>.npz``
    (:meth:`SimulationResult.save_npz`, atomic), failed runs included: the file is named by the
    case's row in ``sweep.csv``."""

    data = json.loads(p["config_json"])
    for k, v in p.items():
        if k not in ("config_json", "case_id"):
            _set_path(data, k, v)
    cfg = parse_config(data)
    r = simulate(**cfg.simulate_kwargs())
    if trajectories is not None:
        r.save_npz(os.path.join(trajectories, case_id(p) + ".npz"))
    s = r.summary()
    s.update(run_verdict(r).as_dict())              # a case that left its funnel is a failed case
    return {k: s[k] if isinstance(s.get(k), (int, float, str, bool, np.number, np.bool_)) else "" for k in CASE_COLUMNS}


CASE_COLUMNS: tuple[str, ...] = (*SUMMARY_KEYS, *RunVerdict(False, "").as_dict())
"""The result columns of a ``drill sweep`` row (what :func:`config_case` returns, in order): every
key of :meth:`SimulationResult.summary` (:data:`drill.result.SUMMARY_KEYS`; empty where the case's
run has none, e.g. the energy terms in closed loop) and the verdict's ``failed``, ``failure``.
Declared, so that ``--resume`` checks a file's whole header before any case runs."""


#: the most cases ``drill sweep`` runs without ``--max-cases`` (the axes multiply: three axes of 100
#: values are a million runs)
MAX_CASES = 10_000


def parse_axes(sets: Sequence[str]) -> dict[str, list[str]]:
    """The axes of ``drill sweep --set KEY=V1,V2,...`` (in order): every ``--set`` must have a
    key and at least one non-empty value, and a key may be given once (a repeated axis would
    replace the first silently); a ValueError naming the ``--set`` otherwise."""
    axes: dict[str, list[str]] = {}
    for s in sets:
        if "=" not in s:
            raise ValueError(f"--set must look like KEY=V1,V2,..., got {show_text(s)!r}")
        k, vals = s.split("=", 1)
        k = k.strip()
        if not k:
            raise ValueError(f"--set must look like KEY=V1,V2,..., got {show_text(s)!r} (no key)")
        values = [v.strip() for v in vals.split(",") if v.strip()]
        if not values:
            raise ValueError(f"--set {show_text(k)}: no values (got {show_text(s)!r}); give KEY=V1,V2,...")
        if k in axes:
            raise ValueError(f"--set {show_text(k)} is given twice; an axis is one key (put all its values in "
                             "one --set KEY=V1,V2,...)")
        axes[k] = values
    return axes


def config_sweep(path: str, axes: Mapping[str, Sequence[str]], out: str, *, max_cases: int = MAX_CASES,
                 keep_trajectories: bool = False, **sweep_kw) -> SweepResult:
    """`drill sweep CONFIG --set KEY=V1,V2 ... --out DIR`: every combination of the axes is a
    case (the config with those keys replaced, validated before anything runs); one row of
    :meth:`SimulationResult.summary` numbers per case in DIR/sweep.csv, whose ``config_json``
    column is the case's full config (what ran).  The number of cases (the product of the axes'
    lengths) is counted first and refused above ``max_cases`` (``--max-cases``); an axis without
    values is refused naming it.  ``keep_trajectories`` (``--keep-trajectories``): every case's
    whole run also in DIR/trajectories/<case_id>.npz (:meth:`SimulationResult.load_npz` reads it)."""
    max_cases = integer("max_cases", max_cases, cond=">= 1")
    keep_trajectories = boolean("keep_trajectories", keep_trajectories)
    data = read_toml(path, "sweep config")
    names = list(axes)
    if not names:
        raise ValueError("a sweep needs at least one axis (--set KEY=V1,V2,...)")
    values = {}
    for k in names:
        vs = [_parse_value(v) if isinstance(v, str) else v for v in axes[k]]
        if not vs:
            raise ValueError(f"--set {show_text(k)}: no values; an axis needs at least one")
        values[k] = vs
    count = math.prod(len(values[k]) for k in names)
    if count > max_cases:
        raise ValueError(f"--max-cases: the sweep has {count} cases ("
                         + " x ".join(f"{len(values[k])} {show_text(k)}" for k in names)
                         + f"), more than the limit {max_cases}; raise --max-cases to run them")
    label = show_path(path)
    cases = []
    for combo in itertools.product(*[values[k] for k in names]):
        d = json.loads(json.dumps(data))
        case = {}
        for k, v in zip(names, combo):
            _set_path(d, k, v)
            case[k] = v
        try:                                            # validate every case up front
            c = parse_config(d, source=path)
            if c.preset is None:
                c.build_model()
            check_unread(c)
            with warnings.catch_warnings():             # the run itself warns; here only refusals count
                warnings.simplefilter("ignore")
                check_run_plan(**c.simulate_kwargs())   # the run's own checks: sizes, step, budget, solver
        except ValueError as exc:
            raise ValueError(f"{label} with {case}: {exc}") from None
        case["config_json"] = json.dumps(d)  # the case's config (the row says what ran)
        cases.append(case)
    os.makedirs(out, exist_ok=True)
    func = config_case
    if keep_trajectories:
        folder = os.path.join(out, "trajectories")
        if os.path.islink(folder) or (os.path.exists(folder) and not os.path.isdir(folder)):
            raise ValueError(f"--keep-trajectories: {show_path(folder)} must be a folder of this output, "
                             "not a link or a file")
        os.makedirs(folder, exist_ok=True)
        func = functools.partial(config_case, trajectories=folder)
    return run_sweep(func, cases, os.path.join(out, "sweep.csv"), label="sweep", columns=CASE_COLUMNS, **sweep_kw)


def check_unread(cfg) -> None:
    """Refuse what a run (``drill simulate``, a sweep case) would silently ignore: an ``[output]``
    table with keys (no run reads one; the field case's ``[output]`` is its own) and a
    ``[convergence]`` table that ``drill converge`` would refuse (validated here with the run's
    numerics, so that a bad value is named now and not at the study)."""
    if cfg.output:
        raise ValueError(f"[output] has keys ({', '.join(show_text(k) for k in cfg.output)}) that no run reads: "
                         "drill simulate, sweep and converge write a fixed set of files; remove the table")
    if cfg.convergence is not None:
        from drill.studies.convergence import ConvergenceSpec

        nm = {"T": 1.0, "dt": 1.0, "cells": 1}
        nm.update(cfg.numerics)
        ConvergenceSpec.from_table(cfg.convergence, nm)
