"""Sweeps: case-by-case CSV, resume after a kill / Ctrl-C without loss or duplication, Dask path."""
from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from drill.studies.sweep import SweepError, case_id, read_rows, run_sweep

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def square(p):
    return {"y": p["x"] ** 2, "ok": True}


def fail_on_three(p):
    if p["x"] == 3:
        raise ValueError("x = 3 is bad")
    return {"y": p["x"] ** 2}


def _cases(n):
    return [{"x": i, "name": f"c{i}"} for i in range(n)]


def test_case_id_is_stable_and_order_free():
    assert case_id({"a": 1, "b": 2.5}) == case_id({"b": 2.5, "a": 1})
    assert case_id({"a": 1}) != case_id({"a": 2})
    assert case_id({"case_id": "foo", "a": 1}) == "foo"
    with pytest.raises(ValueError, match="case_id"):
        case_id({"case_id": "a,b"})
    with pytest.raises(ValueError, match="parameter 'a' must be a scalar"):
        case_id({"a": [1, 2]})


def test_inprocess_sweep_writes_one_row_per_case(tmp_path):
    path = str(tmp_path / "s.csv")
    res = run_sweep(square, _cases(5), path, workers=1, progress=False)
    header, rows = read_rows(path)
    assert header == ["case_id", "x", "name", "y", "ok"]
    assert sorted(r["x"] for r in rows) == list(range(5))
    assert all(r["y"] == r["x"] ** 2 and r["ok"] is True for r in rows)
    np.testing.assert_array_equal(res.column("y"), np.arange(5) ** 2)
    # an existing file is never silently overwritten
    with pytest.raises(ValueError, match="resume=True"):
        run_sweep(square, _cases(5), path, workers=1, progress=False)
    # resume with everything done recomputes nothing
    res2 = run_sweep(square, _cases(5), path, workers=1, progress=False, resume=True)
    assert res2.computed == [] and len(res2.reused) == 5
    # extending the sweep computes only the new cases
    res3 = run_sweep(square, _cases(7), path, workers=1, progress=False, resume=True)
    assert sorted(res3.computed) == sorted(case_id(c) for c in _cases(7)[5:])
    assert len(read_rows(path)[1]) == 7


_CALLS: list = []


def square_counted(p):
    _CALLS.append(p["x"])
    return square(p)


def test_declared_columns_check_a_resumed_header_before_any_case_runs(tmp_path):
    """With the output columns declared (the study's result schema), the whole header is known
    before any work: a resume against a file whose result column was renamed, dropped or added is
    refused naming the file and the column, and the function is not called; a case returning
    other keys than declared is an error; a matching header resumes."""
    path = str(tmp_path / "s.csv")
    run_sweep(square, _cases(2), path, workers=1, progress=False, columns=("y", "ok"))
    good = open(path).read()
    assert good.splitlines()[0] == "case_id,x,name,y,ok"
    for header, msg in (("case_id,x,name,why,ok", r"s\.csv: column 4 is 'why' where this sweep writes 'y'"),
                        ("case_id,x,name,y", r"s\.csv: its header lacks the column 'ok'"),
                        ("case_id,x,name,y,ok,extra", r"s\.csv: its column 'extra' is not one of this sweep's")):
        n = header.count(",") + 1
        rows = [",".join(r.split(",")[:n] + [""] * (n - len(r.split(",")))) for r in good.splitlines()[1:]]
        with open(path, "w") as fh:
            fh.write("\n".join([header, *rows]) + "\n")
        before = open(path).read()
        _CALLS.clear()
        with pytest.raises(ValueError, match=msg):
            run_sweep(square_counted, _cases(4), path, workers=1, progress=False, resume=True, columns=("y", "ok"))
        assert _CALLS == [] and open(path).read() == before
    with open(path, "w") as fh:
        fh.write(good)
    res = run_sweep(square_counted, _cases(4), path, workers=1, progress=False, resume=True, columns=("y", "ok"))
    assert sorted(res.computed) == sorted(case_id(c) for c in _cases(4)[2:])
    with pytest.raises(ValueError, match=r"returned the columns \[\] and lacks \['z'\]"):
        run_sweep(square, _cases(1), str(tmp_path / "t.csv"), workers=1, progress=False, columns=("y", "ok", "z"))
    with pytest.raises(ValueError, match="clash with the parameters"):
        run_sweep(square, _cases(1), str(tmp_path / "u.csv"), workers=1, progress=False, columns=("x", "y"))


