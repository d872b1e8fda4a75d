"""Atomic file output: a file the toolkit writes is either the old one, or the complete new one.

Every output (result ``.npz``, study CSV / JSON, figures, the final case-ordered sweep CSV) is
written to a temporary file in the *same directory* (same file system, so the rename is atomic),
flushed and ``fsync``-ed, and then ``os.replace``-d onto the target; the directory is fsynced
after the rename so that the new name is durable too.  A process killed at any moment (SIGKILL,
OOM, power loss after the fsync) therefore leaves the previous file or no file -- never a
truncated one.  An exception inside the ``with`` block removes the temporary file and leaves the
target untouched; on success no temporary file remains.

* :func:`atomic_write` -- ``with atomic_write(path, "w") as fh: fh.write(...)`` (text or binary
  modes, like :func:`open`);
* :func:`atomic_path` -- ``with atomic_path(path) as tmp: lib.save(tmp)`` for libraries that
  want a file *name*; the temporary name keeps the suffix of ``path`` so that format detection
  from the extension still works;
* :func:`save_figure` -- ``fig.savefig`` through :func:`atomic_write`;
* :func:`write_csv` -- rows of mappings as CSV through :func:`atomic_write`;
* :func:`output_set` -- a run's whole output set (``drill simulate``: result.npz, summary.json,
  ...) written into a hidden staging directory and moved into place only when every file of
  the set is complete, with ``manifest.json`` last (:func:`check_output_set` verifies a set);
* :func:`output_lock` -- an advisory lock (``fcntl.flock``) on ``DIR/.drill.lock`` holding the
  owner's pid: a second process writing into the same output directory is refused
  (:class:`OutputBusyError`) with the directory and the other process named;
* :func:`os_error_message` -- one line naming the path and the errno of a failed write (disk
  full, read-only file system), for the CLI;
* :func:`progress_bar` -- the progress bar of every long command (``tqdm``);
  :func:`single_threaded` -- BLAS/OpenMP limited to one thread at run time (``threadpoolctl``).

Temporary files are named ``.<name>.<random>.tmp<suffix>`` (hidden, recognisable).  The sweep's
per-case CSV rows are not written through here: they are appended and fsynced one row at a
time (a cut last row is detected and dropped on resume, see :mod:`drill.studies.sweep`).
"""
from __future__ import annotations

import contextlib
import errno as _errno
import json
import os
import shutil
import sys
import tempfile
from typing import IO, Iterator

__all__ = ["atomic_write", "atomic_path", "save_figure", "figure_options", "FIGURE_FORMATS", "json_ready", "strict_json", "dumps_json", "dump_json", "NULL_WHY", "provenance", "set_command_line", "write_csv", "TMP_MARK", "output_set",
           "check_output_set", "MANIFEST", "output_lock", "OutputBusyError", "LOCK_NAME",
           "os_error_message", "show_path", "show_text", "raise_with_path", "progress_bar", "progress_message", "single_threaded", "held_lock_fds"]

TMP_MARK = ".tmp"
"""Part of every temporary name (``.<name>.<random>.tmp<suffix>``)."""


_MODES = {"w", "wt", "wb", "x", "xt", "xb"}


def _umask() -> int:
    old = os.umask(0)
    os.umask(old)
    return old


_FILE_MODE = 0o666 & ~_umask()  # what open() would give a new file (mkstemp gives 0o600)


def _fsync_dir(d: str) -> None:
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _tmp_for(path: str) -> tuple[str, str, int]:
    path = os.fspath(path)
    d = os.path.dirname(os.path.abspath(path))
    base = os.path.basename(path)
    if not base:
        raise ValueError(f"path must name a file, got {path!r}")
    suffix = os.path.splitext(base)[1]
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=f"{TMP_MARK}{suffix}", dir=d)
    try:
        os.fchmod(fd, _FILE_MODE)
    except (AttributeError, OSError):  # pragma: no cover - platforms without fchmod
        pass
    return d, tmp, fd


