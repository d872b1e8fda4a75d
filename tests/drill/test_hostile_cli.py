"""Catalogue of hostile inputs to the ``drill`` command (issue 28, the CLI, files and studies
classes): each entry is a command line built in a fresh directory; the command must refuse it
with exit status 2 (or 1 where the input is fine and the machine is not: a full disk), one line
on stderr matching the entry's pattern (the parameter or the file named), no traceback, no raw
control character, and no partial files: the output directory is left as the entry made it
(absent, or with the same files and bytes).

The entries are grouped by the classes of the issue: budgets before allocation, hangs and
unreadable inputs, sweep axes and cases, silently ignored config content, writes outside the
output folder.  Other catalogues: tests/test_bad_inputs.py (the API and the CLI, issue 8),
tests/test_fuzz_cli.py (generated documents)."""
from __future__ import annotations

import errno
import os
import re
import socket
import threading
from dataclasses import dataclass, field
from typing import Callable

import pytest
from _limits import time_limit

import drill._io
from drill.cli import main
from drill.studies.config import dumps_toml

#: the hang guard of every entry (each refusal takes well under a second; the FIFO entry would block forever)
TIMEOUT_S = 60


def cfg_dict() -> dict:
    return {"title": "tiny",
            "model": {"length": 1.0, "density": 1.0, "shear_modulus": 1.0, "bit_inertia": 1.0, "Gamma": 1.0,
                      "bit_friction": {"law": "coulomb", "level": 0.5, "viscous": 0.1}},
            "torque": {"form": "ramp", "value": -1.0, "ramp_time": 1.0},
            "numerics": {"T": 0.1, "dt": 0.01, "cells": 8}}


def closed_dict() -> dict:
    d = cfg_dict()
    del d["torque"]
    d["controller"] = {"funnel": {"a": 8.0, "b": 1.0, "d": 0.1}, "yref": 5.0, "k": 1.0}
    d["numerics"] = {"T": 0.2, "dt": 0.01, "cells": 10}
    return d


def write(tp, d_or_text, name="case.toml") -> str:
    p = tp / name
    if isinstance(d_or_text, bytes):
        p.write_bytes(d_or_text)
    else:
        p.write_text(d_or_text if isinstance(d_or_text, str) else dumps_toml(d_or_text))
    return str(p)


def edited(edit, base=cfg_dict) -> dict:
    d = base()
    edit(d)
    return d


@dataclass
class Entry:
    id: str
    argv: Callable     # argv(tmp_path) -> the command line (lists the out directory as tmp_path / "o")
    match: str
    rc: int = 2
    env: dict = field(default_factory=dict)
    patch: Callable | None = None   # patch(monkeypatch) before the run


def sim(cfg) -> Callable:
    return lambda tp: ["simulate", cfg(tp), "--out", str(tp / "o"), "--no-plots"]


def sweep(cfg, *sets: str, extra: tuple = ()) -> Callable:
    def argv(tp):
        a = ["sweep", cfg(tp)]
        for s in sets:
            a += ["--set", s]
        return a + ["--out", str(tp / "o"), "--workers", "1", "--no-progress", *extra]
    return argv


def cfg(edit=None, base=cfg_dict) -> Callable:
    return lambda tp: write(tp, edited(edit or (lambda d: None), base))


def text(t) -> Callable:
    return lambda tp: write(tp, t)


def fifo(tp) -> str:
    p = tp / "fifo.toml"
    os.mkfifo(p)
    return str(p)


def deep_toml(tp) -> str:
    return write(tp, dumps_toml(cfg_dict()) + "x = " + "[" * 5000 + "]" * 5000 + "\n")


def big_toml(tp) -> str:
    p = tp / "big.toml"
    p.write_text(dumps_toml(cfg_dict()))
    with open(p, "r+b") as fh:   # sparse: 17 MB without writing them
        fh.truncate(17 * 2 ** 20)
    return str(p)


def latin1(tp) -> str:
    return write(tp, dumps_toml(cfg_dict()).replace('"tiny"', '"ti\xe9ny"').encode("latin-1"), "latin1.toml")


def setitem(path: str, value):
    def edit(d):
        keys = path.split(".")
        cur = d
        for k in keys[:-1]:
            cur = cur.setdefault(k, {})
        cur[keys[-1]] = value
    return edit


