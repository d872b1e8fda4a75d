"""The one home of number validation (issue 14, "Strict types").

A parameter that the mathematics wants to be a real number accepts exactly the real numbers:
Python ``int`` and ``float``, numpy integer and floating scalars (and 0-d arrays of those
dtypes).  Everything else -- ``bool``/``numpy.bool_`` (True is not 1.0 the user meant), strings
and bytes (``"0.1"``), complex numbers (the imaginary part would be dropped silently), ``None``,
containers, objects with a ``__float__`` -- is a ``ValueError`` naming the parameter.  Arrays of
data (profiles, matrices, vectors) go through :func:`real_array`: complex, object, string and
boolean dtypes are refused, so no imaginary part is ever dropped.

    x = real_number("dt", dt, cond="> 0")      # float, finite, > 0, or ValueError naming dt
    a = real_array("yref(t)", values)          # float ndarray, or ValueError naming yref(t)
    flag = boolean("require_strong", value)    # True/False only
    n = integer("cells", cells, cond=">= 1")   # an int (no bool, no 3.0, no "3"), >= 1

Every entry point of ``monotone`` and ``drill`` validates its numbers here (drill's
``finite_number``, the friction laws' parameters, the config reader, the resolvent's ``lam``).
"""
from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["is_real_number", "real_number", "integer", "real_array", "boolean"]

_CONDS = {"> 0": lambda v: v > 0, ">= 0": lambda v: v >= 0, ">= 1": lambda v: v >= 1, "": lambda v: True}


def is_real_number(value) -> bool:
    """True for Python/numpy ints and floats (and 0-d real arrays); False for bools, strings,
    complex numbers and everything else."""
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    if isinstance(value, (np.integer, np.floating)):
        return True
    return isinstance(value, numbers.Real)  # int, float, Fraction; never complex


def real_number(name: str, value, *, kind: str = "a finite number", finite: bool = True, cond: str = "") -> float:
    """``float(value)`` for a real number ``value``, else a ValueError "``name`` must be <kind>".

    ``finite``: NaN and ±inf are refused ("``name`` must be finite"); ``cond`` (``"> 0"``,
    ``">= 0"``, ``">= 1"`` or ``""``) is checked too ("``name`` must be finite and > 0").
    Integers too large for a float (TOML allows any number of digits) are refused with the
    range, never an OverflowError."""
    if cond not in _CONDS:
        raise ValueError(f"cond must be one of {sorted(_CONDS)}, got {cond!r}")
    if not is_real_number(value):
        raise ValueError(f"{name} must be {kind}, got {_show(value)}")
    try:
        v = float(value)
    except OverflowError:
        raise ValueError(f"{name} must be {kind} within the double range (|x| <= 1.8e308), "
                         f"got an integer of {len(str(abs(int(value))))} digits") from None
    what = ("finite and " if finite else "") + cond if cond else "finite"
    if finite and not math.isfinite(v):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    if not _CONDS[cond](v):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return v


def integer(name: str, value, *, cond: str = "") -> int:
    """``int(value)`` for a Python or numpy integer (not a bool, not a float such as 3.0 or a
    string "3"), meeting ``cond`` (as :func:`real_number`), else a ValueError naming ``name``."""
    if cond not in _CONDS:
        raise ValueError(f"cond must be one of {sorted(_CONDS)}, got {cond!r}")
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iu":
        ok, value = True, value.item()
    if not ok:
        raise ValueError(f"{name} must be an integer{' ' + cond if cond else ''}, got {_show(value)}")
    if not _CONDS[cond](value):
        raise ValueError(f"{name} must be an integer {cond}, got {value!r}")
    return int(value)


def real_array(name: str, value, *, finite: bool = False) -> np.ndarray:
    """``value`` as a float ndarray; complex, object, string, bytes and boolean data (or data
    that numpy cannot make into a numeric array) are a ValueError naming ``name``."""
    try:
        arr = np.asarray(value)
    except Exception as exc:  # noqa: BLE001 - ragged lists etc.
        raise ValueError(f"{name} must be an array of real numbers: {exc}") from None
    if arr.dtype.kind not in "iuf":
        what = {"c": "complex", "O": "object", "U": "string", "S": "bytes", "b": "boolean"}.get(arr.dtype.kind,
                                                                                                str(arr.dtype))
        raise ValueError(f"{name} must be an array of real numbers, got {what} values (dtype {arr.dtype})")
    arr = arr.astype(float, copy=False)
    if finite and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got non-finite entries")
    return arr


def boolean(name: str, value) -> bool:
    """``value`` if it is True or False (Python or numpy bool), else a ValueError: a string
    "no" is not false, 0/1 are not flags."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ValueError(f"{name} must be true or false, got {_show(value)}")


def _show(value) -> str:
    r = repr(value)
    return r if len(r) <= 80 else r[:77] + "..."
