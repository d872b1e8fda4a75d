"""The libraries that replaced hand-written pieces (issue 19): ``threadpoolctl`` limits BLAS at run
time in every sweep case (also in a forked pool worker, where environment variables come too
late) and its configuration is recorded in bench.json; ``tqdm`` draws the progress bars, as
plain lines when stderr is not a terminal."""
from __future__ import annotations

import io

from threadpoolctl import threadpool_info

from drill._io import progress_bar, progress_message, single_threaded
from drill.bench.harness import machine_info
from drill.bench.report import render_markdown
from drill.studies.sweep import run_sweep


def blas_threads(p):
    """A sweep case reporting the BLAS thread counts it runs under."""
    info = threadpool_info()
    return {"max_threads": max((i["num_threads"] for i in info), default=1), "libs": len(info)}


def _caller_threads() -> list[int]:
    return [i["num_threads"] for i in threadpool_info()]


def test_every_case_runs_single_threaded_in_process_and_in_pool_workers(tmp_path):
    before = _caller_threads()
    for workers in (1, 2):
        res = run_sweep(blas_threads, [{"x": i} for i in range(4)], str(tmp_path / f"w{workers}.csv"),
                        workers=workers, progress=False)
        assert all(r["max_threads"] == 1 for r in res.rows), res.rows
        assert all(r["libs"] >= 1 for r in res.rows)   # numpy's BLAS is loaded and seen
    assert _caller_threads() == before                 # the caller's setting is restored


def test_single_threaded_limits_and_restores():
    before = _caller_threads()
    with single_threaded():
        assert all(n == 1 for n in _caller_threads())
    assert _caller_threads() == before


def test_bench_machine_section_records_the_blas_configuration():
    m = machine_info()
    assert m["blas"] and all({"internal_api", "version", "num_threads", "threading_layer"} <= set(b) for b in m["blas"])
    assert [b["num_threads"] for b in m["blas"]] == [i["num_threads"] for i in threadpool_info()]
    md = render_markdown({"machine": m, "scale": "smoke"})
    assert f"BLAS: {m['blas'][0]['internal_api']} {m['blas'][0]['version']} ({m['blas'][0]['num_threads']} threads" in md


def test_progress_bar_writes_lines_not_carriage_returns_when_not_a_terminal():
    s = io.StringIO()
    with progress_bar(3, label="demo", unit="run", stream=s) as bar:
        bar.update()
        progress_message("a message between two states", stream=s)
        bar.update(2)
    text = s.getvalue()
    assert "\r" not in text and text.endswith("\n")
    lines = text.splitlines()
    assert lines[0].startswith("demo:") and "0/3 runs" in lines[0]
    assert "a message between two states" in lines and lines[-1].startswith("demo: 100%") and "3/3 runs" in lines[-1]
    assert "elapsed" in lines[-1] and "left" in lines[-1]
    s2 = io.StringIO()
    with progress_bar(3, label="demo", stream=s2, enabled=False) as bar:
        bar.update(3)
    assert s2.getvalue() == ""


def test_progress_bar_redraws_in_place_on_a_terminal():
    class Terminal(io.StringIO):
        def isatty(self):
            return True
    s = Terminal()
    with progress_bar(2, label="demo", stream=s) as bar:
        bar.update(2)
    assert "\r" in s.getvalue() and "2/2 cases" in s.getvalue()