@contextlib.contextmanager
def atomic_path(path) -> Iterator[str]:
    """Yield a temporary file name next to ``path``; on normal exit fsync it and ``os.replace``
    it onto ``path`` (atomic); on an exception delete it and leave ``path`` as it was."""
    d, tmp, fd = _tmp_for(path)
    os.close(fd)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:  # whatever wrote tmp, make its bytes durable before the rename
            os.fsync(fh.fileno())
        os.replace(tmp, os.fspath(path))
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise_with_path(exc, path)
        raise
    _fsync_dir(d)


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", **open_kw) -> Iterator[IO]:
    """``open(path, mode)`` that is atomic: the data go to a temporary file in the same
    directory, which is flushed, fsynced and ``os.replace``-d onto ``path`` when the block ends
    without an exception (then the directory is fsynced); on an exception the temporary file is
    removed and ``path`` is untouched.  ``mode`` must be a write mode ("w", "wb", "x", "xb")."""
    if mode not in _MODES:
        raise ValueError(f"mode must be one of {sorted(_MODES)} (a write mode), got {mode!r}")
    if mode[0] == "x" and os.path.exists(path):
        raise FileExistsError(path)
    d, tmp, fd = _tmp_for(path)
    try:
        with os.fdopen(fd, mode.replace("x", "w"), **open_kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, os.fspath(path))
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise_with_path(exc, path)
        raise
    _fsync_dir(d)


def raise_with_path(exc: BaseException, path) -> None:
    """An ``OSError`` without a file name (a failed ``write``/``fsync``: disk full, I/O error) is
    raised again naming ``path``, so that the user learns which file could not be written."""
    if isinstance(exc, OSError) and exc.filename is None and exc.errno is not None:
        raise OSError(exc.errno, exc.strerror or os.strerror(exc.errno), os.fspath(path)) from exc


#: the figure formats the commands write (``--format``)
FIGURE_FORMATS = ("png", "pdf", "svg")
_FIGURES: dict = {"format": None, "dpi": None}


@contextlib.contextmanager
def figure_options(format: str | None = None, dpi: float | None = None) -> Iterator[None]:
    """Within the block every figure written by :func:`save_figure` is in ``format`` (one of
    :data:`FIGURE_FORMATS`: the file's extension is changed to it) and at ``dpi`` (raster
    resolution; for pdf and svg the resolution of embedded images); None keeps what the plotting
    function asks for (PNG, 110-120 dpi).  ``drill ... --format svg --dpi 200``."""
    if format is not None and format not in FIGURE_FORMATS:
        raise ValueError(f"--format must be one of {', '.join(FIGURE_FORMATS)}, got {show_text(format)!r}")
    if dpi is not None:
        if isinstance(dpi, bool) or not isinstance(dpi, (int, float)) or not 10 <= dpi <= 2400:
            raise ValueError(f"--dpi must be a number in [10, 2400], got {dpi!r}")
    old = dict(_FIGURES)
    _FIGURES.update(format=format, dpi=dpi)
    try:
        yield
    finally:
        _FIGURES.update(old)


def save_figure(fig, path, **savefig_kw) -> str:
    """``fig.savefig(path, **savefig_kw)`` through :func:`atomic_write` (the format is taken
    from the extension of ``path``, as savefig does; without one, matplotlib's default).  Inside
    :func:`figure_options` its format (the extension of ``path`` replaced) and dpi apply.
    Returns the path written."""
    path = os.fspath(path)
    if _FIGURES["format"] is not None:
        path = os.path.splitext(path)[0] + "." + _FIGURES["format"]
        savefig_kw["format"] = _FIGURES["format"]
    if _FIGURES["dpi"] is not None:
        savefig_kw["dpi"] = _FIGURES["dpi"]
    ext = os.path.splitext(path)[1].lstrip(".").lower()
    if ext and "format" not in savefig_kw:
        savefig_kw["format"] = ext
    if savefig_kw.get("format", "png") != "png":
        savefig_kw.pop("pil_kwargs", None)      # PNG's compression options
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, **savefig_kw)
    return path


