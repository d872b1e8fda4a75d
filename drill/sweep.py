"""Parameter sweeps that scale out and resume.

A sweep evaluates one picklable function ``func(params) -> dict`` on a list of cases and writes
one CSV row per *finished* case, keyed by a case id, flushed and fsynced as soon as the case
finishes.  An interrupted sweep (Ctrl-C, a killed process, a lost worker) therefore resumes with
``resume=True`` (CLI: ``--resume``): the cases whose rows are on disk are not recomputed, and
nothing written is lost or duplicated.  A row cut in half by a kill is detected (no trailing
newline) and dropped on resume.

Executors
---------
* default: a local pool of ``workers`` processes (``workers=1`` runs the cases in-process, one
  after the other).  Each worker runs one case at a time and the parent knows which: a worker
  that dies (SIGKILL, OOM killer, ``os._exit``) loses only its running case, which is reported
  (``SweepError.lost``: id, parameters, "worker died with signal 9 (SIGKILL)"), a new worker
  takes its place and the other cases go on; ``resume=True`` then computes the lost case.
* ``dask=ADDRESS`` or ``dask=client``: a :mod:`dask.distributed` cluster (optional extra,
  imported only then: ``pip install "dask[distributed]"``).

Determinism
-----------
The rows are appended in completion order while the sweep runs (crash safety); when a run
completes (no failure), the file is rewritten atomically in the order of the case list, so the
same cases give byte-identical CSV files on every backend, worker count and resume history.
Floats are written with ``repr`` (shortest round-trip form: read back bit for bit).  Each case
runs with single-threaded BLAS when ``threadpoolctl`` is installed (pool workers also export
OMP/OPENBLAS/MKL_NUM_THREADS=1), so thread-count-dependent reductions cannot differ.

Case ids
--------
A case is a dict of scalar parameters.  Its id is ``params["case_id"]`` if given, otherwise a
stable hash of the parameters (so the id of a case does not depend on its position in the list
and survives re-ordering or extending a sweep).

Progress
--------
A one-line progress bar (cases done, elapsed, estimated time left) on stderr; ``progress=False``
silences it.
"""
from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping

import numpy as np

__all__ = ["Sweep", "SweepResult", "SweepError", "run_sweep", "case_id", "read_rows", "Progress"]

_ID = "case_id"


class SweepError(RuntimeError):
    """Some cases of a sweep raised, or were lost with their worker process.  Their rows are not
    written, so ``resume=True`` retries them.

    ``failures`` maps case id -> error message (the case raised, or its worker died: then the
    message says "worker died with signal 9 (SIGKILL)" / "worker died with exit code 3");
    ``lost`` maps the ids of the cases whose worker died -> ``{"params": ..., "reason": ...}``
    (a subset of ``failures``)."""

    def __init__(self, failures: dict[str, str], path: str, lost: dict[str, dict] | None = None):
        self.failures = dict(failures)
        self.lost = dict(lost or {})
        self.path = path
        lines = "; ".join(f"{k}: {v}" for k, v in list(failures.items())[:5])
        more = "" if len(failures) <= 5 else f" (and {len(failures) - 5} more)"
        nl = len(self.lost)
        lost_txt = f" ({nl} lost with their worker process)" if nl else ""
        super().__init__(
            f"{len(failures)} sweep case(s) failed{lost_txt} and were not written to {path}: {lines}{more}. "
            "Finished cases are on disk; fix the cause and rerun with resume=True (--resume)."
        )


def _scalar(v: Any, where: str) -> Any:
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    if isinstance(v, str):
        return v
    if v is None:
        return ""
    raise ValueError(f"{where} must be a scalar (number, bool or string), got {type(v).__name__}")


