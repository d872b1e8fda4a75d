"""The studies that are sweeps (``drill stickslip``, ``compare-controllers``, ``converge``; issue 28):
an interrupted run loses nothing and a rerun with ``resume=True`` computes only the missing
cases; their own files (tables, figures) are then installed as one output set.

Each study runs in-process (``workers=1``) with its case function wrapped to count the calls and
to raise ``KeyboardInterrupt`` (Ctrl-C) at a chosen case; the rows on disk before the rerun must
come back unchanged, byte for byte (their measured ``wall_s`` too: they were not recomputed)."""
from __future__ import annotations

import csv
import os

import pytest

import drill._io
from drill.studies import controllers, convergence, stickslip

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _records(path) -> dict[str, list[str]]:
    if not os.path.exists(path):
        return {}
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return {r[0]: r for r in rows[1:]}


def _stickslip(out, **kw):
    return stickslip.stickslip_study(out, quick=True, workers=1, progress=False, plots=False, **kw)


def _controllers(out, **kw):
    return controllers.compare_controllers(out, quick=True, workers=1, progress=False, plots=False, **kw)


def _converge(out, **kw):
    return convergence.convergence_from_config(os.path.join(ROOT, "experiments/configs/convergence_open_loop.toml"),
                                               out, quick=True, workers=1, progress=False, plots=False, **kw)


STUDIES = {
    # name: (run, module, case function name, its sweep CSVs, the case that is interrupted, own files)
    "stickslip": (_stickslip, stickslip, "_ss_case", ["stickslip_laws.csv", "stickslip_map.csv"], 6 + 3,
                  {"stickslip_limit_cycles.csv", "stickslip_laws_summary.csv"}),
    "compare-controllers": (_controllers, controllers, "_case", ["controllers_map.csv"], 5,
                            {"controllers_series.csv", "controllers_metrics.md"}),
    "converge": (_converge, convergence, "_conv_case", ["convergence_cases.csv"], 7, {"convergence.csv"}),
}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n == "compare-controllers" else n
                                  for n in STUDIES])
def test_an_interrupted_study_loses_nothing_and_resumes(name, tmp_path, monkeypatch):
    run, module, fname, csvs, stop_at, own = STUDIES[name]
    real = getattr(module, fname)
    calls: list[dict] = []

    def interrupted(p):
        if len(calls) == stop_at:
            raise KeyboardInterrupt
        calls.append(p)
        return real(p)

    out = str(tmp_path / "o")
    monkeypatch.setattr(module, fname, interrupted)
    with pytest.raises(KeyboardInterrupt):
        run(out)
    before = {c: _records(os.path.join(out, c)) for c in csvs}
    assert sum(len(v) for v in before.values()) == stop_at          # every finished case is on disk
    assert not os.path.exists(os.path.join(out, drill._io.MANIFEST))  # no set of an unfinished study
    with pytest.raises(ValueError, match="already holds a sweep"):   # never silently redone
        run(out)

    calls.clear()
    monkeypatch.setattr(module, fname, lambda p: (calls.append(p), real(p))[1])
    run(out, resume=True)
    after = {c: _records(os.path.join(out, c)) for c in csvs}
    for c in csvs:
        assert all(after[c][k] == rec for k, rec in before[c].items()), c   # kept byte for byte
    total = sum(len(v) for v in after.values())
    assert len(calls) == total - stop_at                              # only the missing cases ran
    assert drill._io.check_output_set(out).keys() == own              # the study's own files, as one set
