"""Sweeps and their files (issue 14): one sweep per output directory (a lock, real processes), a
CSV validated before anything is modified, fields of any size, no writes through symbolic links,
pool workers that die with their parent, SIGTERM handled like Ctrl-C, a full disk reported in one
line, the case's own config in ``config_json`` and the deterministic columns."""
from __future__ import annotations

import csv
import errno
import fcntl
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import tomllib
import time

import pytest

from drill._io import LOCK_NAME, OutputBusyError, output_lock
from drill.cli import main
from drill.studies.config import dumps_toml
from drill.studies.config_runs import config_sweep
from drill.studies.sweep import TIMING_COLUMNS, deterministic_columns, read_rows, run_sweep

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def square(p):
    return {"y": p["x"] ** 2}


def _cases(n):
    return [{"x": i} for i in range(n)]


def _tiny_config(tmp_path, T=0.1, title="tiny") -> str:
    d = {"title": title,
         "model": {"length": 1.0, "density": 1.0, "shear_modulus": 1.0, "bit_inertia": 1.0, "Gamma": 1.0,
                   "bit_friction": {"law": "coulomb", "level": 0.5, "viscous": 0.1}},
         "torque": {"form": "ramp", "value": -1.0, "ramp_time": 1.0},
         "numerics": {"T": T, "dt": 0.01, "cells": 8}}
    p = tmp_path / "tiny.toml"
    p.write_text(dumps_toml(d))
    return str(p)


# ----------------------------------------------------------------------------------------------
# a sweep in another process (real processes for the lock and kill cases)
# ----------------------------------------------------------------------------------------------
_JOB = textwrap.dedent(
    """
    import os, sys, time
    sys.path.insert(0, {root!r})
    import drill.studies.sweep
    from drill.studies.sweep import run_sweep

    MARK = {mark!r}
    GATE = os.path.join(os.path.dirname(MARK), "gate")

    def slow(p):
        with open(os.path.join(MARK, "%d-%d" % (p["x"], os.getpid())), "w"):
            pass
        time.sleep(0.2)
        # cases 4.. wait for the gate, which only a resumed run opens: the first run is stopped
        # with 4 rows or fewer on disk however fast the machine is, and its workers would wait
        # forever if they did not notice that their parent is gone
        while p["x"] >= 4 and not os.path.exists(GATE):
            time.sleep(0.01)
        return {{"y": p["x"] * 10}}

    if __name__ == "__main__":
        path, mode = sys.argv[1], sys.argv[2]
        if mode == "resume":
            open(GATE, "w").close()
        if mode == "watchdog-only":  # disable PR_SET_PDEATHSIG: the portable watchdog alone
            drill.studies.sweep._PR_SET_PDEATHSIG = 0
        try:
            run_sweep(slow, [{{"x": i}} for i in range(10)], path, workers=2,
                      resume=mode == "resume", progress=False)
        except KeyboardInterrupt:  # SIGTERM arrives as drill.studies.sweep.Terminated
            sys.exit(130)
    """
)