def enospc_on_lock_write(mp):
    real = os.pwrite

    def pwrite(fd, data, offset):
        if data.startswith(b"pid "):    # the lock file's owner line
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, data, offset)
    mp.setattr(os, "pwrite", pwrite)


LONG = "/".join(["d" * 200] * 30)
BUDGET = {"DRILL_MAX_MEMORY": "20M"}

ENTRIES = [
    # -- budgets before allocation: refused by the run's plan, nothing of the run's size allocated --
    Entry("budget-time-grid-4e7-steps", sim(cfg(setitem("numerics", {"T": 40.0, "dt": 1e-6, "cells": 2}))),
          r"dt: the run \(cells = 2, 4e\+07 steps\) needs about .* more than the 21 MB available", env=BUDGET),
    Entry("budget-characteristics-open-loop",
          sim(cfg(setitem("numerics", {"T": 40.0, "dt": 1e-6, "solver": "characteristics"}))),
          r"dt: the run \(cells = 1e\+06, 4e\+07 steps\) needs about .* of memory", env=BUDGET),
    Entry("budget-characteristics-closed-loop",
          sim(cfg(lambda d: d.update(numerics={"T": 40.0, "dt": 1e-6, "solver": "characteristics"},
                                     controller=dict(closed_dict()["controller"], k=50.0, mode="measured")),
                  base=lambda: {k: v for k, v in cfg_dict().items() if k != "torque"})),
          r"dt: the run \(cells = 1e\+06, 4e\+07 steps\) needs about .* of memory", env=BUDGET),
    Entry("budget-characteristics-work", sim(cfg(setitem("numerics", {"T": 1.0, "dt": 1e-3,
                                                                       "solver": "characteristics"}))),
          r"the run \(cells = 1000, 1000 steps\) needs about 1e\+06 cell-steps of work, more than the limit 1e\+05",
          env={"DRILL_MAX_WORK": "100000"}),
    Entry("budget-layered-plant",
          sim(cfg(lambda d: (d["model"].pop("length"), d["model"].pop("density"), d["model"].pop("shear_modulus"),
                             d["model"].update(sections=[{"length": 0.5, "density": 1.0, "shear_modulus": 1.0},
                                                         {"length": 0.5, "density": 2.0, "shear_modulus": 1.0}]),
                             d.update(numerics={"T": 40.0, "dt": 1e-5, "solver": "layered"})))),
          r"(cells|dt): the run \(cells = 120711, 4e\+06 steps\) needs about .* of memory", env=BUDGET),
    Entry("budget-sweep-case", sweep(cfg(), "numerics.dt=0.01,1e-9"),
          r"with \{'numerics\.dt': 1e-09\}: .*dt", env=BUDGET),
    # -- hangs and unreadable inputs ----------------------------------------------------------------
    Entry("config-fifo-simulate", lambda tp: ["simulate", fifo(tp), "--out", str(tp / "o")],
          r"config file .*fifo\.toml is not a regular file"),
    Entry("config-fifo-sweep", sweep(fifo, "model.density=1,2"), r"sweep config .*fifo\.toml is not a regular file"),
    Entry("config-fifo-converge", lambda tp: ["converge", fifo(tp), "--out", str(tp / "o"), "--quick"],
          r"config file .*fifo\.toml is not a regular file"),
    Entry("title-1MB", lambda tp: ["simulate", write(tp, edited(setitem("title", "a" * 2 ** 20))), "--out",
                                   str(tp / "o")], r"title must be at most 500 characters .*got 1048576"),
    Entry("title-nested-mathtext", lambda tp: ["simulate", write(tp, edited(setitem(
        "title", "$" + "x^{" * 40 + "1" + "}" * 40 + "$"))), "--out", str(tp / "o")],
          r"title must nest braces at most 20 deep .*got 40"),
    Entry("title-500-nested-dollars", lambda tp: ["simulate", write(tp, edited(setitem(
        "title", "$\\sqrt{" * 60 + "x" + "}$" * 60))), "--out", str(tp / "o")], r"title must"),
    Entry("sweep-config-nested-5000", sweep(deep_toml, "model.density=1,2"), r"case\.toml is not valid TOML: nested too deeply"),
    Entry("sweep-config-nested-40", sweep(text(dumps_toml(cfg_dict()) + "x = " + "[" * 40 + "]" * 40 + "\n"),
                                          "model.density=1,2"), r"nests tables or arrays more than 32 deep"),
    Entry("sweep-config-17MB", sweep(big_toml, "model.density=1,2"), r"sweep config .*big\.toml is larger than 16 MB"),
    Entry("sweep-config-not-utf8", sweep(latin1, "model.density=1,2"),
          r"sweep config .*latin1\.toml is not UTF-8 text \(byte \d+\)"),
    Entry("simulate-config-not-utf8", lambda tp: ["simulate", latin1(tp), "--out", str(tp / "o")],
          r"config file .*latin1\.toml is not UTF-8 text"),
    Entry("out-path-too-long", lambda tp: ["simulate", write(tp, cfg_dict()), "--out", str(tp / LONG), "--no-plots"],
          r"cannot use the path .*…\[\d+ characters\]….*: File name too long \(bad input\)"),
    Entry("config-path-too-long", lambda tp: ["simulate", str(tp / LONG / "c.toml"), "--out", str(tp / "o")],
          r"config file .*…\[\d+ characters\]….* cannot be read: File name too long"),
    Entry("lock-write-disk-full", sim(cfg()), r"cannot write .*o/\.drill\.lock: \[ENOSPC, errno 28\]", rc=1,
          patch=enospc_on_lock_write),
    # -- sweep axes and cases ----------------------------------------------------------------------
    Entry("axis-empty-values", sweep(cfg(), "model.length=,,,"), r"--set model\.length: no values"),
    Entry("axis-repeated", sweep(cfg(), "model.length=1,2", "model.length=3"), r"--set model\.length is given twice"),
    Entry("axis-million-cases", sweep(cfg(), *[f"model.{k}=" + ",".join(str(i) for i in range(1, 101))
                                              for k in ("length", "density", "Gamma")]),
          r"--max-cases: the sweep has 1000000 cases \(100 model\.length x 100 model\.density x 100 model\.Gamma\)"),
    Entry("axis-over-max-cases", sweep(cfg(), "model.length=1,2,3", extra=("--max-cases", "2")),
          r"--max-cases: the sweep has 3 cases"),
    Entry("axis-solver-layered-with-cells", sweep(cfg(), "numerics.solver=fast,layered"),
          r"with \{'numerics\.solver': 'layered'\}: cells must be None for the layered solver"),
    Entry("axis-mode-oracle-measured", sweep(cfg(base=closed_dict), "controller.mode=oracle,measured"),
          r"with \{'controller\.mode': 'measured'\}: measured mode needs solver='characteristics'"),
    Entry("key-control-characters", sweep(cfg(), "model.dens\x1b[31mity=1,2"),
          r"unknown key 'dens\\x1b\[31mity' in \[model\]"),
    Entry("resume-header-nul-byte", lambda tp: _resume_on(tp, b"case_id,model.density\0,y\nabc,1,2\n"),
          r"sweep\.csv is not a sweep CSV \(a NUL byte on line 1\)"),
    Entry("resume-header-renamed-column", lambda tp: _resume_renamed(tp),
          r"its parameter columns \['model\.densty', 'config_json'\] are not this sweep's \['model\.density', "
          r"'config_json'\]"),
    Entry("resume-header-renamed-result-column", lambda tp: _resume_renamed(tp, b"y_final", b"y_fnal"),
          r"sweep\.csv: column \d+ is 'y_fnal' where this sweep writes 'y_final' \(renamed",
          patch=lambda mp: _no_case_runs(mp)),
    Entry("resume-header-dropped-result-column", lambda tp: _resume_renamed(tp, b",failure\n", b"\n", rows=True),
          r"sweep\.csv: its header lacks the column 'failure' of this sweep", patch=lambda mp: _no_case_runs(mp)),
    Entry("resume-hard-linked-csv", lambda tp: _resume_hardlinked(tp), r"sweep\.csv has other hard links"),
    Entry("dask-not-a-scheduler-sweep", lambda tp: sweep(cfg(), "model.density=1,2")(tp)[:-3] + [
        "--dask", _junk_server(), "--no-progress"], r"dask: 'tcp://127\.0\.0\.1:\d+' is not a Dask scheduler"),
    Entry("dask-not-a-scheduler-converge", lambda tp: [
        "converge", write(tp, edited(setitem("numerics", {"T": 0.2, "dt": 0.02, "cells": 4}))), "--quick", "--out",
        str(tp / "o"), "--dask", _junk_server(), "--no-progress"],
          r"dask: 'tcp://127\.0\.0\.1:\d+' is not a Dask scheduler"),
    Entry("converge-quick-horizon-zero", lambda tp: ["converge", write(tp, edited(setitem(
        "numerics", {"T": 10.0, "dt": 5.0, "cells": 4}))), "--quick", "--out", str(tp / "o"), "--no-progress"],
          r"numerics\.dt = 5: --quick runs the horizon min\(T, 2\) = 2 .* 0 steps; dt must be at most 4"),
    # -- silently ignored config content -----------------------------------------------------------
    Entry("output-table-converge", lambda tp: ["converge", write(tp, edited(setitem("output", {"png": True}))),
                                               "--quick", "--out", str(tp / "o"), "--no-progress"],
          r"\[output\] has keys \(png\) that drill converge does not read"),
    Entry("output-table-simulate", sim(cfg(setitem("output", {"format": "svg"}))), r"\[output\] has keys \(format\)"),
    Entry("output-table-sweep", sweep(cfg(setitem("output", {"dir": "x"})), "model.density=1,2"),
          r"\[output\] has keys \(dir\)"),
    Entry("convergence-levels-many-simulate", sim(cfg(setitem("convergence", {"levels": "many"}))),
          r"convergence\.levels must be a number, got 'many'"),
    # -- figures ------------------------------------------------------------------------------------
    Entry("figure-dpi-zero", lambda tp: ["simulate", write(tp, cfg_dict()), "--out", str(tp / "o"), "--dpi", "0"],
          r"--dpi must be a number in \[10, 2400\], got 0"),
    Entry("figure-format-unknown", lambda tp: ["simulate", write(tp, cfg_dict()), "--out", str(tp / "o"),
                                               "--format", "jpg"], r"--format: invalid choice: 'jpg'"),
    # -- output sets: an earlier set is replaced as a whole or kept -----------------------------------
    Entry("output-set-file-is-a-directory", lambda tp: _earlier_set(tp, dir_for="summary.json") + [],
          r"o/summary\.json is a directory where the output set writes a file"),
    Entry("output-set-install-fails", lambda tp: _earlier_set(tp), r"cannot use the path .*: Operation not permitted",
          patch=lambda mp: _rename_fails(mp, "timeseries.csv")),
    # -- writes outside the output folder --------------------------------------------------------------
    Entry("report-run-dir-a-symlink", lambda tp: _report_with_link(tp),
          r"o/l1_oracle is a symbolic link; drill report writes its runs only into directories inside --out"),
    Entry("convergence-unknown-key-sweep", sweep(cfg(setitem("convergence", {"levls": 3})), "model.density=1,2"),
          r"unknown key 'levls' in \[convergence\]"),
]