def write_csv(path, rows, cols) -> None:
    """Write ``rows`` (mappings) as CSV with the columns ``cols`` through :func:`atomic_write`;
    floats are written with ``repr`` (exact round trip), missing values as empty cells."""
    import csv

    with atomic_write(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([repr(r[c]) if isinstance(r.get(c), float) else r.get(c, "") for c in cols])


# ----------------------------------------------------------------------------------------------
# JSON that is JSON, and where it came from
# ----------------------------------------------------------------------------------------------
#: what a null in a written JSON file means where the value was a number (``null_values``)
NULL_WHY = ("JSON has no Infinity or NaN: a non-finite number is written as null, and the entry "
            "'null_values' lists each one's path and value (inf, -inf or nan)")


def json_ready(obj, where: str = "", nulls: dict | None = None):
    """``obj`` as plain JSON values: mappings with string keys, lists, str, bool, int, finite
    floats and None; numpy scalars and arrays as numbers and lists; a non-finite float becomes
    None and its path (``a.b[2]``) goes into ``nulls`` with its value ("inf", "-inf", "nan");
    anything else as ``str``."""
    import math

    if nulls is None:
        nulls = {}
    if isinstance(obj, dict) or (hasattr(obj, "items") and hasattr(obj, "keys")):
        return {str(k): json_ready(v, f"{where}.{k}" if where else str(k), nulls) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v, f"{where}[{i}]", nulls) for i, v in enumerate(obj)]
    if isinstance(obj, (str, bool)) or obj is None:
        return obj
    if isinstance(obj, int):
        return obj
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        np = None
    if np is not None:
        if isinstance(obj, np.ndarray):
            return json_ready(obj.tolist(), where, nulls)
        if isinstance(obj, np.bool_):
            return bool(obj)
        if isinstance(obj, np.integer):
            return int(obj)
    if isinstance(obj, float) or (np is not None and isinstance(obj, np.floating)):
        f = float(obj)
        if math.isfinite(f):
            return f
        nulls[where or "(value)"] = "nan" if f != f else ("inf" if f > 0 else "-inf")
        return None
    return str(obj)


def strict_json(obj):
    """What :func:`dump_json` writes, as plain data: :func:`json_ready` ``(obj)`` and, for a
    mapping whose numbers were non-finite, ``null_values`` = ``{"why": NULL_WHY, "entries":
    {path: value}}`` (every written JSON file of the toolkit: summary.json, bench.json)."""
    nulls: dict = {}
    data = json_ready(obj, "", nulls)
    if nulls and isinstance(data, dict):
        data["null_values"] = {"why": NULL_WHY, "entries": nulls}
    return data


def dumps_json(obj, *, indent: int | None = 2) -> str:
    """The text of :func:`dump_json`."""
    return json.dumps(strict_json(obj), indent=indent, allow_nan=False)


def dump_json(obj, fh, *, indent: int | None = 2) -> None:
    """``json.dump`` of :func:`strict_json` ``(obj)``: strict JSON (``allow_nan=False``: never
    ``Infinity`` or ``NaN``); a non-finite number is null and listed in ``null_values``."""
    json.dump(strict_json(obj), fh, indent=indent, allow_nan=False)


_COMMAND: list[str] | None = None


def set_command_line(argv) -> None:
    """The command line that :func:`provenance` records (``drill.cli.main`` sets it)."""
    global _COMMAND
    _COMMAND = [str(a) for a in argv]


def provenance(config=None, **inputs) -> dict:
    """Where a result came from, for every ``summary.json``: the toolkit version
    (``drill.__version__``), Python and numpy versions, the command line (``drill ...`` when run
    by the command, else ``sys.argv``), the UTC time, the config as run (``config``: the TOML
    table as read, or the inputs of a function) and the other ``inputs``."""
    import platform
    import time as _time

    import numpy as np

    from monotone import __version__ as version   # the distribution's version, its one home
    out = {"drill_version": version, "python": platform.python_version(), "numpy": np.__version__,
           "command": list(_COMMAND) if _COMMAND is not None else list(sys.argv),
           "cwd": os.getcwd(), "time_utc": _time.strftime("%Y-%m-%dT%H:%M:%SZ", _time.gmtime())}
    if config is not None:
        out["config"] = config
    out.update(inputs)
    return out


# ----------------------------------------------------------------------------------------------
# a run's output set: all files or none
# ----------------------------------------------------------------------------------------------
MANIFEST = "manifest.json"
"""Written last into a run's output directory by :func:`output_set`: the names and sizes of the
files of the set.  Its absence, or a file that disagrees with it, marks an incomplete set."""


_STAGE_PREFIX = ".drill-set."
_BACKUP_PREFIX = ".drill-old."


