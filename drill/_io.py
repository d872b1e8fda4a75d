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
* :func:`write_csv` -- rows of mappings as CSV through :func:`atomic_write`.

Temporary files are named ``.<name>.<random>.tmp<suffix>`` (hidden, recognisable).  The sweep's
per-case CSV rows are not written through here: they are appended and fsynced one row at a
time (a cut last row is detected and dropped on resume, see :mod:`drill.sweep`).
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from typing import IO, Iterator

__all__ = ["atomic_write", "atomic_path", "save_figure", "write_csv", "TMP_MARK"]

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
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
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
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise
    _fsync_dir(d)


def save_figure(fig, path, **savefig_kw) -> None:
    """``fig.savefig(path, **savefig_kw)`` through :func:`atomic_write` (the format is taken
    from the extension of ``path``, as savefig does; without one, matplotlib's default)."""
    ext = os.path.splitext(os.fspath(path))[1].lstrip(".").lower()
    if ext and "format" not in savefig_kw:
        savefig_kw["format"] = ext
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, **savefig_kw)


def write_csv(path, rows, cols) -> None:
    """Write ``rows`` (mappings) as CSV with the columns ``cols`` through :func:`atomic_write`;
    floats are written with ``repr`` (exact round trip), missing values as empty cells."""
    import csv

    with atomic_write(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([repr(r[c]) if isinstance(r.get(c), float) else r.get(c, "") for c in cols])
