"""Fuzzing of the ``drill`` CLI with generated TOML documents and argument lists, and of the
strict number types of the Python API (issue 14, second round).

Property: ``drill.cli.main(argv)`` never lets an exception out and ends in exactly one of

* exit 0 with its outputs written (``summary.json`` and ``result.npz`` for ``simulate``,
  ``sweep.csv`` for ``sweep``), loadable;
* exit 2 with one line ``drill CMD: error: ... (bad input)`` (or argparse's usage error);
* exit 1 with one line ``drill CMD: the run failed numerically: ...``;

and never prints a traceback.  The TOML documents are written as text (not through a TOML
writer), so they include what writers refuse: integers of hundreds of digits, deep nesting,
arrays where tables belong, binary junk.  DRILL_FUZZ_SCALE multiplies the example counts.
"""
from __future__ import annotations

import contextlib
import io
import math
import os
import re
import tempfile

import numpy as np
import pytest
from _limits import time_limit
from hypothesis import HealthCheck, event, given, settings, strategies as st

import drill
from drill.cli import main
from monotone import Coulomb

SCALE = max(1, int(os.environ.get("DRILL_FUZZ_SCALE", "1")))
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

BASE = {
    ("model", "length"): "1.0", ("model", "density"): "1.0", ("model", "shear_modulus"): "1.0",
    ("model", "bit_inertia"): "1.0", ("model", "Gamma"): "1.0",
    ("model.bit_friction", "law"): '"coulomb"', ("model.bit_friction", "level"): "0.5",
    ("torque", "form"): '"ramp"', ("torque", "value"): "-1.0", ("torque", "ramp_time"): "1.0",
    ("numerics", "T"): "0.05", ("numerics", "dt"): "0.01", ("numerics", "cells"): "4",
}
KEYS = list(BASE) + [("numerics", "theta"), ("numerics", "scheme"), ("numerics", "require_strong"),
                     ("numerics", "store_fields"), ("numerics", "solver"), ("", "title"), ("preset", "name"),
                     ("convergence", "levels"), ("convergence", "quick_levels"), ("model", "sections")]
#: TOML value texts, hostile ones included
VALUES = st.one_of(
    st.sampled_from(["0", "-1", "1e308", "1e-320", "nan", "inf", "-inf", "true", "false", '"0.1"', '"no"', "[]",
                     "[1, 2]", "{}", "{ a = 1 }", '"$x^$"', '"$\\\\frac{1$"', '"np"', '"FIELD_SCALE"', '"paper"',
                     '"theta"', '"clarabel"', '"characteristics"', "1" + "0" * 400, "-" + "9" * 300, "2.5", "0.5",
                     "3", "100000000", "1979-05-27", '"' + "x" * 2000 + '"', "[[[[[[1]]]]]]"]),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.integers(-10 ** 30, 10 ** 30).map(str),
)
FLAGS = st.sampled_from(["--quick", "--no-plots", "--resume", "--overwrite", "--workers", "--set", "--fast", "-x",
                         "1", "0", "two", "model.density=1,2", "model.sections.3.length=1", "model.density.x=1",
                         "numerics.cells=1e8", "model.density=", "=", "numerics.T=0.05,0.04"])


def document(edits, junk: bytes | None) -> bytes:
    tables: dict[str, dict[str, str]] = {}
    for (t, k), v in BASE.items():
        tables.setdefault(t, {})[k] = v
    for kind, (t, k), v in edits:
        if kind == "set":
            tables.setdefault(t, {})[k] = v
        else:
            tables.get(t, {}).pop(k, None)
    lines = [f"{k} = {v}" for k, v in tables.pop("", {}).items()]
    for t, kv in tables.items():
        lines.append(f"[{t}]")
        lines += [f"{k} = {v}" for k, v in kv.items()]
    text = ("\n".join(lines) + "\n").encode()
    return text if junk is None else junk + text


