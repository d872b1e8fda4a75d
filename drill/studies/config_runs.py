"""Runs of a TOML configuration (:mod:`drill.studies.config`): ``drill simulate CONFIG`` (:func:`run_config`)
and ``drill sweep CONFIG --set KEY=V1,V2 ...`` (:func:`config_sweep`, every combination a case of
:func:`drill.studies.sweep.run_sweep`).
"""
from __future__ import annotations

import itertools
import json
import os
import re
import time
import warnings
from typing import Mapping, Sequence

import numpy as np

from drill._io import atomic_write, output_lock, output_set
from drill.numerics.pipeline import check as check_run_plan
from drill.simulation import simulate
from drill.studies.config import load_config, parse_config
from drill.studies.sweep import SweepResult, run_sweep
from drill.studies.verdict import run_verdict

__all__ = ["run_config", "config_case", "config_sweep", "quick_numerics"]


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

    cfg = load_config(path)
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
    with output_lock(out, f"drill simulate {os.path.basename(path)}"), output_set(out) as stage:
        res.save_npz(os.path.join(stage, "result.npz"))
        df = res.to_pandas()
        with atomic_write(os.path.join(stage, "timeseries.csv"), "w", newline="") as fh:
            df.to_csv(fh)
        with atomic_write(os.path.join(stage, "summary.json"), "w") as fh:
            json.dump(summary, fh, indent=2, default=str)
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


def config_case(p: dict) -> dict:
    """One case of :func:`config_sweep` (sweep worker): the case's config (``p["config_json"]``,
    with the case's keys set, which are set again here), simulated; the numbers of
    :meth:`SimulationResult.summary`, with the run's verdict (``failed``, ``failure``:
    :func:`drill.studies.verdict.run_verdict`)."""

    data = json.loads(p["config_json"])
    for k, v in p.items():
        if k not in ("config_json", "case_id"):
            _set_path(data, k, v)
    cfg = parse_config(data)
    r = simulate(**cfg.simulate_kwargs())
    s = r.summary()
    s.update(run_verdict(r).as_dict())              # a case that left its funnel is a failed case
    return {k: v for k, v in s.items() if isinstance(v, (int, float, str, bool))}


def config_sweep(path: str, axes: Mapping[str, Sequence[str]], out: str, **sweep_kw) -> SweepResult:
    """`drill sweep CONFIG --set KEY=V1,V2 ... --out DIR`: every combination of the axes is a
    case (the config with those keys replaced, validated before anything runs); one row of
    :meth:`SimulationResult.summary` numbers per case in DIR/sweep.csv, whose ``config_json``
    column is the case's full config (what ran)."""
    import tomllib

    with open(path, "rb") as fh:
        data = tomllib.load(fh)
    names = list(axes)
    combos = list(itertools.product(*[[_parse_value(v) for v in axes[k]] for k in names]))
    cases = []
    for combo in combos:
        d = json.loads(json.dumps(data))
        case = {}
        for k, v in zip(names, combo):
            _set_path(d, k, v)
            case[k] = v
        try:                                            # validate every case up front
            c = parse_config(d, source=path)
            if c.preset is None:
                c.build_model()
            with warnings.catch_warnings():             # the run itself warns; here only refusals count
                warnings.simplefilter("ignore")
                check_run_plan(**c.simulate_kwargs())   # the run's own checks: sizes, step, budget, solver
        except ValueError as exc:
            raise ValueError(f"{path} with {case}: {exc}") from None
        case["config_json"] = json.dumps(d)  # the case's config (the row says what ran)
        cases.append(case)
    os.makedirs(out, exist_ok=True)
    return run_sweep(config_case, cases, os.path.join(out, "sweep.csv"), label="sweep", **sweep_kw)