@contextlib.contextmanager
def output_set(directory) -> Iterator[str]:
    """``with output_set(DIR) as stage: write every file of the set into stage``.

    The files are written into a hidden staging directory inside ``DIR`` (same file system).
    Only when the block ends without an exception is the set installed, as a whole
    (:func:`_install`): the earlier set -- the files its ``manifest.json`` lists, and any file the
    new set replaces -- is moved aside into a hidden backup directory, the new files are moved in,
    the new ``manifest.json`` (names and sizes) is written last, and the backup is removed.  So
    a member of the earlier set that the new one lacks (``simulation.png`` of a run with plots,
    rerun with ``--no-plots``) does not stay beside the new set.  A failure while writing (disk
    full, read-only file system, a bug) leaves the earlier set in ``DIR`` as it was and removes
    the staging directory; a failure while installing (a directory where a file of the set goes,
    an immutable old file) is refused before anything moves or rolled back, the earlier set
    restored; a kill during the moves leaves a set without manifest, which
    :func:`check_output_set` reports.  Files in ``DIR`` that no manifest lists (the user's) are
    never touched.  The staging and backup directories of a killed run are removed by the next
    ``output_set`` into ``DIR``: hold :func:`output_lock` on ``DIR`` around it (as ``drill
    simulate`` does)."""
    directory = os.fspath(directory)
    os.makedirs(directory, exist_ok=True)
    for old in os.listdir(directory):  # left by a killed run (the caller holds the directory's lock)
        if old.startswith((_STAGE_PREFIX, _BACKUP_PREFIX)) and old.endswith(TMP_MARK):
            shutil.rmtree(os.path.join(directory, old), ignore_errors=True)
    stage = tempfile.mkdtemp(prefix=_STAGE_PREFIX, suffix=TMP_MARK, dir=directory)
    try:
        yield stage
        _install(directory, stage)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _listed(directory: str) -> list[str]:
    """The member names of the set now in ``directory`` (its manifest's; none without one)."""
    try:
        with open(os.path.join(directory, MANIFEST)) as fh:
            files = json.load(fh).get("files", {})
    except (OSError, ValueError, AttributeError):
        return []
    if not isinstance(files, dict):
        return []
    return [n for n in files if isinstance(n, str) and n and os.path.basename(n) == n and n not in (".", "..")]


def _install(directory: str, stage: str) -> None:
    """Replace the output set in ``directory`` by the files of ``stage`` as a whole (see
    :func:`output_set`)."""
    names = sorted(os.listdir(stage))
    files = {n: os.path.getsize(os.path.join(stage, n)) for n in names}
    for n in names + [MANIFEST]:   # refused before anything moves
        p = os.path.join(directory, n)
        if os.path.isdir(p) and not os.path.islink(p):
            raise ValueError(f"{show_path(p)} is a directory where the output set writes a file; remove it "
                             "or choose another --out (the earlier set is unchanged)")
    aside = [n for n in dict.fromkeys(_listed(directory) + names + [MANIFEST])
             if os.path.lexists(os.path.join(directory, n)) and not os.path.isdir(os.path.join(directory, n))]
    backup = tempfile.mkdtemp(prefix=_BACKUP_PREFIX, suffix=TMP_MARK, dir=directory)
    moved_out: list[str] = []
    moved_in: list[str] = []
    try:
        for n in aside:
            os.rename(os.path.join(directory, n), os.path.join(backup, n))
            moved_out.append(n)
        for n in names:
            os.rename(os.path.join(stage, n), os.path.join(directory, n))
            moved_in.append(n)
        with atomic_write(os.path.join(directory, MANIFEST), "w") as fh:
            json.dump({"files": files}, fh, indent=1, sort_keys=True)
    except BaseException as exc:
        restored = True
        for n in moved_in:
            with contextlib.suppress(OSError):
                os.remove(os.path.join(directory, n))
        for n in moved_out:
            try:
                os.rename(os.path.join(backup, n), os.path.join(directory, n))
            except OSError:
                restored = False
        if restored:
            shutil.rmtree(backup, ignore_errors=True)
        raise_with_path(exc, directory)
        raise
    shutil.rmtree(backup, ignore_errors=True)
    _fsync_dir(directory)


def check_output_set(directory) -> dict[str, int]:
    """The files of the output set in ``directory`` (name -> size) after checking them against
    its ``manifest.json``; ``ValueError`` naming the directory when the manifest is missing or a
    file is missing or has another size (an incomplete set)."""
    directory = os.fspath(directory)
    try:
        with open(os.path.join(directory, MANIFEST)) as fh:
            files = json.load(fh)["files"]
    except FileNotFoundError:
        raise ValueError(f"{directory} has no {MANIFEST}: its output set is incomplete") from None
    for n, size in files.items():
        p = os.path.join(directory, n)
        if not os.path.isfile(p) or os.path.getsize(p) != size:
            raise ValueError(f"{directory}: {n} is missing or differs from {MANIFEST} (incomplete output set)")
    return dict(files)


#: the longest path a message shows whole (a longer one is shortened in the middle, :func:`show_path`)
PATH_SHOWN_MAX = 200