assert len({e.id for e in ENTRIES}) == len(ENTRIES), "duplicate ids"


_SERVERS: list = []


@pytest.fixture(autouse=True)
def _close_servers():
    yield
    while _SERVERS:
        _SERVERS.pop().close()


def _junk_server() -> str:
    """A TCP service on 127.0.0.1 that is not a Dask scheduler: it answers every connection with
    64 bytes 0xff (read by a Dask client as an absurd frame length)."""
    pytest.importorskip("dask.distributed")
    srv = socket.create_server(("127.0.0.1", 0))
    _SERVERS.append(srv)

    def serve():
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            with c:
                try:
                    c.sendall(b"\xff" * 64)
                    c.recv(65536)
                except OSError:
                    pass
    threading.Thread(target=serve, daemon=True).start()
    return f"tcp://127.0.0.1:{srv.getsockname()[1]}"


def _resume_on(tp, content: bytes) -> list[str]:
    (tp / "o").mkdir()
    (tp / "o" / "sweep.csv").write_bytes(content)
    return sweep(cfg(), "model.density=1,2", extra=("--resume",))(tp)


def _resume_renamed(tp, old: bytes = b"model.density", new: bytes = b"model.densty", rows: bool = False) -> list[str]:
    """A finished sweep whose column ``old`` was renamed ``new`` in the header (``rows``: also in
    the rows, which then keep their field count), resumed with one more value: refused before the
    new case is computed."""
    assert main(sweep(cfg(), "model.density=1")(tp)) == 0
    p = tp / "o" / "sweep.csv"
    text = p.read_bytes()
    head, _, body = text.partition(b"\n")
    if rows:
        head, body = (head + b"\n").replace(old, new, 1), body.replace(b",False,\n", b",False\n")
        p.write_bytes(head + body)
    else:
        p.write_bytes(head.replace(old, new, 1) + b"\n" + body)
    return sweep(cfg(), "model.density=1,2", extra=("--resume",))(tp)


