"""Determinism (issue 8): the same input gives bit-identical results -- across runs of
drill.simulate, and across sweep backends (in-process, the process pool twice, a Dask
LocalCluster with worker processes), down to the bytes of the CSV file."""
from __future__ import annotations

import hashlib
import time

import numpy as np
import pytest

import drill
from drill.model.friction import Coulomb, Stribeck
from drill.studies.sweep import case_id, read_rows, run_sweep


def _model(kind: str, level: float):
    law = (Coulomb(level=level, viscous=0.1) if kind == "coulomb"
           else Stribeck(mu_s=1.5 * level, mu_k=level, v_s=0.5, viscous=0.05))
    return drill.DrillString(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                             bit_friction=law)


def _arrays(r) -> dict[str, np.ndarray]:
    out = {k: getattr(r, k) for k in ("t", "y", "z", "u")}
    for k in ("stored", "supplied", "dissipated_friction", "numerical_dissipation"):
        out[f"energy_{k}"] = np.asarray(getattr(r.energy, k))
    for k, v in (r.fields or {}).items():
        out[f"fields_{k}"] = np.asarray(v)
    return out


def sim_case(p: dict) -> dict:
    """A sweep case: one drill.simulate run; outputs are final values and a digest of every
    array (so equal rows mean bit-identical trajectories)."""
    r = drill.simulate(_model(p["law"], p["level"]), torque=lambda t: -p["U"] * min(t, 1.0), T=2.0,
                       dt=p["dt"], cells=p["cells"], scheme=p["scheme"])
    h = hashlib.sha256()
    for k, a in sorted(_arrays(r).items()):
        h.update(k.encode())
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return {"y_final": float(r.y[-1]), "stored_final": float(r.energy.stored[-1]),
            "friction_final": float(r.energy.dissipated_friction[-1]),
            "stick_time": float(sum(b - a for a, b in r.sticking_intervals)), "digest": h.hexdigest()}


CASES = [{"law": law, "level": lv, "U": U, "dt": 4e-3, "cells": 32, "scheme": sch}
         for law, lv, U, sch in [("coulomb", 0.5, 0.3, "euler"), ("coulomb", 0.5, 0.8, "theta"),
                                 ("stribeck", 0.4, 0.6, "euler"), ("stribeck", 0.3, 1.0, "theta"),
                                 ("coulomb", 0.2, 0.1, "euler"), ("stribeck", 0.5, 0.9, "euler")]]


@pytest.mark.parametrize("scheme", ["euler", "theta"])
def test_simulate_twice_is_bit_identical(scheme):
    kw = dict(torque=lambda t: -0.7 * min(t, 1.0), T=2.0, dt=4e-3, cells=40, scheme=scheme, store_fields=25)
    a = drill.simulate(_model("stribeck", 0.4), **kw)
    b = drill.simulate(_model("stribeck", 0.4), **kw)
    A, B = _arrays(a), _arrays(b)
    assert A.keys() == B.keys() and any(k.startswith("fields_") for k in A)
    for k in A:
        assert np.array_equal(A[k], B[k]), k  # bit for bit, not allclose
    assert a.sticking_intervals == b.sticking_intervals


def slow_first(p):
    if p["x"] == 0:
        time.sleep(0.4)  # finishes last
    return {"y": p["x"] / 3.0}


def test_rows_are_in_case_order_whatever_the_completion_order(tmp_path):
    cases = [{"x": i} for i in range(5)]
    path = str(tmp_path / "o.csv")
    res = run_sweep(slow_first, cases, path, workers=2, progress=False)
    assert [r["x"] for r in read_rows(path)[1]] == [0, 1, 2, 3, 4]
    assert res.computed == [case_id(c) for c in cases]
    # floats round-trip bit for bit through the CSV (repr)
    assert [r["y"] for r in read_rows(path)[1]] == [i / 3.0 for i in range(5)]


def test_sweep_backends_give_byte_identical_files(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    paths = {k: str(tmp_path / f"{k}.csv") for k in ("inproc", "pool1", "pool2", "dask")}
    run_sweep(sim_case, CASES, paths["inproc"], workers=1, progress=False)
    run_sweep(sim_case, CASES, paths["pool1"], workers=2, progress=False)
    run_sweep(sim_case, CASES, paths["pool2"], workers=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        run_sweep(sim_case, CASES, paths["dask"], dask=client, progress=False)
    data = {k: open(p, "rb").read() for k, p in paths.items()}
    assert data["pool1"] == data["inproc"] and data["pool2"] == data["inproc"] and data["dask"] == data["inproc"]
    # and they are the bits of a direct call
    rows = read_rows(paths["dask"])[1]
    for c, r in zip(CASES, rows):
        direct = sim_case(c)
        assert r["case_id"] == case_id(c)
        assert all(r[k] == v for k, v in direct.items())
    assert len({r["digest"] for r in rows}) == len(CASES)  # the cases really differ


def test_resume_of_a_complete_but_unordered_file_puts_it_in_case_order(tmp_path):
    # as left by a kill after the last row was appended but before the case-order rewrite
    cases = [{"x": i} for i in range(4)]
    path = tmp_path / "u.csv"
    run_sweep(slow_first, cases, str(path), workers=1, progress=False)
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(lines[0] + "".join(reversed(lines[1:])))
    res = run_sweep(slow_first, cases, str(path), workers=1, progress=False, resume=True)
    assert res.computed == [] and path.read_text() == "".join(lines)