def show_text(text) -> str:
    """``text`` safe for a terminal: every control character (C0, DEL, C1: a terminal escape
    sequence starts with one) written as ``\\xNN``, so that a message never carries raw escapes."""
    text = str(text)
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() or c == " " else
                   (f"\\x{ord(c):02x}" if ord(c) < 0x100 else f"\\u{ord(c):04x}") for c in text)


def show_path(path) -> str:
    """``path`` as a message shows it: control characters escaped (:func:`show_text`) and, beyond
    :data:`PATH_SHOWN_MAX` characters, shortened in the middle (``head…[N characters]…tail``)."""
    try:
        p = os.fsdecode(path)
    except TypeError:
        p = str(path)
    p = show_text(p)
    if len(p) <= PATH_SHOWN_MAX:
        return p
    return f"{p[:60]}…[{len(p)} characters]…{p[-100:]}"


def os_error_message(exc: OSError) -> str:
    """One line for a failed file operation: the path(s), the errno name and number, the reason,
    e.g. ``cannot write /mnt/x/result.npz: [ENOSPC, errno 28] No space left on device``."""
    where = " ".join(show_path(f) for f in (exc.filename, exc.filename2) if f is not None)
    code = exc.errno
    name = _errno.errorcode.get(code, "?") if code is not None else None
    tag = f"[{name}, errno {code}] " if code is not None else ""
    reason = exc.strerror or str(exc) or type(exc).__name__
    return f"cannot write {where or '(path unknown)'}: {tag}{reason}"


# ----------------------------------------------------------------------------------------------
# one writer per output directory
# ----------------------------------------------------------------------------------------------
LOCK_NAME = ".drill.lock"
"""The lock file of an output directory (see :func:`output_lock`)."""


class OutputBusyError(ValueError):
    """Another live process holds the lock of the output directory."""


_HELD: dict[str, list] = {}  # real path of a locked directory -> [fd, depth, pid of the holder]


def held_lock_fds() -> list[int]:
    """The descriptors of the output locks this process holds (a forked child closes its copies,
    so that the lock lives exactly as long as its owner)."""
    return [v[0] for v in _HELD.values()]


