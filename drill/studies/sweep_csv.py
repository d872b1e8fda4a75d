"""The sweep CSV of :mod:`drill.studies.sweep`: its text format (one row per finished case,
floats as ``repr``), reading and validating it as a whole before anything is changed
(:func:`read_rows`), appending one fsynced row at a time (:class:`_Writer`: never through a
symbolic link or into a file with other hard links, opened at the first row) and the final
atomic rewrite in case order (:func:`_write_ordered`).
"""
from __future__ import annotations

import contextlib
import csv
import errno
import io
import os
import sys
from typing import Any, Iterable

from drill._io import raise_with_path

__all__ = ["read_rows", "TIMING_COLUMNS", "deterministic_columns"]

_ID = "case_id"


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


TIMING_COLUMNS = frozenset({"wall_s", "wall_s_total", "cpu_s", "cost_per_sim_s"})
"""Output columns that are measured times (they differ from run to run).  Every other column of a
sweep CSV -- ``case_id``, the parameters and all other outputs -- is deterministic: the same
cases give the same text in those columns on every backend, worker count and resume history."""


def deterministic_columns(header: Iterable[str]) -> list[str]:
    """The columns of ``header`` that are deterministic (all but :data:`TIMING_COLUMNS`)."""
    return [h for h in header if h not in TIMING_COLUMNS]


def read_rows(path: str, *, repair: bool = False) -> tuple[list[str], list[dict[str, Any]]]:
    """Read a sweep CSV: (header, rows) with values parsed back to int/float/bool/str.

    A trailing partial line (a row cut by a kill: no final newline) is ignored; with
    ``repair=True`` it is also truncated from the file -- only after the whole file has been
    validated (a file that is not a sweep CSV is never modified).  Duplicate case ids raise
    ``ValueError``.  Fields of any size are read (a config of several MB in a column)."""
    header, recs, cut = _read_records(path)
    if repair and cut is not None:
        _truncate(path, cut)
    rows = []
    for rec in recs:
        row = {h: _parse(x) for h, x in zip(header, rec)}
        row[_ID] = rec[0]
        rows.append(row)
    return header, rows


def _truncate(path: str, size: int) -> None:
    fd = os.open(path, os.O_WRONLY | getattr(os, "O_NOFOLLOW", 0))
    try:
        os.ftruncate(fd, size)
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def _field_limit(n: int):
    old = csv.field_size_limit()
    csv.field_size_limit(max(old, min(n, sys.maxsize)))
    try:
        yield
    finally:
        csv.field_size_limit(old)


def _read_records(path: str) -> tuple[list[str], list[list[str]], int | None]:
    """(header, records as lists of the CSV text fields, None or the length to truncate the
    file to so as to drop a partial last line) of a sweep CSV, validated; the file is only read."""
    with open(path, "rb") as fh:
        data = fh.read()
    if not data:
        return [], [], None
    end = data.rfind(b"\n")
    cut = None
    if end < len(data) - 1:  # partial last line
        cut = end + 1
        data = data[: end + 1]
    if not data:
        return [], [], cut
    try:
        text = data.decode()
    except UnicodeDecodeError:
        raise ValueError(f"{path} is not a sweep CSV (not UTF-8 text)") from None
    if "\0" in text:
        line = text.count("\n", 0, text.index("\0")) + 1
        raise ValueError(f"{path} is not a sweep CSV (a NUL byte on line {line})")
    with _field_limit(len(text) + 1):
        try:
            reader = csv.reader(io.StringIO(text))
            header = next(reader)
            if not header or header[0] != _ID:
                raise ValueError(f"{path} is not a sweep CSV (first column must be '{_ID}')")
            bad = [h for h in header if not h or not h.isprintable()]
            if bad or len(set(header)) != len(header):
                what = "an empty or unprintable column name" if bad else "a repeated column name"
                raise ValueError(f"{path} is not a sweep CSV ({what} in its header)")
            recs, seen = [], set()
            for lineno, rec in enumerate(reader, start=2):
                if len(rec) != len(header):
                    raise ValueError(f"{path}:{lineno} has {len(rec)} fields, header has {len(header)}")
                if rec[0] in seen:
                    raise ValueError(f"{path}:{lineno} duplicates case id {rec[0]!r}")
                seen.add(rec[0])
                recs.append(rec)
        except csv.Error as exc:
            raise ValueError(f"{path} is not a sweep CSV ({exc})") from None
    return header, recs, cut


class _Writer:
    """Appends rows to the sweep CSV, one flushed + fsynced write per row."""

    def __init__(self, path: str, header: list[str] | None, *, expected: list[str] | None = None):
        self.path = path
        self.header = header
        self.expected = expected    # the declared header: every row has exactly its columns
        self.fh = None          # opened at the first row: a sweep that computes nothing leaves no file
        self.failed = False

    def _open(self) -> None:
        try:  # never through a symbolic link (O_NOFOLLOW: also if one appeared since the check)
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise ValueError(_link_message(self.path)) from None
            raise
        if os.fstat(fd).st_nlink > 1:       # appeared since the check: appending would change the other names
            os.close(fd)
            raise ValueError(_hardlink_message(self.path))
        self.fh = os.fdopen(fd, "a", newline="")

    def write(self, row: dict[str, Any]) -> list[str]:
        """Append ``row``; returns its CSV record (the text fields, in header order)."""
        if self.expected is not None and set(row) != set(self.expected):
            raise ValueError(f"case {row[_ID]!r} returned the columns {sorted(set(row) - set(self.expected))} and lacks "
                             f"{sorted(set(self.expected) - set(row))} of the sweep's declared columns")
        if self.header is None:
            self.header = list(self.expected) if self.expected is not None else [_ID] + [k for k in row if k != _ID]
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
        if self.fh is None:
            self._open()
        try:
            self.fh.write(buf.getvalue())
            self.fh.flush()
            os.fsync(self.fh.fileno())
        except OSError as exc:  # disk full, I/O error: name the file (a cut row is dropped on resume)
            self.failed = True
            raise_with_path(exc, self.path)
            raise

    def close(self) -> None:
        if self.fh is None:
            return
        try:
            self.fh.close()
        except OSError:  # the buffered rest of a row that already failed to be written
            if not self.failed:
                raise


def _hardlink_message(path: str) -> str:
    return (f"{path} has other hard links; a sweep appends to its CSV, which would change the file under "
            "its other names: copy it (cp) or choose another --out")


def _link_message(path: str) -> str:
    return (f"{path} is a symbolic link; a sweep never writes through a link (its target would be "
            "changed): remove the link or choose another --out")


def _write_ordered(path: str, header: list[str], recs: list[list[str]]) -> None:
    """Rewrite the sweep CSV atomically with the records ``recs`` (the text already on disk,
    unchanged) in case order."""
    from drill._io import atomic_write

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(recs)
    with atomic_write(path, "w", newline="") as fh:
        fh.write(buf.getvalue())