def _start(tmp_path, mode="fresh"):
    mark = tmp_path / "mark"
    mark.mkdir(exist_ok=True)
    script = tmp_path / "job.py"
    script.write_text(_JOB.format(root=ROOT, mark=str(mark)))
    path = str(tmp_path / "out" / "sweep.csv")
    proc = subprocess.Popen([sys.executable, str(script), path, mode], start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    return proc, script, path, mark


def _wait_for(cond, what: str, timeout: float = 60.0) -> None:
    deadline = time.time() + timeout
    while not cond():
        if time.time() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited
    except FileNotFoundError:
        return False
    except OSError:  # pragma: no cover - no /proc
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True


def _worker_pids(mark, parent: int) -> set[int]:
    return {int(f.split("-")[1]) for f in os.listdir(mark)} - {parent}


def _rows_on_disk(path) -> int:
    if not os.path.exists(path):
        return 0
    with open(path) as fh:
        return max(0, sum(1 for line in fh if line.endswith("\n")) - 1)


def _lock_owner(path) -> str:
    try:
        with open(os.path.join(os.path.dirname(path), LOCK_NAME)) as fh:
            return fh.read()
    except FileNotFoundError:
        return ""


def test_second_sweep_into_the_same_directory_is_refused_and_a_dead_owners_lock_is_taken_over(tmp_path, capsys):
    proc, _, path, mark = _start(tmp_path)
    try:
        _wait_for(lambda: f"pid {proc.pid}:" in _lock_owner(path), "the first sweep's lock")
        out = os.path.dirname(path)
        with pytest.raises(OutputBusyError, match=rf"output directory {re.escape(out)} is in use by another process "
                                                  rf"\(pid {proc.pid}: sweep sweep.csv"):
            run_sweep(square, _cases(3), path, workers=1, progress=False, resume=True)
        # the CLI: exit 2, one line naming the directory and the other process, no traceback
        rc = main(["sweep", _tiny_config(tmp_path), "--set", "model.bit_friction.level=0.3,0.4",
                   "--out", out, "--resume", "--no-progress"])
        err = capsys.readouterr().err
        assert rc == 2 and f"pid {proc.pid}" in err and out in err and "Traceback" not in err, err
        _wait_for(lambda: _rows_on_disk(path) >= 2, "two rows")
        rows_before = read_rows(path)[1]
    finally:
        os.kill(proc.pid, signal.SIGKILL)  # the owner dies; its lock file stays behind, stale
        proc.wait(timeout=30)
    for pid in _worker_pids(mark, proc.pid):
        _wait_for(lambda pid=pid: not _alive(pid), f"worker {pid} to exit")
    assert f"pid {proc.pid}:" in _lock_owner(path)  # the stale lock file, with the dead owner's pid
    # the stale lock is recognised (the kernel released the flock with its owner): resume runs
    res = run_sweep(_JobCase(tmp_path), [{"x": i} for i in range(10)], path, workers=1, progress=False,
                    resume=True)
    assert {r["x"] for r in rows_before} <= set(int(c["x"]) for c in res.rows)
    assert len(res.rows) == 10 and sorted(r["y"] for r in res.rows) == [10 * i for i in range(10)]
    assert len(res.reused) >= len(rows_before)


class _JobCase:
    """The job script's case function, in-process (the gate is open)."""

    def __init__(self, tmp_path):
        self.tmp_path = tmp_path

    def __call__(self, p):
        return {"y": p["x"] * 10}


def test_two_cli_sweeps_started_together_leave_one_clean_csv(tmp_path):
    cfg = _tiny_config(tmp_path, T=0.5)
    out = str(tmp_path / "o")
    code = ("import sys; sys.path.insert(0, %r); from drill.cli import main; "
            "sys.exit(main(['sweep', %r, '--set', 'model.bit_friction.level=0.1,0.2,0.3,0.4,0.5,0.6', "
            "'--out', %r, '--workers', '1', '--no-progress']))" % (ROOT, cfg, out))
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    results = [p.communicate(timeout=300) + (p.returncode,) for p in procs]
    rcs = sorted(r[2] for r in results)
    assert rcs == [0, 2], results
    loser = next(r for r in results if r[2] == 2)[1]
    # refused by the lock while the other ran, or (if the first had already finished) by the
    # existing file; never a second header or a duplicated row
    assert ("is in use by another process" in loser or "already holds a sweep" in loser) and "Traceback" not in loser
    with open(os.path.join(out, "sweep.csv")) as fh:
        recs = list(csv.reader(fh))
    assert recs[0][0] == "case_id" and sum(r[0] == "case_id" for r in recs) == 1
    ids = [r[0] for r in recs[1:]]
    assert len(ids) == 6 == len(set(ids))


def test_stale_lock_file_of_a_dead_process_is_taken_over(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / LOCK_NAME).write_text(f"pid {dead.pid}: sweep sweep.csv (sweep)\n")
    res = run_sweep(square, _cases(3), str(tmp_path / "sweep.csv"), workers=1, progress=False)
    assert len(res.rows) == 3
    assert not (tmp_path / LOCK_NAME).exists()   # taken over, then removed when the sweep ended


def test_lock_is_reentrant_in_one_process_and_exclusive_between_descriptions(tmp_path):
    with output_lock(tmp_path, "outer"):
        with output_lock(tmp_path, "inner"):   # a study holding the lock runs its sweeps
            run_sweep(square, _cases(2), str(tmp_path / "a.csv"), workers=2, progress=False)
        fd = os.open(tmp_path / LOCK_NAME, os.O_RDWR)
        try:  # another open file description (as another process has) cannot take it
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
    assert not (tmp_path / LOCK_NAME).exists()   # released and removed after the block (issue 28)


def test_a_waiter_on_a_removed_lock_file_locks_the_new_one(tmp_path):
    """The owner removes the lock file when it lets go: a process that had opened the old file
    must not hold a lock beside a new owner of the new file (the inode check of _take_lock)."""
    from drill._io import _take_lock

    with output_lock(tmp_path, "first"):
        stale = os.open(tmp_path / LOCK_NAME, os.O_RDWR)   # opened while the first owner holds it
    try:
        fcntl.flock(stale, fcntl.LOCK_EX | fcntl.LOCK_NB)  # granted: the old inode is unlinked
        fd = _take_lock(fcntl, str(tmp_path / LOCK_NAME), str(tmp_path))  # the new file, not the stale inode
        try:
            assert os.fstat(fd).st_ino == os.stat(tmp_path / LOCK_NAME).st_ino
            with pytest.raises(OutputBusyError):
                with output_lock(tmp_path, "third"):
                    pass
        finally:
            os.close(fd)
    finally:
        os.close(stale)


# ----------------------------------------------------------------------------------------------
# the parent dies: workers exit; SIGTERM: clean stop, resumable
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["fresh", "watchdog-only"])
def test_workers_exit_when_only_the_parent_is_killed_and_resume_loses_nothing(tmp_path, mode):
    proc, script, path, mark = _start(tmp_path, mode)
    try:
        _wait_for(lambda: _rows_on_disk(path) >= 2 and len(_worker_pids(mark, proc.pid)) >= 2, "two rows")
        workers = _worker_pids(mark, proc.pid)
        assert all(_alive(p) for p in workers)
    finally:
        os.kill(proc.pid, signal.SIGKILL)  # only the parent, as the OOM killer does
        proc.wait(timeout=30)
    for pid in workers:  # blocked in a case (the gate stays shut): they must notice and exit
        _wait_for(lambda pid=pid: not _alive(pid), f"worker {pid} to exit after its parent died", timeout=30)
    _, before = read_rows(path)
    done_before = {r["x"] for r in before}
    assert 2 <= len(done_before) <= 4
    out = subprocess.run([sys.executable, str(script), path, "resume"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    _, rows = read_rows(path)
    assert sorted(r["x"] for r in rows) == list(range(10))          # no case lost
    assert len({r["case_id"] for r in rows}) == 10                   # none duplicated
    assert all(r["y"] == 10 * r["x"] for r in rows)


def test_sigterm_to_the_parent_stops_the_pool_and_leaves_a_resumable_csv(tmp_path):
    proc, script, path, mark = _start(tmp_path)
    _wait_for(lambda: _rows_on_disk(path) >= 2 and len(_worker_pids(mark, proc.pid)) >= 2, "two rows")
    workers = _worker_pids(mark, proc.pid)
    os.kill(proc.pid, signal.SIGTERM)
    proc.wait(timeout=60)
    assert proc.returncode == 130, proc.stderr.read()
    for pid in workers:
        _wait_for(lambda pid=pid: not _alive(pid), f"worker {pid} to be stopped", timeout=30)
    with open(path, "rb") as fh:
        assert fh.read().endswith(b"\n")  # whole rows only
    done = {r["x"] for r in read_rows(path)[1]}
    assert 2 <= len(done) <= 4
    out = subprocess.run([sys.executable, str(script), path, "resume"], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert sorted(r["x"] for r in read_rows(path)[1]) == list(range(10))


# ----------------------------------------------------------------------------------------------
# nothing modified before it has been validated; fields of any size; symbolic links
# ----------------------------------------------------------------------------------------------
NOT_SWEEPS = {
    "other-csv": b"a,b\n1,2\n3,4",                                  # a partial last line too
    "binary": bytes(range(256)) * 4,
    "nul-byte": b"case_id,x\nab\x00c,1\nc2,2",
    "field-count": b"case_id,x,y\nc1,1\nc2",
    "duplicate-ids": b"case_id,x,y\nc1,1,1\nc1,1,1\nc2,",
    "unterminated-quote": b'case_id,x,y\nc1,"1,1\n',
}


@pytest.mark.parametrize("name", sorted(NOT_SWEEPS))
def test_resume_on_a_file_that_is_not_this_sweeps_csv_modifies_nothing(tmp_path, name):
    path = tmp_path / "sweep.csv"
    path.write_bytes(NOT_SWEEPS[name])
    mtime = path.stat().st_mtime_ns
    with pytest.raises(ValueError, match=r"sweep.csv"):
        run_sweep(square, _cases(2), str(path), workers=1, progress=False, resume=True)
    assert path.read_bytes() == NOT_SWEEPS[name] and path.stat().st_mtime_ns == mtime


def test_resume_of_a_different_sweep_with_a_cut_row_modifies_nothing(tmp_path):
    path = tmp_path / "sweep.csv"
    run_sweep(square, _cases(3), str(path), workers=1, progress=False)
    data = path.read_bytes() + b"abc123,7"   # a row cut by a kill
    path.write_bytes(data)
    with pytest.raises(ValueError, match="different sweep"):
        run_sweep(square, [{"x": 100}], str(path), workers=1, progress=False, resume=True)
    assert path.read_bytes() == data
    # this sweep's resume drops the cut row (after validation) and completes
    res = run_sweep(square, _cases(4), str(path), workers=1, progress=False, resume=True)
    assert len(res.computed) == 1 and len(read_rows(str(path))[1]) == 4


def test_a_config_of_several_hundred_kilobytes_resumes(tmp_path):
    big = "x" * 300_000                                   # > csv's default 128 KB field limit
    path = str(tmp_path / "sweep.csv")
    cases = [{"x": i, "blob": big + str(i)} for i in range(3)]
    run_sweep(square, cases[:2], path, workers=1, progress=False)
    res = run_sweep(square, cases, path, workers=2, progress=False, resume=True)
    assert len(res.reused) == 2 and len(res.computed) == 1
    _, rows = read_rows(path)
    assert [r["blob"] for r in rows] == [c["blob"] for c in cases]
    assert csv.field_size_limit() == 131072              # the global limit is restored


def test_config_sweep_with_a_long_field_resumes_and_stores_each_cases_config(tmp_path):
    # a field of 200 kB in the config_json column (a section's name: a title is capped at 500 characters)
    d = tomllib.loads(open(_tiny_config(tmp_path)).read())
    for k in ("length", "density", "shear_modulus"):
        del d["model"][k]
    d["model"]["sections"] = [{"name": "t" * 200_000, "length": 1.0, "density": 1.0, "shear_modulus": 1.0}]
    (tmp_path / "tiny.toml").write_text(dumps_toml(d))
    cfg = str(tmp_path / "tiny.toml")
    out = str(tmp_path / "o")
    config_sweep(cfg, {"model.bit_friction.level": ["0.3"]}, out, workers=1, progress=False)
    res = config_sweep(cfg, {"model.bit_friction.level": ["0.3", "0.45"]}, out, workers=1, progress=False,
                       resume=True)
    assert len(res.reused) == 1 and len(res.computed) == 1
    for r in res.rows:   # config_json is the case's config: what ran
        d = json.loads(r["config_json"])
        assert d["model"]["bit_friction"]["level"] == r["model.bit_friction.level"]
        assert d["model"]["sections"][0]["name"] == "t" * 200_000
    assert {r["model.bit_friction.level"] for r in res.rows} == {0.3, 0.45}


def test_sweep_csv_as_a_symbolic_link_is_refused_and_its_target_untouched(tmp_path):
    target = tmp_path / "elsewhere.csv"
    run_sweep(square, _cases(2), str(target), workers=1, progress=False)
    before = target.read_bytes()
    d = tmp_path / "out"
    d.mkdir()
    (d / "sweep.csv").symlink_to(target)
    for kw in ({"resume": True}, {"overwrite": True}, {}):
        with pytest.raises(ValueError, match=r"sweep.csv is a symbolic link; a sweep never writes through a link"):
            run_sweep(square, _cases(3), str(d / "sweep.csv"), workers=1, progress=False, **kw)
    assert target.read_bytes() == before and os.path.islink(d / "sweep.csv")
    dangling = tmp_path / "out2"
    dangling.mkdir()
    (dangling / "sweep.csv").symlink_to(tmp_path / "nowhere.csv")
    with pytest.raises(ValueError, match="symbolic link"):
        run_sweep(square, _cases(1), str(dangling / "sweep.csv"), workers=1, progress=False)
    assert not (tmp_path / "nowhere.csv").exists()


# ----------------------------------------------------------------------------------------------
# disk full: one line, exit 1, resumable
# ----------------------------------------------------------------------------------------------
def _failing_fsync(monkeypatch, after: int, code: int = errno.ENOSPC):
    real = os.fsync
    calls = {"n": 0}

    def fsync(fd):
        calls["n"] += 1
        if calls["n"] > after:
            raise OSError(code, os.strerror(code))
        return real(fd)
    monkeypatch.setattr(os, "fsync", fsync)


def test_disk_full_during_a_sweep_is_one_line_exit_1_and_resume_completes(tmp_path, monkeypatch, capsys):
    cfg = _tiny_config(tmp_path)
    out = str(tmp_path / "o")
    argv = ["sweep", cfg, "--set", "model.bit_friction.level=0.1,0.2,0.3,0.4", "--out", out, "--workers", "1",
            "--no-progress"]
    _failing_fsync(monkeypatch, after=3)   # the header and two rows are durable, then the disk is full
    rc = main(argv)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 1 and len(lines) == 1, err
    assert os.path.join(out, "sweep.csv") in lines[0] and "[ENOSPC, errno 28] No space left on device" in lines[0]
    monkeypatch.undo()
    # the header and two rows were fsynced; the third row's fsync failed (it may or may not be
    # on disk: a whole line counts as done, a cut one is dropped on resume)
    assert 2 <= len(read_rows(os.path.join(out, "sweep.csv"))[1]) <= 3
    assert main(argv + ["--resume"]) == 0
    _, rows = read_rows(os.path.join(out, "sweep.csv"))
    assert sorted(r["model.bit_friction.level"] for r in rows) == [0.1, 0.2, 0.3, 0.4]


def test_read_only_file_system_during_a_sweep_is_one_line_exit_1(tmp_path, monkeypatch, capsys):
    _failing_fsync(monkeypatch, after=0, code=errno.EROFS)
    rc = main(["sweep", _tiny_config(tmp_path), "--set", "model.bit_friction.level=0.1,0.2", "--out",
               str(tmp_path / "o"), "--workers", "1", "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and "\n" not in err and "[EROFS, errno 30] Read-only file system" in err, err


# ----------------------------------------------------------------------------------------------
# which columns are deterministic
# ----------------------------------------------------------------------------------------------
def test_deterministic_columns_agree_across_backends_and_only_timings_differ(tmp_path):
    cfg = _tiny_config(tmp_path)
    axes = {"model.bit_friction.level": ["0.2", "0.4", "0.6"], "torque.value": ["-1", "-2"]}
    a = config_sweep(cfg, axes, str(tmp_path / "a"), workers=1, progress=False)
    b = config_sweep(cfg, axes, str(tmp_path / "b"), workers=2, progress=False)
    assert a.header == b.header
    timing = set(a.header) & TIMING_COLUMNS
    assert timing == {"wall_s"}
    keep = deterministic_columns(a.header)
    assert set(keep) == set(a.header) - timing

    def text(path):
        with open(path) as fh:
            recs = list(csv.reader(fh))
        idx = [recs[0].index(c) for c in keep]
        return [[r[i] for i in idx] for r in recs]
    assert text(a.path) == text(b.path)