def _no_case_runs(mp):
    """A sweep case that runs fails the entry: the refusal must come before any work."""
    def boom(*a, **k):
        raise AssertionError("a sweep case ran before the resume was refused")
    mp.setattr("drill.studies.config_runs.simulate", boom)


def _resume_hardlinked(tp) -> list[str]:
    assert main(sweep(cfg(), "model.density=1")(tp)) == 0
    os.link(tp / "o" / "sweep.csv", tp / "elsewhere.csv")
    return sweep(cfg(), "model.density=1,2", extra=("--resume",))(tp)


def _earlier_set(tp, dir_for: str | None = None) -> list[str]:
    """DIR holding the set of an earlier ``drill simulate`` (and, with ``dir_for``, a directory with
    a file in it where the rerun writes that member); returns the rerun's command line."""
    argv = ["simulate", write(tp, cfg_dict()), "--out", str(tp / "o"), "--no-plots"]
    assert main(argv) == 0
    if dir_for is not None:
        os.remove(tp / "o" / dir_for)
        (tp / "o" / dir_for).mkdir()
        (tp / "o" / dir_for / "keep").write_text("mine")
    return ["simulate", write(tp, edited(setitem("numerics.T", 0.2)), "rerun.toml"), "--out", str(tp / "o")]


def _rename_fails(mp, name: str):
    """os.rename refuses to move ``name`` into place (as onto an immutable file): EPERM."""
    real = os.rename

    def rename(src, dst, **kw):
        if os.path.basename(os.fspath(dst)) == name and ".drill-set." in os.fspath(src):
            raise PermissionError(errno.EPERM, os.strerror(errno.EPERM), os.fspath(dst))
        return real(src, dst, **kw)
    mp.setattr(os, "rename", rename)