def test_the_config_sweep_columns_are_the_summary_keys_of_every_run(tmp_path):
    """drill sweep's declared result columns (CASE_COLUMNS) hold every key a run's summary has,
    open and closed loop, on the PDE, characteristics and layered plants: a declared list that
    missed one would fail the case (the writer checks every row against it)."""
    import drill
    from drill.result import SUMMARY_KEYS
    from drill.studies.config import parse_config
    from drill.studies.config_runs import CASE_COLUMNS

    assert CASE_COLUMNS[:len(SUMMARY_KEYS)] == SUMMARY_KEYS and CASE_COLUMNS[len(SUMMARY_KEYS):] == ("failed", "failure")
    model = {"length": 1.0, "density": 1.0, "shear_modulus": 1.0, "bit_inertia": 1.0, "Gamma": 1.0,
             "bit_friction": {"law": "coulomb", "level": 0.5, "viscous": 0.1}}
    opened = {"model": model, "torque": {"form": "ramp", "value": -1.0, "ramp_time": 1.0}}
    closed = {"model": model, "controller": {"funnel": {"a": 8.0, "b": 1.0, "d": 0.1}, "yref": 5.0, "k": 1.0}}
    runs = [drill.simulate(**parse_config(dict(d, numerics=nm)).simulate_kwargs())
            for d, nm in ((opened, {"T": 0.1, "dt": 0.01, "cells": 8}),
                          (opened, {"T": 0.1, "dt": 0.01, "solver": "characteristics"}),
                          (opened, {"T": 0.1, "dt": 0.01, "solver": "layered"}),
                          (closed, {"T": 0.2, "dt": 0.01, "cells": 10}),
                          (closed, {"T": 0.2, "dt": 0.01, "solver": "layered"}))]
    for r in runs:
        keys = list(r.summary())
        assert set(keys) <= set(SUMMARY_KEYS), set(keys) - set(SUMMARY_KEYS)
        assert keys == [k for k in SUMMARY_KEYS if k in keys]          # in the declared order


def test_process_pool_and_failures(tmp_path):
    path = str(tmp_path / "f.csv")
    with pytest.raises(SweepError, match="x = 3 is bad") as ei:
        run_sweep(fail_on_three, _cases(6), path, workers=2, progress=False)
    assert list(ei.value.failures) == [case_id(_cases(6)[3])]
    assert len(read_rows(path)[1]) == 5  # the other cases finished and were written
    with pytest.raises(ValueError, match="different sweep"):
        run_sweep(square, [{"x": 100}], path, workers=1, progress=False, resume=True)


def test_partial_last_line_is_dropped_on_resume(tmp_path):
    path = str(tmp_path / "p.csv")
    run_sweep(square, _cases(3), path, workers=1, progress=False)
    with open(path, "a") as fh:
        fh.write(f"{case_id(_cases(4)[3])},3,c3,9")  # a kill in the middle of a row
    _, rows = read_rows(path)
    assert len(rows) == 3
    res = run_sweep(square, _cases(4), path, workers=1, progress=False, resume=True)
    assert res.computed == [case_id(_cases(4)[3])]
    with open(path) as fh:
        lines = fh.read().splitlines()
    assert len(lines) == 5 and lines[-1].endswith(",9,True")


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        run_sweep(square, _cases(2), str(tmp_path / "a.csv"), workers=0)
    with pytest.raises(ValueError, match="unique ids"):
        run_sweep(square, [{"x": 1}, {"x": 1}], str(tmp_path / "b.csv"))
    with pytest.raises(ValueError, match="output 'y' must be a scalar"):
        run_sweep(lambda p: {"y": [1]}, [{"x": 1}], str(tmp_path / "c.csv"), workers=1, progress=False)


def test_progress_bar_goes_to_stderr_and_can_be_silenced(tmp_path, capfd):
    run_sweep(square, _cases(3), str(tmp_path / "a.csv"), workers=1, progress=True, label="demo")
    err = capfd.readouterr().err
    assert "demo" in err and "3/3 cases" in err and "left" in err
    run_sweep(square, _cases(3), str(tmp_path / "b.csv"), workers=1, progress=False)
    assert capfd.readouterr().err == ""


