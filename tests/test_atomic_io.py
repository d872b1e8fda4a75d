"""Atomic outputs (drill/_io.py): a kill while writing leaves the old file or none, never a
truncated one; on success no temporary file remains.  Tested with a real SIGKILL of a process
that is in the middle of writing a large NPZ (SimulationResult.save_npz) or study CSV -- and, as
a control showing that the kill does land mid-write, the same kill on a plain (non-atomic)
``np.savez_compressed`` leaves a broken file."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import zipfile

import numpy as np
import pytest

from drill._io import TMP_MARK, atomic_path, atomic_write, save_figure
from drill.result import SimulationResult

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _tmp_files(d):
    return [f for f in os.listdir(d) if TMP_MARK in f]


def test_atomic_write_replaces_and_leaves_no_temp(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old")
    with atomic_write(p, "w") as fh:
        fh.write("new")
        assert p.read_text() == "old"  # not visible before the block ends
        assert len(_tmp_files(tmp_path)) == 1
    assert p.read_text() == "new" and _tmp_files(tmp_path) == []
    assert oct(os.stat(p).st_mode & 0o777) == oct(0o666 & ~_umask())  # like open(), not mkstemp's 0600


def _umask():
    old = os.umask(0)
    os.umask(old)
    return old


def test_an_exception_keeps_the_old_file_and_removes_the_temp(tmp_path):
    p = tmp_path / "b.bin"
    p.write_bytes(b"old")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_write(p, "wb") as fh:
            fh.write(b"half")
            raise RuntimeError("boom")
    assert p.read_bytes() == b"old" and _tmp_files(tmp_path) == []
    with pytest.raises(KeyError):
        with atomic_path(tmp_path / "c.csv") as tmp:
            assert tmp.endswith(".csv") and os.path.dirname(tmp) == str(tmp_path)
            raise KeyError("x")
    assert not (tmp_path / "c.csv").exists() and _tmp_files(tmp_path) == []
    with pytest.raises(ValueError, match="mode must be one of"):
        with atomic_write(p, "a"):
            pass
    with pytest.raises(FileExistsError):
        with atomic_write(p, "x"):
            pass


def test_atomic_path_and_save_figure(tmp_path):
    with atomic_path(tmp_path / "d.npy") as tmp:
        np.save(tmp, np.arange(3.0))
    np.testing.assert_array_equal(np.load(tmp_path / "d.npy"), np.arange(3.0))
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    save_figure(fig, tmp_path / "f.png", dpi=50)
    save_figure(fig, tmp_path / "f.svg")
    plt.close(fig)
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (tmp_path / "f.svg").read_bytes()[:500]
    assert _tmp_files(tmp_path) == []


def test_save_npz_roundtrip_appends_suffix_and_is_atomic(tmp_path):
    t = np.linspace(0, 1, 11)
    r = SimulationResult(t=t, y=np.sin(t), z=np.cos(t), u=t ** 2, params={"dt": 0.1})
    r.save_npz(str(tmp_path / "r"))  # like np.savez: '.npz' appended
    back = SimulationResult.load_npz(tmp_path / "r.npz")
    for name in ("t", "y", "z", "u"):
        assert np.array_equal(getattr(back, name), getattr(r, name))
    assert back.params == {"dt": 0.1} and _tmp_files(tmp_path) == []


_WRITER = textwrap.dedent(
    """
    import os, sys
    sys.path.insert(0, {root!r})
    import numpy as np
    from drill.result import SimulationResult
    from drill._io import write_csv

    kind, path, version = sys.argv[1], sys.argv[2], int(sys.argv[3])
    n = 300_000 if version else 10
    rng = np.random.default_rng(version)
    t = np.arange(n) * 1e-3
    if kind == "npz":
        r = SimulationResult(t=t, y=rng.standard_normal(n), z=rng.standard_normal(n), u=rng.standard_normal(n),
                             params={{"version": version}})
        while True:  # keep rewriting until killed (the first pass already overlaps the kill)
            r.save_npz(path)
            if not version:
                break
    elif kind == "plain":
        y = rng.standard_normal((4, n))
        while True:
            np.savez_compressed(path, t=t, y=y[0], z=y[1], u=y[2], v=y[3])
            if not version:
                break
    else:
        rows = [{{"t": float(a), "y": float(b)}} for a, b in zip(t, rng.standard_normal(n))]
        while True:
            write_csv(path, rows, ["t", "y"])
            if not version:
                break
    """
)


def _run_and_kill(tmp_path, kind, path, watch):
    """Write version 0 completely, then start writing version 1 and SIGKILL the writer while the
    file being written (``watch()``: its path) exists and is growing."""
    script = tmp_path / "writer.py"
    script.write_text(_WRITER.format(root=ROOT))
    subprocess.run([sys.executable, str(script), kind, str(path), "0"], check=True, timeout=60)
    old = path.read_bytes()
    proc = subprocess.Popen([sys.executable, str(script), kind, str(path), "1"])
    deadline = time.time() + 60
    try:
        while time.time() < deadline:
            f = watch()
            if f is not None:
                try:
                    size = os.path.getsize(f)
                except OSError:
                    size = 0
                if 0 < size and (f != str(path) or size != len(old)):
                    break
            time.sleep(0.001)
        else:  # pragma: no cover
            pytest.fail("the writer never started writing")
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    return old


def _tmp_watch(d):
    def watch():
        tmps = _tmp_files(d)
        return os.path.join(d, tmps[0]) if tmps else None
    return watch


@pytest.mark.parametrize("kind", ["npz", "csv"])
def test_kill_during_write_leaves_the_old_or_the_new_complete_file(tmp_path, kind):
    path = tmp_path / ("r.npz" if kind == "npz" else "rows.csv")
    old = _run_and_kill(tmp_path, kind, path, _tmp_watch(str(tmp_path)))
    data = path.read_bytes()
    if kind == "npz":
        r = SimulationResult.load_npz(path)  # a truncated zip would raise here
        assert r.params["version"] in (0, 1)
        assert r.t.size == (10 if r.params["version"] == 0 else 300_000)
        if data == old:
            assert r.params["version"] == 0
    else:
        lines = data.decode().splitlines()
        assert data.endswith(b"\n") and lines[0] == "t,y"
        assert len(lines) - 1 in (10, 300_000)  # every row, of one version or the other
    # the killed write left at most its own temporary file (hidden, never mistaken for output)
    assert all(f.startswith(".") for f in _tmp_files(tmp_path))


def test_control_a_plain_write_killed_midway_is_truncated(tmp_path):
    path = tmp_path / "plain.npz"
    _run_and_kill(tmp_path, "plain", path, lambda: str(path))
    with pytest.raises((zipfile.BadZipFile, ValueError, EOFError, OSError)):
        with np.load(path) as f:
            for k in f.files:
                f[k]


# ----------------------------------------------------------------------------------------------
# a run's output set (drill simulate): replaced as a whole or not at all; disk full in one line
# ----------------------------------------------------------------------------------------------
import errno  # noqa: E402
import shutil  # noqa: E402

from drill._io import LOCK_NAME, MANIFEST, check_output_set, os_error_message, output_set  # noqa: E402
from drill.cli import main  # noqa: E402
from drill.studies.config import dumps_toml  # noqa: E402
from drill.studies.config_runs import quick_numerics, run_config  # noqa: E402


def _config(tmp_path, name="c.toml", T=0.2, dt=0.01, cells=8, level=0.5) -> str:
    d = {"title": "output set",
         "model": {"length": 1.0, "density": 1.0, "shear_modulus": 1.0, "bit_inertia": 1.0, "Gamma": 1.0,
                   "bit_friction": {"law": "coulomb", "level": level, "viscous": 0.1}},
         "torque": {"form": "ramp", "value": -1.0, "ramp_time": 1.0},
         "numerics": {"T": T, "dt": dt, "cells": cells}}
    p = tmp_path / name
    p.write_text(dumps_toml(d))
    return str(p)


def _snapshot(d) -> dict:
    """The files of ``d`` and their bytes (the lock file, which holds the last owner's pid, aside)."""
    return {f: (d / f).read_bytes() for f in sorted(os.listdir(d)) if f != LOCK_NAME}


def test_output_set_moves_all_files_then_the_manifest_and_an_error_keeps_the_old_set(tmp_path):
    with output_set(tmp_path) as stage:
        for n in ("a.bin", "b.json"):
            with open(os.path.join(stage, n), "w") as fh:
                fh.write(n * 3)
    assert check_output_set(tmp_path) == {"a.bin": 15, "b.json": 18}
    before = _snapshot(tmp_path)
    with pytest.raises(RuntimeError, match="boom"):
        with output_set(tmp_path) as stage:
            with open(os.path.join(stage, "a.bin"), "w") as fh:
                fh.write("new")
            raise RuntimeError("boom")
    assert _snapshot(tmp_path) == before and _tmp_files(tmp_path) == []
    os.remove(tmp_path / "b.json")
    with pytest.raises(ValueError, match=r"b.json is missing or differs from manifest.json"):
        check_output_set(tmp_path)
    os.remove(tmp_path / MANIFEST)
    with pytest.raises(ValueError, match=r"has no manifest.json: its output set is incomplete"):
        check_output_set(tmp_path)


@pytest.mark.parametrize("code, tag", [(errno.ENOSPC, "[ENOSPC, errno 28] No space left on device"),
                                       (errno.EROFS, "[EROFS, errno 30] Read-only file system"),
                                       (errno.EIO, "[EIO, errno 5] Input/output error")])
def test_simulate_failing_to_write_keeps_the_earlier_set_and_says_path_and_errno(tmp_path, monkeypatch,
                                                                                 capsys, code, tag):
    out = tmp_path / "run"
    assert main(["simulate", _config(tmp_path), "--out", str(out), "--no-plots"]) == 0
    capsys.readouterr()
    before = _snapshot(out)
    assert set(before) == {"result.npz", "timeseries.csv", "summary.json", MANIFEST}
    real, calls = os.fsync, {"n": 0}

    def fsync(fd):  # the second file of the new set cannot be made durable: the disk is full
        calls["n"] += 1
        if calls["n"] >= 2:
            raise OSError(code, os.strerror(code))
        return real(fd)
    monkeypatch.setattr(os, "fsync", fsync)
    rc = main(["simulate", _config(tmp_path, "c2.toml", level=0.3), "--out", str(out), "--no-plots"])
    monkeypatch.undo()
    err = capsys.readouterr().err.strip()
    assert rc == 1 and "\n" not in err and "Traceback" not in err, err
    assert err.startswith("drill simulate: error: cannot write ") and tag in err and str(out) in err, err
    after = _snapshot(out)
    assert after == before                      # the earlier set, whole: no new file beside old ones
    assert check_output_set(out)


@pytest.mark.skipif(not sys.platform.startswith("linux") or os.geteuid() != 0 or shutil.which("mount") is None,
                    reason="needs root and mount(8) for a real tmpfs")
def test_simulate_on_a_real_read_only_and_a_real_full_tmpfs(tmp_path, capsys):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        out = mnt / "run"
        assert main(["simulate", _config(tmp_path), "--out", str(out), "--no-plots"]) == 0
        capsys.readouterr()
        before = _snapshot(out)
        subprocess.run(["mount", "-o", "remount,ro", str(mnt)], check=True)
        rc = main(["simulate", _config(tmp_path, "c2.toml", level=0.3), "--out", str(out), "--no-plots"])
        err = capsys.readouterr().err.strip()
        assert rc == 1 and "\n" not in err and "Read-only file system" in err and "EROFS" in err, err
        assert _snapshot(out) == before
        subprocess.run(["mount", "-o", "remount,rw", str(mnt)], check=True)
        # a run whose set does not fit into the 1 MB: ENOSPC, and the earlier set stays whole
        rc = main(["simulate", _config(tmp_path, "big.toml", T=5.0, dt=5e-4, cells=50), "--out", str(out),
                   "--no-plots"])
        err = capsys.readouterr().err.strip()
        assert rc == 1 and "\n" not in err and "[ENOSPC, errno 28]" in err, err
        assert _snapshot(out) == before and check_output_set(out)
        assert [f for f in os.listdir(out) if TMP_MARK in f] == []
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_os_error_message_names_path_and_errno():
    assert os_error_message(OSError(errno.ENOSPC, "No space left on device", "/x/y.npz")) == \
        "cannot write /x/y.npz: [ENOSPC, errno 28] No space left on device"
    assert "(path unknown)" in os_error_message(OSError("weird"))


@pytest.mark.parametrize("T, dt, cells", [(10.0, 1e-3, 200), (1.0, 0.03, 1), (0.7, 0.1, 3), (0.05, 0.01, 17),
                                          (1.0, 0.3, 4), (3.0, 1e-3, None)])
def test_quick_keeps_T_and_never_raises_cells(T, dt, cells):
    kw = {"T": T, "dt": dt} if cells is None else {"T": T, "dt": dt, "cells": cells}
    new, report = quick_numerics(kw)
    assert new["T"] == T
    n = T / new["dt"]
    assert abs(n - round(n)) < 1e-9 * n and round(n) >= 1           # a whole number of steps to T
    assert new["dt"] >= dt * (1 - 1e-12) or round(T / dt) < 4        # coarser (unless T < 4 dt)
    if cells is not None:
        assert new["cells"] <= cells and new["cells"] >= min(cells, 4)
    assert set(report) == {k for k in ("dt", "cells") if k in kw and new[k] != kw[k]}
    for k, v in report.items():
        assert v == {"config": kw[k], "quick": new[k]}


def test_simulate_quick_reports_what_it_changed(tmp_path):
    s = run_config(_config(tmp_path, T=0.7, dt=0.01, cells=1), str(tmp_path / "q"), quick=True, plots=False)
    assert s["T"] == 0.7 if "T" in s else True
    assert s["quick"]["dt"]["config"] == 0.01 and s["quick"]["dt"]["quick"] == pytest.approx(0.7 / 18)
    assert "cells" not in s["quick"]                                 # cells = 1 stays 1
    assert s["cells"] == 1 if "cells" in s else True


def test_a_staging_directory_left_by_a_killed_run_is_removed_by_the_next(tmp_path):
    left = tmp_path / f".drill-set.abc{TMP_MARK}"
    left.mkdir()
    (left / "result.npz").write_bytes(b"half")
    with output_set(tmp_path) as stage:
        open(os.path.join(stage, "x.txt"), "w").close()
    assert sorted(os.listdir(tmp_path)) == [MANIFEST, "x.txt"]