def _report_with_link(tp) -> list[str]:
    (tp / "elsewhere").mkdir()
    (tp / "elsewhere" / "theirs.txt").write_text("not yours")
    (tp / "o").mkdir()
    (tp / "o" / "l1_oracle").symlink_to(tp / "elsewhere", target_is_directory=True)
    return ["report", "--quick", "--out", str(tp / "o")]


def _snapshot(d) -> dict | None:
    """Every file under ``d`` (not following links) -> its bytes (a link: its target; a FIFO or
    other special file: its kind); None for a tree without files."""
    import stat

    if not os.path.lexists(d):
        return None
    out = {}
    for root, dirs, files in os.walk(d):
        for n in files + [x for x in dirs if os.path.islink(os.path.join(root, x))]:
            p = os.path.join(root, n)
            mode = os.lstat(p).st_mode
            if stat.S_ISLNK(mode):
                out[os.path.relpath(p, d)] = "link to " + os.readlink(p)
            elif stat.S_ISREG(mode):
                with open(p, "rb") as fh:
                    out[os.path.relpath(p, d)] = fh.read()
            else:
                out[os.path.relpath(p, d)] = f"special {stat.S_IFMT(mode):o}"
    return out or None          # an empty directory is no partial file


@pytest.mark.parametrize("entry", ENTRIES, ids=[e.id for e in ENTRIES])
def test_hostile_input_is_refused_naming_it(entry, tmp_path, capsys, monkeypatch):
    for k, v in entry.env.items():
        monkeypatch.setenv(k, v)
    argv = entry.argv(tmp_path)
    if entry.patch is not None:
        entry.patch(monkeypatch)
    before = _snapshot(tmp_path)         # the output directory and everything beside it
    with time_limit(TIMEOUT_S):
        try:
            rc = main(argv)
        except SystemExit as e:   # argparse's usage errors
            rc = e.code
    monkeypatch.undo()
    err = capsys.readouterr().err
    assert rc == entry.rc, (rc, err)
    assert re.search(entry.match, err), err
    assert "Traceback" not in err and "\x1b" not in err
    assert len(err) < 2000, len(err)          # one line; a long path is shortened
    assert _snapshot(tmp_path) == before, "partial files left (in the output directory or elsewhere)"


