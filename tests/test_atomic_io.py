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
