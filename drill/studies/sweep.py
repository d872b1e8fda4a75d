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
  Workers exit by themselves within seconds when the parent dies (``PR_SET_PDEATHSIG`` on
  Linux, a watchdog thread polling ``os.getppid()`` everywhere); SIGTERM to the parent is
  handled like Ctrl-C (workers stopped, finished rows on disk, resumable).
* ``dask=ADDRESS`` or ``dask=client``: a :mod:`dask.distributed` cluster (optional extra,
  imported only then: ``pip install "dask[distributed]"``).

Files
-----
One sweep at a time per output directory: the directory's advisory lock
(:func:`drill._io.output_lock`, ``DIR/.drill.lock`` holding the owner's pid) is held for the
whole run, and a second sweep into the same directory is refused with the directory and the
other process named (a lock left by a killed process is released by the kernel and taken over).
The CSV is never written through a symbolic link (refused).  With ``resume=True`` the file is
validated as a whole (header, field counts, unique ids, ids of this sweep) before anything is
modified; only then is a row cut by a kill truncated.  A study that declares its output columns
(``columns=``, its result schema) has its whole header checked too, before any case runs.  Fields of any size are read back (a config
of megabytes in a column).

Determinism
-----------
The rows are appended in completion order while the sweep runs (crash safety); when a run
completes (no failure), the file is rewritten atomically in the order of the case list.  Floats
are written with ``repr`` (shortest round-trip form: read back bit for bit).  Every case runs with
single-threaded BLAS and OpenMP (``threadpoolctl``, at run time), so thread-count-dependent
reductions cannot differ.  Hence the same cases give the same text in every column on every
backend, worker count and resume history -- except the measured times,
:data:`TIMING_COLUMNS` (``wall_s``, ``wall_s_total``, ``cpu_s``, ``cost_per_sim_s``):
:func:`deterministic_columns` names the others.  A sweep whose outputs contain no timing column
(e.g. :mod:`tests.test_determinism`'s) gives byte-identical files.

Case ids
--------
A case is a dict of scalar parameters.  Its id is ``params["case_id"]`` if given, otherwise a
stable hash of the parameters (so the id of a case does not depend on its position in the list
and survives re-ordering or extending a sweep).

Progress
--------
A ``tqdm`` progress bar (cases done, elapsed, time left, rate) on stderr
(:func:`drill._io.progress_bar`); ``progress=False`` (``--no-progress``) silences it.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from drill._io import held_lock_fds, output_lock, progress_bar, progress_message, single_threaded
from drill.studies.sweep_csv import (_ID, TIMING_COLUMNS, _hardlink_message, _link_message, _parse, _read_records,
                                     _truncate, _write_ordered, _Writer, deterministic_columns, read_rows)

__all__ = ["Sweep", "SweepResult", "SweepError", "Terminated", "run_sweep", "case_id", "read_rows",
           "TIMING_COLUMNS", "deterministic_columns", "PARENT_POLL_S"]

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
            f"{len(failures)} sweep case(s) failed{lost_txt} and were not written to the sweep in "
            f"{os.path.dirname(os.path.abspath(path))}: {lines}{more}. The finished cases are saved; fix the cause "
            "and rerun with --resume (in Python: resume=True) to compute only the missing cases."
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
        """The values of column ``name`` over the rows (ValueError naming the columns for an unknown one)."""
        if name not in self.header:
            raise ValueError(f"unknown column {name!r}; columns are {self.header}")
        return np.array([r[name] for r in self.rows])

    def to_pandas(self):
        """The rows as a pandas DataFrame with the sweep's columns."""
        import pandas as pd

        return pd.DataFrame(self.rows, columns=self.header)


def _call(func: Callable[[dict], Mapping[str, Any]], params: dict, *, limit: bool = True) -> dict:
    """``func(params)`` checked to be a mapping; with ``limit`` under single-threaded BLAS and
    OpenMP (:func:`drill._io.single_threaded`): a multi-threaded BLAS reduction (a long dot product
    split over threads) depends on the thread count, which differs between a pool worker, a Dask
    worker (whose nanny sets OMP_NUM_THREADS=1) and the caller, so a case computes the same bits on
    every backend.  (Pool workers and the in-process loop set the limit once for all their cases
    and pass ``limit=False``.)"""
    with single_threaded() if limit else contextlib.nullcontext():
        out = func(dict(params))
    if not isinstance(out, Mapping):
        raise ValueError(f"sweep function must return a dict of scalars, got {type(out).__name__}")
    return dict(out)


_BLAS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_PR_SET_PDEATHSIG = 1
PARENT_POLL_S = 1.0
"""How often a pool worker's watchdog checks that its parent is alive (seconds)."""


def _die_with_parent(parent: int) -> None:
    """Make this worker exit when the sweep's parent process dies (SIGKILL, OOM killer): on Linux
    the kernel sends SIGTERM at the parent's death (``prctl(PR_SET_PDEATHSIG)``); everywhere, a
    daemon thread polls ``os.getppid()`` every :data:`PARENT_POLL_S` s and ends the process when
    the parent is gone (re-parented: another ppid)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            pass
    if os.getppid() != parent:  # the parent died before the prctl
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent:
                os._exit(1)

    import threading

    threading.Thread(target=watch, name="sweep-parent-watchdog", daemon=True).start()


def _worker_main(conn, func, parent: int) -> None:
    """A pool worker: receive (index, params), answer ("ok", index, out) or ("err", index, msg);
    ``None`` ends it.  Ctrl-C and SIGTERM are the parent's business (it saves, then terminates
    the workers); the worker exits by itself when the parent dies.  BLAS and OpenMP are limited to
    one thread at run time (``threadpoolctl``: the libraries are already loaded in a forked
    worker, so environment variables would come too late); the variables are exported as well for
    any process a case starts."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler, inherited by fork
    for fd in held_lock_fds():  # the output lock lives as long as the parent, not its workers
        with contextlib.suppress(OSError):
            os.close(fd)
    _die_with_parent(parent)
    single_threaded()  # for the worker's lifetime
    for k in _BLAS_ENV:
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
            ans = ("ok", idx, _call(func, params, limit=False))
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
        proc = self.ctx.Process(target=_worker_main, args=(child, self.func, os.getpid()), daemon=True,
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


#: how long a sweep waits for a dask scheduler before it reports the address as unreachable
DASK_CONNECT_S = 10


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
        try:
            return Client(dask, timeout=DASK_CONNECT_S), True
        except (OSError, TimeoutError) as exc:  # unreachable, refused, bad address: bad input
            raise ValueError(f"dask: cannot connect to the scheduler at {dask!r} within {DASK_CONNECT_S} s "
                             f"({type(exc).__name__}: {' '.join(str(exc).split())})") from None
        except Exception as exc:  # noqa: BLE001 - something answered that does not speak the Dask protocol
            raise ValueError(f"dask: {dask!r} is not a Dask scheduler (its answer could not be read: "
                             f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]})") from None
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
    columns: Sequence[str] | None = None,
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
        The CSV file.  Columns: ``case_id``, the parameters, the outputs.  Never a symbolic link
        (``ValueError``).  Its directory is locked for the run (:func:`drill._io.output_lock`):
        another live process sweeping into it is refused with :class:`drill._io.OutputBusyError`
        (a ``ValueError``) naming the directory and that process's pid.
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
    columns:
        The output keys ``func`` returns, in order (the study's declared result schema, e.g.
        :data:`drill.studies.config_runs.CASE_COLUMNS`); None: taken from the first row computed.
        Declared, the whole header (``case_id``, the parameters, ``columns``) is known before any
        case runs: ``resume=True`` against a file whose header differs (a renamed or foreign
        column) is refused naming the file and the column before anything is computed, and a case
        returning other keys is an error.

    Returns a :class:`SweepResult`; raises :class:`SweepError` after all other cases finished if
    some cases raised (their rows are not written; resume retries them).  SIGTERM (in the main
    thread) raises :class:`Terminated`, a ``KeyboardInterrupt``, after stopping the workers; an
    ``OSError`` while appending a row (disk full) names the CSV; in both cases the rows on disk
    are whole or cut at the end, and ``resume=True`` continues.
    """
    t0 = time.perf_counter()
    cases = [dict(c) for c in cases]
    ids = [case_id(c) for c in cases]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise ValueError(f"cases must have unique ids; duplicated: {dup[:5]}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, (int, np.integer))
                                or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if resume and overwrite:
        raise ValueError("resume and overwrite are mutually exclusive")
    expected = _expected_header(cases, columns)
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    with output_lock(d, f"sweep {os.path.basename(path)} ({label}), started {time.strftime('%Y-%m-%d %H:%M:%S')}"), \
            _terminate_as_interrupt():
        return _run_locked(func, cases, ids, path, workers=workers, dask=dask, resume=resume,
                           overwrite=overwrite, progress=progress, label=label, t0=t0, expected=expected)


class Terminated(KeyboardInterrupt):
    """SIGTERM received while a sweep ran: handled like Ctrl-C (the workers are stopped, the
    finished rows are on disk, ``resume=True`` continues)."""


@contextlib.contextmanager
def _terminate_as_interrupt():
    """Turn SIGTERM (``kill PID``, a batch system's time limit) into :class:`Terminated` for the
    duration of the sweep, so that the pool is stopped cleanly and the CSV stays resumable.
    Only in the main thread (where Python runs signal handlers); elsewhere SIGTERM is untouched."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated(f"signal {signum} (SIGTERM)")

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _expected_header(cases: list[dict], columns: Sequence[str] | None) -> list[str] | None:
    """The CSV header a sweep of ``cases`` writes when its output ``columns`` are declared:
    ``case_id``, the parameters (in the first case's order), the columns; None if not declared."""
    if columns is None:
        return None
    if isinstance(columns, str) or not all(isinstance(c, str) and c for c in columns):
        raise ValueError(f"columns must be a sequence of non-empty strings (the output keys), got {columns!r}")
    cols = list(columns)
    params = [k for k in (cases[0] if cases else {}) if k != _ID]
    clash = sorted((set(cols) & set(params)) | ({_ID} & set(cols)) | {c for c in cols if cols.count(c) > 1})
    if clash:
        raise ValueError(f"columns {clash} are repeated or clash with the parameters / {_ID!r}")
    return [_ID, *params, *cols]


def _check_header(path: str, header: list[str], expected: list[str]) -> None:
    """Refuse a resume whose file's header is not ``expected`` (before any work): one line naming
    the file and the first column that differs."""
    if header == expected:
        return
    for i, (h, e) in enumerate(zip(header, expected)):
        if h != e:
            raise ValueError(f"{path}: column {i + 1} is {h!r} where this sweep writes {e!r} (renamed, or from a "
                             "different sweep or version); use another --out or --overwrite (in Python: overwrite=True)")
    if len(header) < len(expected):
        raise ValueError(f"{path}: its header lacks the column {expected[len(header)]!r} of this sweep (from a "
                         "different sweep or version); use another --out or --overwrite (in Python: overwrite=True)")
    raise ValueError(f"{path}: its column {header[len(expected)]!r} is not one of this sweep's (from a different "
                     "sweep or version); use another --out or --overwrite (in Python: overwrite=True)")


def _run_locked(func, cases, ids, path, *, workers, dask, resume, overwrite, progress, label, t0,
                expected=None) -> SweepResult:
    """:func:`run_sweep` once the output directory's lock is held."""
    if os.path.islink(path):
        raise ValueError(_link_message(path))
    header: list[str] | None = None
    done_rows: dict[str, dict] = {}
    done_recs: dict[str, list[str]] = {}  # the CSV text of each finished row, as on disk
    if os.path.exists(path) and os.path.getsize(path) == 0:
        os.remove(path)     # holds nothing; a fresh file is ours (an empty hard link is not appended to)
    exists = os.path.exists(path)
    if exists and os.stat(path).st_nlink > 1 and not overwrite:
        raise ValueError(_hardlink_message(path))
    if exists and not (resume or overwrite):
        raise ValueError(f"{os.path.dirname(os.path.abspath(path))} already holds a sweep "
                         f"({os.path.basename(path)}): rerun with --resume to continue it or --overwrite to start "
                         "again (in Python: resume=True / overwrite=True)")
    if exists and overwrite:
        os.remove(path)
    elif exists and resume:
        header, recs, cut = _read_records(path)  # validated before anything is modified
        header = header or None
        idset = set(ids)
        unknown = [r[0] for r in recs if r[0] not in idset]
        if unknown:
            raise ValueError(f"{path} holds case ids {unknown[:5]} that are not cases of this sweep; "
                             "it belongs to a different sweep (use another --out or overwrite=True)")
        if header is not None and cases:
            params = [k for k in cases[0] if k != _ID]
            if header[1:1 + len(params)] != params:
                raise ValueError(f"{path}: its parameter columns {header[1:1 + len(params)]} are not this sweep's "
                                 f"{params} (renamed or from a different sweep); use another --out or overwrite=True")
        if header is not None and expected is not None:
            _check_header(path, header, expected)      # the result columns too, before any case runs
        for rec in recs:
            row = {h: _parse(x) for h, x in zip(header, rec)}
            row[_ID] = rec[0]
            done_rows[rec[0]] = row
            done_recs[rec[0]] = rec
        if cut is not None:  # the row cut by a kill: dropped (its case is recomputed)
            _truncate(path, cut)
    todo = [(cid, c) for cid, c in zip(ids, cases) if cid not in done_rows]

    client = own = None
    if dask is not None and todo:   # connected before any file is written: a refused address leaves none
        client, own = _get_client(dask)
    writer = _Writer(path, header, expected=expected)
    bar = progress_bar(len(cases), label=label, unit="case", enabled=progress, initial=len(done_rows))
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
        if client is not None:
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
            with single_threaded():
                for cid, c in todo:
                    try:
                        out = _call(func, c, limit=False)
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
                    progress_message(f"{label}: case {task[1]} lost ({reason}); the other cases go on, "
                                     "--resume recomputes it")
                bar.update()

            try:
                pool.run([(i, cid, c) for i, (cid, c) in enumerate(todo)],
                         lambda task, out: finish(task[1], task[2], out), on_error, on_lost)
            except BaseException:
                # Ctrl-C, SIGTERM or an error while writing: stop the workers now; unfinished
                # cases have no row and are recomputed on resume.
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


@dataclass
class Sweep:
    """A named sweep: a function and its cases; ``run(path, ...)`` is :func:`run_sweep`."""

    func: Callable[[dict], Mapping[str, Any]]
    cases: list[dict]
    label: str = "sweep"
    columns: Sequence[str] | None = None      # the output keys of ``func`` (run_sweep's ``columns``)

    def run(self, path: str, **kw) -> SweepResult:
        """Run the sweep's cases into ``path`` (:func:`run_sweep`, with this sweep's label and columns)."""
        kw.setdefault("label", self.label)
        kw.setdefault("columns", self.columns)
        return run_sweep(self.func, self.cases, path, **kw)