_SCRIPT = textwrap.dedent(
    """
    import os, signal, sys, time
    sys.path.insert(0, {root!r})
    from drill.studies.sweep import run_sweep

    # as in a terminal: a process started in the background by a non-interactive shell (nohup,
    # `cmd &`, some CI runners) inherits SIGINT ignored, and Python then installs no
    # KeyboardInterrupt handler; the test simulates Ctrl-C, so restore it
    signal.signal(signal.SIGINT, signal.default_int_handler)

    MARK = {mark!r}

    GATE = os.path.join(os.path.dirname(MARK), "gate")

    def slow(p):
        # record that this case was (started to be) computed, then work
        with open(os.path.join(MARK, "%s-%d" % (p["x"], os.getpid())), "w"):
            pass
        time.sleep(p["sleep"])
        # cases 6.. wait for the gate, which only the resumed run opens: the first run is killed
        # with 4 to 6 rows on disk however fast or slow the machine is (issue 18)
        while p["x"] >= 6 and not os.path.exists(GATE):
            time.sleep(0.01)
        return {{"y": p["x"] * 10}}

    if __name__ == "__main__":
        if sys.argv[2] == "resume":
            open(GATE, "w").close()
        cases = [{{"x": i, "sleep": 0.25}} for i in range(14)]
        run_sweep(slow, cases, sys.argv[1], workers=2, resume=sys.argv[2] == "resume",
                  progress=False)
    """
)


def _rows_on_disk(path):
    if not os.path.exists(path):
        return 0
    with open(path) as fh:
        return max(0, sum(1 for line in fh if line.endswith("\n")) - 1)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_killed_sweep_resumes_without_loss_or_duplication(tmp_path, sig):
    mark = tmp_path / "mark"
    mark.mkdir()
    script = tmp_path / "job.py"
    script.write_text(_SCRIPT.format(root=ROOT, mark=str(mark)))
    path = str(tmp_path / "sweep.csv")
    proc = subprocess.Popen([sys.executable, str(script), path, "fresh"], start_new_session=True,
                            stderr=subprocess.PIPE)
    deadline = time.time() + 30
    while _rows_on_disk(path) < 4 and time.time() < deadline:
        time.sleep(0.02)
    if sig == signal.SIGKILL:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its pool workers, all at once
    else:
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in a terminal goes to the whole group
    proc.wait(timeout=30)
    assert proc.returncode != 0
    _, before = read_rows(path)
    done_before = {r["x"] for r in before}
    assert 4 <= len(done_before) < 14
    assert len(done_before) <= 6   # the gate held cases 6.. back
    computed_before = {int(f.split("-")[0]) for f in os.listdir(mark)}
    for f in os.listdir(mark):
        os.remove(mark / f)

    out = subprocess.run([sys.executable, str(script), path, "resume"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    computed_after = {int(f.split("-")[0]) for f in os.listdir(mark)}
    # nothing that finished was recomputed; everything that had not finished was
    assert computed_after.isdisjoint(done_before)
    assert computed_after == set(range(14)) - done_before
    assert computed_before >= done_before
    with open(path) as fh:
        recs = list(csv.reader(fh))
    assert recs[0] == ["case_id", "x", "sleep", "y"]
    ids = [r[0] for r in recs[1:]]
    assert len(ids) == 14 == len(set(ids))  # nothing lost, nothing duplicated
    assert sorted(int(r[1]) for r in recs[1:]) == list(range(14))
    assert all(int(r[3]) == 10 * int(r[1]) for r in recs[1:])


def test_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    path = str(tmp_path / "d.csv")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        res = run_sweep(square, _cases(6), path, dask=client, progress=False)
        assert sorted(res.computed) == sorted(case_id(c) for c in _cases(6))
        # resume on the cluster, by address this time
        res2 = run_sweep(square, _cases(8), path, dask=cluster.scheduler_address, progress=False,
                         resume=True)
        assert len(res2.computed) == 2 and len(res2.reused) == 6
        with pytest.raises(SweepError, match="x = 3 is bad"):
            run_sweep(fail_on_three, _cases(5), str(tmp_path / "e.csv"), dask=client, progress=False)
    _, rows = read_rows(path)
    assert sorted(r["y"] for r in rows) == [i * i for i in range(8)]
    with pytest.raises(ValueError, match="dask must be an address"):
        run_sweep(square, _cases(2), str(tmp_path / "g.csv"), dask=42, progress=False)