@contextlib.contextmanager
def output_lock(directory, what: str = "drill") -> Iterator[None]:
    """Hold the advisory lock of ``directory`` (``fcntl.flock`` on ``directory/.drill.lock``,
    which holds the owner's pid and ``what``) for the block.  Re-entrant within a process.  A
    second process is refused at once with :class:`OutputBusyError` naming the directory and the
    owner's pid.  The kernel releases a flock when its owner dies, so the lock of a killed process
    (a stale lock file with a dead pid) is simply taken over.  The file is removed when the block
    ends (no ``.drill.lock`` stays in an output directory after a run; only a killed process leaves
    one, which the next run takes over and removes).  Where ``fcntl`` is missing (Windows) the
    block runs unlocked."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    directory = os.fspath(directory)
    os.makedirs(directory, exist_ok=True)
    key = os.path.realpath(directory)
    held = _HELD.get(key)
    if held is not None and held[2] == os.getpid():
        held[1] += 1
        try:
            yield
        finally:
            held[1] -= 1
        return
    path = os.path.join(directory, LOCK_NAME)
    fd = _take_lock(fcntl, path, directory)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()}: {what}\n".encode(), 0)
    except OSError as exc:   # a full disk or a read-only file system: name the lock file
        _drop_lock(path, fd)
        raise_with_path(exc, path)
        raise
    _HELD[key] = [fd, 1, os.getpid()]
    try:
        yield
    finally:
        del _HELD[key]
        _drop_lock(path, fd)


def _take_lock(fcntl, path: str, directory: str) -> int:
    """The descriptor of ``path`` opened and flocked by this process.  The owner removes the file
    when it lets go (:func:`_drop_lock`), so a file that was opened and then removed (or replaced)
    before the flock was granted is not the lock any more: the flock is taken again on the file
    now at ``path`` (compared by device and inode), until both agree."""
    for _ in range(100):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
        except OSError as exc:
            if exc.errno == _errno.ELOOP:
                raise ValueError(f"{show_path(path)} is a symbolic link; the lock file of an output directory must "
                                 "be a plain file (remove the link)") from None
            raise
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                owner = os.pread(fd, 4096, 0).decode(errors="replace").strip() or "unknown"
            finally:
                os.close(fd)
            raise OutputBusyError(f"output directory {show_path(directory)} is in use by another process "
                                  f"({show_text(owner)}); wait for it to finish or choose another --out") from None
        try:
            now = os.stat(path, follow_symlinks=False)
        except FileNotFoundError:
            now = None
        mine = os.fstat(fd)
        if now is not None and (now.st_dev, now.st_ino) == (mine.st_dev, mine.st_ino):
            return fd
        os.close(fd)          # the previous owner removed it meanwhile: lock the new file
    raise OutputBusyError(f"output directory {show_path(directory)}: its lock file keeps changing; "
                          "another process is starting and stopping in it")  # pragma: no cover


def _drop_lock(path: str, fd: int) -> None:
    """Let go of the lock: remove ``path`` while the flock is still held (so that no other process
    holds a lock on it; one waiting on the old file retries, :func:`_take_lock`), then close."""
    try:
        now = os.stat(path, follow_symlinks=False)
        mine = os.fstat(fd)
        if (now.st_dev, now.st_ino) == (mine.st_dev, mine.st_ino):
            os.remove(path)
    except OSError:   # gone already, or a read-only directory: the lock is released all the same
        pass
    finally:
        os.close(fd)


# ----------------------------------------------------------------------------------------------
# progress and threads
# ----------------------------------------------------------------------------------------------
class _LineStream:
    """A non-terminal stream for ``tqdm``: each redraw (``"\\r" + state``) becomes a line of its
    own, so that a log file or CI output gets readable lines instead of carriage returns."""

    def __init__(self, stream):
        self.stream = stream
        self.open = False  # a line has been started and not ended

    def write(self, s: str) -> None:
        for piece in s.split("\r"):
            if not piece:
                continue
            if self.open and not piece.startswith("\n"):
                self.stream.write("\n")
            body = piece.rstrip(" ")
            self.stream.write(body)
            self.open = bool(body) and not body.endswith("\n")

    def message(self, msg: str) -> None:
        if self.open:
            self.stream.write("\n")
        self.stream.write(msg.rstrip("\n") + "\n")
        self.open = False
        self.stream.flush()

    def flush(self) -> None:
        self.stream.flush()


_LINE_STREAMS: dict[int, _LineStream] = {}


def _lines(stream) -> _LineStream:
    ls = _LINE_STREAMS.get(id(stream))
    if ls is None or ls.stream is not stream:
        ls = _LINE_STREAMS[id(stream)] = _LineStream(stream)
    return ls


def _is_tty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def progress_bar(total: int, *, label: str, unit: str = "case", enabled: bool = True,
                 initial: int = 0, stream=None, delay: float = 0.0, leave: bool = True):
    """The progress bar of a long command: a ``tqdm`` bar on ``stream`` (default stderr) with
    ``label``, ``n/total <unit>s``, elapsed time, time left and rate; ``tqdm.auto`` picks the
    notebook widget inside Jupyter.  On a terminal it redraws in place (at most 10 times a
    second); when the stream is not a terminal (a log file, CI) it writes plain ASCII lines, one
    per redraw (at most every 5 s) and one for the final state, instead of carriage returns.  ``enabled=False`` (``--no-progress``), ``total == 0``
    or the environment variable ``TQDM_DISABLE=1`` draws nothing; ``delay``: nothing is drawn before
    that many seconds (a short run stays quiet); ``leave=False``: the bar is removed when closed."""
    from tqdm.auto import tqdm

    stream = sys.stderr if stream is None else stream
    tty = _is_tty(stream)
    return tqdm(total=total, initial=initial, desc=label, unit=unit, file=stream if tty else _lines(stream),
                disable=not enabled or total <= 0, mininterval=0.1 if tty else 5.0,
                ascii=not tty, ncols=None if tty else 100, dynamic_ncols=tty, leave=leave, delay=delay,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} " + unit
                           + "s, {elapsed} elapsed, ~{remaining} left, {rate_fmt}{postfix}")


def progress_message(msg: str, stream=None) -> None:
    """Print ``msg`` on ``stream`` (default stderr) without breaking a progress bar."""
    from tqdm.auto import tqdm

    stream = sys.stderr if stream is None else stream
    if _is_tty(stream):
        tqdm.write(msg, file=stream)
    else:
        _lines(stream).message(msg)


def single_threaded():
    """A context (and, called without ``with``, a setting that stays) limiting BLAS and OpenMP to
    one thread at run time, whatever was imported before (``threadpoolctl``): a reduction split
    over threads depends on the thread count, which differs between a pool worker, a Dask worker
    and the caller, so that a sweep case computes the same bits everywhere."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1)