def run_cli(argv) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except SystemExit as e:   # argparse usage errors
            rc = e.code
    return rc, err.getvalue()


def check_outcome(rc, err: str, command: str, out: str) -> None:
    assert "Traceback" not in err, err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    if rc == 0:
        event("exit 0")
        if command == "simulate":
            assert os.path.isfile(os.path.join(out, "summary.json"))
            res = drill.SimulationResult.load_npz(os.path.join(out, "result.npz"))
            assert np.all(np.isfinite(res.y)) and np.all(np.isfinite(res.energy.stored))
        elif command == "sweep":
            assert os.path.isfile(os.path.join(out, "sweep.csv"))
        return
    assert rc in (1, 2), (rc, err)
    event(f"exit {rc}")
    assert lines, "no message"
    if rc == 2:
        usage = any(re.search(r"error: (argument|unrecognized|the following|invalid choice|--)", ln) for ln in lines)
        assert usage or (len(lines) == 1 and lines[0].startswith(f"drill {command}: error: ")
                         and lines[0].endswith("(bad input)")), err
    else:
        assert len(lines) == 1 and (f"drill {command}: the run failed numerically: " in lines[0]
                                    or "case" in lines[0] or "cannot write" in lines[0]), err


EDITS = st.lists(st.one_of(st.tuples(st.just("set"), st.sampled_from(KEYS), VALUES),
                           st.tuples(st.just("del"), st.sampled_from(list(BASE)), st.none())), max_size=4)


@settings(max_examples=30 * SCALE, **SETTINGS)
@given(edits=EDITS, junk=st.one_of(st.none(), st.none(), st.binary(min_size=1, max_size=16)),
       command=st.sampled_from(["simulate", "simulate", "sweep", "converge"]), flags=st.lists(FLAGS, max_size=3))
def test_cli_on_generated_toml_and_argv_never_tracebacks(edits, junk, command, flags):
    with tempfile.TemporaryDirectory() as d:
        cfg = os.path.join(d, "c.toml")
        with open(cfg, "wb") as fh:
            fh.write(document(edits, junk))
        out = os.path.join(d, "o")
        argv = [command, cfg, "--out", out] + flags
        if command == "simulate" and "--no-plots" not in flags:
            argv.append("--no-plots")
        if command in ("sweep", "converge"):
            argv += ["--no-progress", "--workers", "1"]
        if command == "sweep" and "--set" not in flags:
            argv += ["--set", "model.density=1,2"]
        if command == "converge":
            argv.append("--quick")
        with time_limit(60):
            rc, err = run_cli(argv)
        check_outcome(rc, err, command, out)


# ----------------------------------------------------------------------------------------------
# strict types in the Python API
# ----------------------------------------------------------------------------------------------
NOT_REAL = st.one_of(st.text(max_size=4), st.booleans(), st.complex_numbers(allow_nan=False, max_magnitude=1e3), st.none(), st.just(np.bool_(True)),
                     st.just(np.complex128(1.0)), st.just([1.0]), st.just(b"1"))
REAL = st.one_of(st.floats(0.05, 2.0), st.integers(1, 3), st.floats(0.05, 2.0).map(np.float32),
                 st.integers(1, 3).map(np.int64))
SLOTS = ["T", "dt", "theta", "stick_tol", "density", "length", "Gamma", "level", "viscous", "yref", "k"]


def _call(slot: str, value):
    m = dict(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0)
    sim = dict(T=0.05, dt=0.01, cells=4)
    if slot in m:
        m[slot] = value
        return drill.simulate(drill.DrillString(**m, bit_friction=Coulomb(0.5)), **sim)
    if slot in ("level", "viscous"):
        return Coulomb(**{slot: value})
    if slot in ("yref", "k"):
        kw = dict(psi=drill.Funnel(8.0, 1.0, 0.1), yref=5.0, k=1.0)
        kw[slot] = value
        return drill.FunnelController(**kw)
    if slot == "theta":
        sim.update(scheme="theta")
    sim[slot] = value
    return drill.simulate(drill.DrillString(**m, bit_friction=Coulomb(0.5)), **sim)