def test_an_empty_sweep_csv_hard_linked_elsewhere_is_not_appended_to(tmp_path, capsys):
    (tmp_path / "o").mkdir()
    (tmp_path / "elsewhere.csv").write_bytes(b"")
    os.link(tmp_path / "elsewhere.csv", tmp_path / "o" / "sweep.csv")
    assert main(sweep(cfg(), "model.density=1,2")(tmp_path)) == 0
    assert (tmp_path / "elsewhere.csv").read_bytes() == b""          # the other name is untouched
    assert os.stat(tmp_path / "o" / "sweep.csv").st_nlink == 1
    assert len((tmp_path / "o" / "sweep.csv").read_text().splitlines()) == 3
    capsys.readouterr()


def test_catalogue_counts():
    """The classes of issue 28 each have entries (counted for the note)."""
    ids = [e.id for e in ENTRIES]
    for prefix, least in (("budget-", 5), ("config-", 4), ("title-", 3), ("sweep-config-", 4), ("axis-", 5),
                          ("output-", 4), ("figure-", 2), ("report-", 1), ("resume-", 5), ("dask-", 2)):
        assert sum(i.startswith(prefix) for i in ids) >= least, prefix
    assert len(ENTRIES) >= 45


# ----------------------------------------------------------------------------------------------
# what an accepted run leaves: one whole output set, strict JSON with provenance, no lock file
# ----------------------------------------------------------------------------------------------
def _no_constants(name):
    raise AssertionError(f"not JSON: {name}")


def test_a_rerun_replaces_the_set_as_a_whole(tmp_path, capsys):
    """A rerun with --no-plots leaves no figure of the earlier run; the manifest lists the set; no
    staging, backup or lock file stays."""
    out = tmp_path / "o"
    (out).mkdir()
    (out / "mine.txt").write_text("the user's")           # not in any manifest: never touched
    c = write(tmp_path, cfg_dict())
    assert main(["simulate", c, "--out", str(out), "--format", "svg", "--dpi", "50"]) == 0
    assert (out / "simulation.svg").exists() and not (out / "simulation.png").exists()
    assert main(["simulate", c, "--out", str(out), "--no-plots"]) == 0
    assert sorted(os.listdir(out)) == ["manifest.json", "mine.txt", "result.npz", "summary.json", "timeseries.csv"]
    assert drill._io.check_output_set(out).keys() == {"result.npz", "summary.json", "timeseries.csv"}
    assert main(["reproduce", "paper", "--quick", "--out", str(tmp_path / "r")]) == 0
    assert any(n.endswith(".png") for n in os.listdir(tmp_path / "r"))
    assert main(["reproduce", "paper", "--quick", "--no-plots", "--out", str(tmp_path / "r")]) == 0
    assert sorted(os.listdir(tmp_path / "r")) == ["manifest.json", "result.npz", "summary.json"]
    capsys.readouterr()