def case_id(params: Mapping[str, Any]) -> str:
    """The id of a case: ``params['case_id']`` if present, else a stable 12-hex-digit hash of the
    (sorted) parameters."""
    if _ID in params:
        cid = str(params[_ID])
        if not cid or any(c in cid for c in ",\n\r\""):
            raise ValueError(f"case_id must be a non-empty string without commas/quotes/newlines, got {cid!r}")
        return cid
    canon = json.dumps({k: _scalar(v, f"parameter {k!r}") for k, v in params.items()},
                       sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(canon.encode()).hexdigest()[:12]


def _parse(s: str) -> Any:
    if s == "":
        return ""
    if s in ("True", "False"):
        return s == "True"
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        return s


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def read_rows(path: str, *, repair: bool = False) -> tuple[list[str], list[dict[str, Any]]]:
    """Read a sweep CSV: (header, rows) with values parsed back to int/float/bool/str.

    A trailing partial line (a row cut by a kill: no final newline) is ignored; with
    ``repair=True`` it is also truncated from the file.  Duplicate case ids raise ``ValueError``.
    """
    header, recs = _read_records(path, repair=repair)
    rows = []
    for rec in recs:
        row = {h: _parse(x) for h, x in zip(header, rec)}
        row[_ID] = rec[0]
        rows.append(row)
    return header, rows


def _read_records(path: str, *, repair: bool = False) -> tuple[list[str], list[list[str]]]:
    """(header, records as lists of the CSV text fields) of a sweep CSV; see :func:`read_rows`."""
    with open(path, "rb") as fh:
        data = fh.read()
    if not data:
        return [], []
    end = data.rfind(b"\n")
    if end < len(data) - 1:  # partial last line
        if repair:
            with open(path, "r+b") as fh:
                fh.truncate(end + 1)
                fh.flush()
                os.fsync(fh.fileno())
        data = data[: end + 1]
    if not data:
        return [], []
    reader = csv.reader(io.StringIO(data.decode()))
    header = next(reader)
    if not header or header[0] != _ID:
        raise ValueError(f"{path} is not a sweep CSV (first column must be '{_ID}')")
    recs, seen = [], set()
    for lineno, rec in enumerate(reader, start=2):
        if len(rec) != len(header):
            raise ValueError(f"{path}:{lineno} has {len(rec)} fields, header has {len(header)}")
        if rec[0] in seen:
            raise ValueError(f"{path}:{lineno} duplicates case id {rec[0]!r}")
        seen.add(rec[0])
        recs.append(rec)
    return header, recs


@dataclass
class SweepResult:
    """Rows of a finished sweep, in the order of the case list (plain dicts of scalars)."""

    path: str
    header: list[str]
    rows: list[dict[str, Any]]
    computed: list[str] = field(default_factory=list)  # ids computed in this call
    reused: list[str] = field(default_factory=list)  # ids found on disk (resume)
    wall_s: float = 0.0

    def column(self, name: str) -> np.ndarray:
        if name not in self.header:
            raise ValueError(f"unknown column {name!r}; columns are {self.header}")
        return np.array([r[name] for r in self.rows])

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame(self.rows, columns=self.header)


class Progress:
    """A minimal progress bar on a stream (stderr by default): cases done, elapsed, time left."""

    def __init__(self, total: int, *, enabled: bool = True, stream=None, label: str = "sweep",
                 done: int = 0):
        self.total, self.done0, self.done = total, done, done
        self.enabled = enabled and total > 0
        self.stream = stream if stream is not None else sys.stderr
        self.label = label
        self.t0 = time.perf_counter()
        self._last = 0.0
        self._drawn = -1
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        if self.enabled:
            self._draw(force=True)

    @staticmethod
    def _hms(s: float) -> str:
        if not math.isfinite(s):
            return "--:--"
        s = int(round(s))
        h, m = divmod(s, 3600)
        m, s = divmod(m, 60)
        return f"{h:d}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"

    def _draw(self, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and self._tty and now - self._last < 0.1 and self.done < self.total:
            return
        if not force and not self._tty and self.done < self.total and now - self._last < 5.0:
            return
        self._last = now
        self._drawn = self.done
        el = now - self.t0
        new = self.done - self.done0
        left = (self.total - self.done) * el / new if new > 0 else float("nan")
        width = 24
        fill = int(width * self.done / self.total)
        bar = "#" * fill + "." * (width - fill)
        msg = (f"{self.label} [{bar}] {self.done}/{self.total} cases, {self._hms(el)} elapsed, "
               f"~{self._hms(left)} left")
        self.stream.write(("\r" + msg) if self._tty else (msg + "\n"))
        self.stream.flush()

    def update(self, n: int = 1) -> None:
        self.done += n
        if self.enabled:
            self._draw()

    def close(self) -> None:
        if self.enabled:
            if self._drawn != self.done:
                self._draw(force=True)
            if self._tty:
                self.stream.write("\n")
                self.stream.flush()


class _Writer:
    """Appends rows to the sweep CSV, one flushed + fsynced write per row."""

    def __init__(self, path: str, header: list[str] | None):
        self.path = path
        self.header = header
        self.fh = open(path, "a", newline="")

    def write(self, row: dict[str, Any]) -> list[str]:
        """Append ``row``; returns its CSV record (the text fields, in header order)."""
        if self.header is None:
            keys = [k for k in row if k != _ID]
            self.header = [_ID] + keys
            self._emit(self.header)
        extra = set(row) - set(self.header)
        if extra:
            raise ValueError(f"case {row[_ID]!r} returned columns {sorted(extra)} not in the CSV header "
                             f"{self.header}; every case must return the same keys")
        rec = [_fmt(row.get(h, "")) for h in self.header]
        self._emit(rec)
        return rec

    def _emit(self, rec: list[str]) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(rec)
        self.fh.write(buf.getvalue())
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def _blas_limit():
    """Single-threaded BLAS/OpenMP for the duration of a case (``threadpoolctl`` if installed),
    so that a case computes the same bits on every backend: a multi-threaded BLAS reduction
    (e.g. a long dot product split over threads) depends on the thread count, which differs
    between a pool worker, a Dask worker (whose nanny sets OMP_NUM_THREADS=1) and the caller."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1)


def _call(func: Callable[[dict], Mapping[str, Any]], params: dict) -> dict:
    with _blas_limit():
        out = func(dict(params))
    if not isinstance(out, Mapping):
        raise ValueError(f"sweep function must return a dict of scalars, got {type(out).__name__}")
    return dict(out)


_BLAS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _worker_main(conn, func) -> None:
    """A pool worker: receive (index, params), answer ("ok", index, out) or ("err", index, msg);
    ``None`` ends it.  Ctrl-C is the parent's business (it saves, then terminates the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for k in _BLAS_ENV:  # for anything the case starts itself
        os.environ[k] = "1"
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        idx, params = msg
        try:
            ans = ("ok", idx, _call(func, params))
        except Exception as exc:  # noqa: BLE001 - reported in SweepError
            ans = ("err", idx, f"{type(exc).__name__}: {exc}")
        try:
            conn.send(ans)
        except (BrokenPipeError, EOFError, OSError):
            return
        except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable output
            conn.send(("err", idx, f"the case's output could not be sent back: {type(exc).__name__}: {exc}"))


def _death_reason(exitcode: int | None) -> str:
    if exitcode is None:
        return "worker died (exit status unknown)"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = "unknown signal"
        return f"worker died with signal {-exitcode} ({name})"
    return f"worker died with exit code {exitcode}"


class _Pool:
    """A process pool that knows which case each worker runs.

    One pipe per worker; a worker runs one case at a time.  The parent waits on the pipes and the
    process sentinels (:func:`multiprocessing.connection.wait`), so a worker that dies (SIGKILL,
    OOM killer, ``os._exit``) is noticed at once: its running case -- and only that one -- is
    reported lost with the signal / exit code, a fresh worker replaces it and the sweep goes on.
    (:class:`concurrent.futures.ProcessPoolExecutor` instead breaks as a whole and fails every
    pending case.)"""

    def __init__(self, func, n: int):
        import multiprocessing as mp

        self.ctx = mp.get_context()
        self.func = func
        self.n = n
        self.workers: list[list] = []  # [process, connection, task or None]
        self.started = 0

    def _spawn(self) -> list:
        parent, child = self.ctx.Pipe(duplex=True)
        proc = self.ctx.Process(target=_worker_main, args=(child, self.func), daemon=True,
                                name=f"sweep-worker-{self.started}")
        proc.start()
        child.close()
        self.started += 1
        w = [proc, parent, None]
        self.workers.append(w)
        return w

    def _retire(self, w) -> None:
        w[1].close()
        w[0].join(timeout=5)
        self.workers.remove(w)

    def _give(self, w, task) -> bool:
        """Send ``task`` to worker ``w``; False if ``w`` had died while idle (task not started)."""
        try:
            w[1].send((task[0], task[2]))
        except (BrokenPipeError, EOFError, OSError):
            return False
        w[2] = task
        return True

    def run(self, tasks: list, on_done, on_error, on_lost) -> None:
        """Run ``tasks`` = [(index, case id, params)] and call ``on_done(task, out)``,
        ``on_error(task, message)`` or ``on_lost(task, reason)`` for each, as they finish."""
        from multiprocessing.connection import wait

        queue = list(reversed(tasks))

        def feed(w) -> None:
            while queue:
                task = queue.pop()
                if self._give(w, task):
                    return
                queue.append(task)  # w died while idle: nothing was lost, replace it
                self._retire(w)
                w = self._spawn()
            with contextlib.suppress(BrokenPipeError, EOFError, OSError):
                w[1].send(None)
            self._retire(w)

        for _ in range(min(self.n, len(queue))):
            feed(self._spawn())
        while self.workers:
            busy = [w for w in self.workers if w[2] is not None]
            ready = set(wait([w[1] for w in busy] + [w[0].sentinel for w in busy]))
            for w in busy:
                proc, conn, task = w
                msg = None
                if conn in ready or proc.sentinel in ready:
                    try:
                        if conn.poll():
                            msg = conn.recv()
                    except (EOFError, OSError):
                        msg = None
                    if msg is None and proc.sentinel not in ready and proc.is_alive():
                        continue  # spurious wake-up
                else:
                    continue
                w[2] = None
                if msg is None:  # the worker died while running ``task`` (or closed its pipe)
                    proc.join(timeout=5)
                    if proc.is_alive():  # its pipe is gone, so it can never answer: end it
                        proc.kill()
                        proc.join(timeout=5)
                    on_lost(task, _death_reason(proc.exitcode))
                    self._retire(w)
                    if queue:
                        feed(self._spawn())
                    continue
                kind, _, val = msg
                if kind == "ok":
                    on_done(task, val)
                else:
                    on_error(task, val)
                feed(w)

    def close(self, *, kill: bool) -> None:
        for proc, conn, _ in list(self.workers):
            if kill and proc.is_alive():
                proc.terminate()
            else:
                with contextlib.suppress(BrokenPipeError, EOFError, OSError):
                    conn.send(None)
        for proc, conn, _ in list(self.workers):
            proc.join(timeout=5)
            if proc.is_alive():  # pragma: no cover - a worker that ignores SIGTERM
                proc.kill()
                proc.join(timeout=5)
            conn.close()
        self.workers.clear()


def _make_row(cid: str, params: dict, out: dict) -> dict:
    row = {_ID: cid}
    for k, v in params.items():
        if k != _ID:
            row[k] = _scalar(v, f"parameter {k!r}")
    for k, v in out.items():
        if k in row:
            raise ValueError(f"sweep function output key {k!r} clashes with a parameter name")
        row[k] = _scalar(v, f"output {k!r}")
    return row


def _get_client(dask):
    try:
        from dask.distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "running a sweep on Dask needs the optional extra: pip install \"dask[distributed]\" "
            "(or pip install 'drillfunnel[dask]')"
        ) from exc
    if isinstance(dask, str):
        if not dask:
            raise ValueError("dask address must be a non-empty string like 'tcp://host:8786'")
        return Client(dask), True
    if not isinstance(dask, Client):
        raise ValueError(f"dask must be an address string or a dask.distributed.Client, got {type(dask).__name__}")
    return dask, False


def run_sweep(
    func: Callable[[dict], Mapping[str, Any]],
    cases: Iterable[Mapping[str, Any]],
    path: str,
    *,
    workers: int | None = None,
    dask: Any = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    label: str = "sweep",
) -> SweepResult:
    """Run ``func`` on every case and write ``path`` (CSV) case by case.

    Parameters
    ----------
    func:
        A picklable (module-level) function ``params -> dict`` of scalar outputs.  All cases must
        return the same keys.
    cases:
        Dicts of scalar parameters (optionally with a ``case_id``).  Ids must be unique.
    path:
        The CSV file.  Columns: ``case_id``, the parameters, the outputs.
    workers:
        Local process-pool size (default: ``os.cpu_count()``); 1 runs in-process.
    dask:
        A scheduler address (``'tcp://host:8786'``) or a ``dask.distributed.Client``; then the
        cases run on that cluster instead of the local pool.
    resume:
        Reuse the rows already in ``path`` and compute only the missing cases.
    overwrite:
        Discard an existing ``path``.  Without ``resume`` or ``overwrite`` an existing non-empty
        file is an error (so that finished work is never silently destroyed).
    progress:
        Show a progress bar on stderr.

    Returns a :class:`SweepResult`; raises :class:`SweepError` after all other cases finished if
    some cases raised (their rows are not written; resume retries them).
    """
    t0 = time.perf_counter()
    cases = [dict(c) for c in cases]
    ids = [case_id(c) for c in cases]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise ValueError(f"cases must have unique ids; duplicated: {dup[:5]}")
    if workers is not None and (not isinstance(workers, (int, np.integer)) or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if resume and overwrite:
        raise ValueError("resume and overwrite are mutually exclusive")
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)

    header: list[str] | None = None
    done_rows: dict[str, dict] = {}
    done_recs: dict[str, list[str]] = {}  # the CSV text of each finished row, as on disk
    exists = os.path.exists(path) and os.path.getsize(path) > 0
    if exists and not (resume or overwrite):
        raise ValueError(f"{path} exists; pass resume=True (--resume) to continue it or "
                         "overwrite=True (--overwrite) to start again")
    if exists and overwrite:
        os.remove(path)
    elif exists and resume:
        header, recs = _read_records(path, repair=True)
        header = header or None
        idset = set(ids)
        unknown = [r[0] for r in recs if r[0] not in idset]
        if unknown:
            raise ValueError(f"{path} holds case ids {unknown[:5]} that are not cases of this sweep; "
                             "it belongs to a different sweep (use another --out or overwrite=True)")
        for rec in recs:
            row = {h: _parse(x) for h, x in zip(header, rec)}
            row[_ID] = rec[0]
            done_rows[rec[0]] = row
            done_recs[rec[0]] = rec
    todo = [(cid, c) for cid, c in zip(ids, cases) if cid not in done_rows]

    writer = _Writer(path, header)
    bar = Progress(len(cases), enabled=progress, label=label, done=len(done_rows))
    failures: dict[str, str] = {}
    lost: dict[str, dict] = {}
    computed: list[str] = []

    def finish(cid: str, params: dict, out: dict) -> None:
        row = _make_row(cid, params, out)
        done_recs[cid] = writer.write(row)
        done_rows[cid] = row
        computed.append(cid)
        bar.update()

    try:
        if dask is not None:
            client, own = _get_client(dask)
            try:
                from dask.distributed import as_completed

                futs = {client.submit(_call, func, c, pure=False, key=f"{label}-{cid}"): (cid, c)
                        for cid, c in todo}
                try:
                    for fut in as_completed(list(futs)):
                        cid, c = futs[fut]
                        try:
                            out = fut.result()
                        except Exception as exc:  # noqa: BLE001 - reported in SweepError
                            failures[cid] = f"{type(exc).__name__}: {exc}"
                            if type(exc).__name__ == "KilledWorker":  # dask gave up on the case
                                lost[cid] = {"params": dict(c), "reason": f"worker died ({exc})"}
                            bar.update()
                            continue
                        finish(cid, c, out)
                except BaseException:
                    client.cancel(list(futs))
                    raise
            finally:
                if own:
                    client.close()
        elif (workers or os.cpu_count() or 1) == 1 or not todo:
            for cid, c in todo:
                try:
                    out = _call(func, c)
                except Exception as exc:  # noqa: BLE001
                    failures[cid] = f"{type(exc).__name__}: {exc}"
                    bar.update()
                    continue
                finish(cid, c, out)
        else:
            pool = _Pool(func, min(workers or os.cpu_count() or 1, len(todo)))

            def on_error(task, msg: str) -> None:
                failures[task[1]] = msg
                bar.update()

            def on_lost(task, reason: str) -> None:
                failures[task[1]] = reason
                lost[task[1]] = {"params": dict(task[2]), "reason": reason}
                if progress:  # say so now, not only at the end of a long sweep
                    bar.stream.write(f"\n{label}: case {task[1]} lost ({reason}); the other cases go on, "
                                     "--resume recomputes it\n")
                bar.update()

            try:
                pool.run([(i, cid, c) for i, (cid, c) in enumerate(todo)],
                         lambda task, out: finish(task[1], task[2], out), on_error, on_lost)
            except BaseException:
                # Ctrl-C or an error while writing: stop the workers now; unfinished cases have
                # no row and are recomputed on resume.
                pool.close(kill=True)
                raise
            else:
                pool.close(kill=False)
    finally:
        writer.close()
        bar.close()

    if failures:
        raise SweepError(failures, path, lost)
    rows = [done_rows[cid] for cid in ids]
    header = list(writer.header or [_ID])
    if list(done_recs) != ids:
        # complete: rewrite the file atomically in case order, so that its bytes do not depend on
        # the order in which the cases finished (pool vs Dask, worker count, resumes)
        _write_ordered(path, header, [done_recs[cid] for cid in ids])
    done = set(computed)
    return SweepResult(path=path, header=header, rows=rows, computed=[cid for cid in ids if cid in done],
                       reused=[cid for cid in ids if cid not in done],
                       wall_s=time.perf_counter() - t0)


def _write_ordered(path: str, header: list[str], recs: list[list[str]]) -> None:
    """Rewrite the sweep CSV atomically with the records ``recs`` (the text already on disk,
    unchanged) in case order."""
    from ._io import atomic_write

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(recs)
    with atomic_write(path, "w", newline="") as fh:
        fh.write(buf.getvalue())


@dataclass
class Sweep:
    """A named sweep: a function and its cases; ``run(path, ...)`` is :func:`run_sweep`."""

    func: Callable[[dict], Mapping[str, Any]]
    cases: list[dict]
    label: str = "sweep"

    def run(self, path: str, **kw) -> SweepResult:
        kw.setdefault("label", self.label)
        return run_sweep(self.func, self.cases, path, **kw)