@settings(max_examples=60 * SCALE, **SETTINGS)
@given(slot=st.sampled_from(SLOTS), value=NOT_REAL)
def test_non_real_numbers_are_refused_by_name(slot, value):
    """A string, bool, complex number, None, list or bytes where a real number is expected is a
    ValueError naming the parameter, never taken as a number (no float("0.1"), no True as 1,
    no dropped imaginary part)."""
    with time_limit(20):
        with pytest.raises(ValueError) as info:
            _call(slot, value)
    assert re.search(rf"(?<![A-Za-z_]){re.escape(slot)}(?![A-Za-z_])", str(info.value)), str(info.value)


@settings(max_examples=30 * SCALE, **SETTINGS)
@given(slot=st.sampled_from(SLOTS), value=REAL)
def test_real_numbers_of_every_kind_are_accepted(slot, value):
    """Python and numpy ints and floats are numbers: the same value as a Python float gives the
    same result (the strict check refuses types, not values)."""
    if slot == "theta" and not 0.5 <= float(value) <= 1.0:
        value = 0.75
    if slot == "dt" and isinstance(value, (float, np.floating)):
        value = type(value)(0.01)   # keep the grid small, keep the type
    with time_limit(20):
        try:
            a = _call(slot, value)
        except ValueError as exc:   # a value outside the parameter's range: then both refuse it
            with pytest.raises(ValueError):
                _call(slot, float(value))
            assert slot in str(exc)
            return
        b = _call(slot, float(value))
    if isinstance(a, drill.SimulationResult):
        np.testing.assert_array_equal(a.y, b.y)
    else:
        assert repr(a) == repr(b)


# ----------------------------------------------------------------------------------------------
# crafted .npz files: sizes and shapes from the headers before any array is read
# ----------------------------------------------------------------------------------------------
MEMBERS = ["t", "y", "z", "u", "energy__stored", "sticking_intervals", "stick_tol", "params_json", "fields__tau",
           "junk"]


@settings(max_examples=40 * SCALE, **SETTINGS)
@given(members=st.lists(st.tuples(st.sampled_from(MEMBERS),
                                  st.lists(st.one_of(st.integers(0, 4), st.sampled_from([10 ** 6, 10 ** 12])),
                                           max_size=2),
                                  st.sampled_from(["<f8", "<i4", "<U8", "|b1"]),
                                  st.booleans()),
                        min_size=1, max_size=6, unique_by=lambda m: m[0]))
def test_crafted_npz_is_refused_from_its_headers_or_loads(members):
    """A .npz whose headers claim any shape (up to 8 TB), with the data present or missing, is a
    ValueError naming the file, or loads as a result whose series all have the length of t;
    never a MemoryError, never gigabytes allocated (each example writes at most a few MB)."""
    import zipfile

    from numpy.lib import format as npformat

    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "c.npz")
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
            for name, shape, descr, honest in members:
                shape = tuple(shape)
                nbytes = int(np.prod(shape, dtype=object)) * np.dtype(descr).itemsize
                with z.open(name + ".npy", "w", force_zip64=True) as fh:
                    npformat.write_array_header_1_0(fh, {"descr": descr, "fortran_order": False, "shape": shape})
                    fh.write(bytes(min(nbytes, 2 ** 20) if honest else min(nbytes, 16)))
        with time_limit(20):
            try:
                res = drill.SimulationResult.load_npz(path)
            except ValueError as exc:
                assert "c.npz" in str(exc), str(exc)
                event("refused")
                return
            except (KeyError, TypeError) as exc:  # a member missing: load_npz names it
                pytest.fail(f"{type(exc).__name__}: {exc}")
        event("loaded")
        for name in ("y", "z", "u"):
            assert getattr(res, name).shape == res.t.shape