def test_summary_json_is_strict_json_with_provenance(tmp_path, capsys):
    import json

    c = write(tmp_path, cfg_dict())
    assert main(["simulate", c, "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("tiny: ok; T = 0.1, dt = 0.01, 10 steps") and len(first) < 300   # a short summary
    for d in ("o",):
        s = json.loads((tmp_path / d / "summary.json").read_text(), parse_constant=_no_constants)
        p = s["provenance"]
        assert p["drill_version"] == __import__("drill").__version__
        assert p["command"] == ["drill", "simulate", c, "--out", str(tmp_path / "o"), "--no-plots"]
        assert p["config"] == cfg_dict()          # the config as run
    assert main(["reproduce", "paper", "--quick", "--no-plots", "--out", str(tmp_path / "r")]) == 0
    s = json.loads((tmp_path / "r" / "summary.json").read_text(), parse_constant=_no_constants)
    assert s["provenance"]["config"]["case"] == "paper" and s["provenance"]["command"][:2] == ["drill", "reproduce"]
    assert not os.path.exists(tmp_path / "o" / drill._io.LOCK_NAME)
    assert not os.path.exists(tmp_path / "r" / drill._io.LOCK_NAME)


def test_non_finite_numbers_are_null_and_listed():
    import io
    import json

    import numpy as np

    fh = io.StringIO()
    drill._io.dump_json({"a": float("inf"), "b": [1.0, np.float64("nan")], "c": {"d": -np.inf}, "e": 2}, fh)
    d = json.loads(fh.getvalue(), parse_constant=_no_constants)
    assert d["a"] is None and d["b"] == [1.0, None] and d["c"] == {"d": None} and d["e"] == 2
    assert d["null_values"]["entries"] == {"a": "inf", "b[1]": "nan", "c.d": "-inf"}
    assert "Infinity" in d["null_values"]["why"]


def test_the_kernel_compile_is_announced_once(tmp_path, capsys, monkeypatch):
    import drill.cli as cli

    monkeypatch.setattr(cli, "_kernel_cache_cold", lambda: True)
    monkeypatch.setattr(cli, "_ANNOUNCED", False)
    c = write(tmp_path, cfg_dict())
    for _ in range(2):
        assert main(["simulate", c, "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    assert capsys.readouterr().err.count("compiling the numerical kernels") == 1


@pytest.mark.parametrize("entry", [e for e in ENTRIES if e.id.startswith("budget-")], ids=lambda e: e.id)
def test_a_refused_budget_allocates_nothing_of_the_runs_size(entry, tmp_path, capsys, monkeypatch):
    """The refusal comes before the time grid, the plant or its histories are allocated: the
    traced peak of the refused command (imports warmed by a first call) stays under 2 MB (measured 0.15 MB), where
    the runs would need 0.5-42 GB (issue 28: 731 MB before this check on the time grid, 2.8 GB
    for the characteristics solver, 924 MB for the layered plant)."""
    import tracemalloc

    for k, v in entry.env.items():
        monkeypatch.setenv(k, v)
    argv = entry.argv(tmp_path)
    assert main(argv) == 2
    tracemalloc.start()
    try:
        assert main(argv) == 2
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    capsys.readouterr()
    assert peak < 2e6, f"{peak / 1e6:.1f} MB traced before the refusal"


@pytest.mark.parametrize("solver,closed", [("layered", False), ("layered", True), ("characteristics", False),
                                           ("characteristics", True), ("fast", False)])
def test_a_run_within_its_budget_stays_within_the_estimate(solver, closed):
    """The budget's estimate (drill.budget.check_run through the run's plan) bounds what the run
    allocates: the traced peak of a run (compiled kernels warmed by a first run) is at most the
    plan's memory, on the layered plant (two sections), the characteristics solver and the PDE
    plant, open and closed loop (measured 1.4-7 MB against estimates of 4-18 MB; issue 28 saw 924 MB
    on the layered plant under a 20 MB budget before the pipeline's check)."""
    import tracemalloc
    import warnings

    import drill
    from drill.numerics.pipeline import check
    from drill.studies.config import parse_config

    d = cfg_dict() if not closed else {k: v for k, v in closed_dict().items()}
    if solver == "layered":
        for k in ("length", "density", "shear_modulus"):
            del d["model"][k]
        d["model"]["sections"] = [{"length": 0.5, "density": 1.0, "shear_modulus": 1.0},   # the funnel loop
                                  {"length": 0.5, "density": 1.0 if closed else 2.0, "shear_modulus": 1.0}]  # needs ρ, G const
    d["numerics"] = {"T": 10.0, "dt": 1e-3, "solver": solver} | ({"cells": 200} if solver == "fast" else {})
    kw = parse_config(d).simulate_kwargs()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        drill.simulate(**dict(kw, T=0.1))               # compiles and caches whatever the plant needs
        plan = check(**kw)
        tracemalloc.start()
        try:
            drill.simulate(**kw)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    assert peak <= plan.memory, f"{peak / 1e6:.1f} MB traced, estimate {plan.memory / 1e6:.1f} MB"


def test_a_warning_is_one_line_naming_the_command(tmp_path):
    """A warning of a run reaches the console as ``drill CMD: warning: ... (Category)``, not as
    Python's ``/path/to/the/console/script:8: UserWarning: ...`` (a process of its own: inside
    pytest warnings are recorded, not shown)."""
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = dict(os.environ, PYTHONPATH=root, MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, "-m", "drill.cli", "simulate", write(tmp_path, closed_dict()), "--out",
                        str(tmp_path / "o"), "--no-plots"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "drill simulate: warning: Theorem 4.1: bit friction F_e is not bounded" in p.stderr, p.stderr
    assert "(UserWarning)" in p.stderr and ".py:" not in p.stderr and "warnings.warn" not in p.stderr
