"""The layered kernel's Stribeck node pass in sweeps (drill.numerics.layered_kernels._stribeck_block): the
same node step as the scalar warm-started Newton (_stribeck_warm) at every entry, bit for bit (the same
float operations in the same order: the stick-slip of a field case amplifies a one-ulp change of one
exponential to 1e-8 in 60 s), on tables the bench does not use (levels and v_s varying entry to entry,
steep drops, viscous parts or none, torque units from N m to MN m, warm states none, near and far), and a
plant with such a law along the string against the plant's numpy path (an independent vectorised root)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import drill
from drill.model.friction import Coulomb, Stribeck
from drill.numerics import layered_kernels as lk
from drill.numerics.layered import LayeredPlant


def _table(rng, n, unit):
    """Stribeck rows (μ_s, μ_k, v_s, viscous, constants) and λ with λγ < 1, the levels in ``unit``."""
    mu_s = unit * rng.uniform(0.0, 2.0, n)
    f_rat = np.where(rng.random(n) < 0.5, 0.3, rng.uniform(0.2, 0.99, n))   # half of them the steep 0.3
    mu_k = f_rat * mu_s
    vs = rng.uniform(0.02, 1.5, n)
    visc = np.where(rng.random(n) < 0.5, 0.0, unit * rng.uniform(0.0, 0.3, n))
    gam = np.maximum(0.0, (mu_s - mu_k) / vs - visc)
    lam = np.where(gam > 0, rng.uniform(0.0, 0.999, n) / np.where(gam > 0, gam, 1.0), rng.uniform(0, 1, n) / unit)
    q = np.zeros((n, 8))
    q[:, 0], q[:, 1], q[:, 2], q[:, 3] = mu_s, mu_k, vs, visc
    lk.stribeck_constants(q, lam)
    return q, lam


def _reference(P, M, qT, lam, warm):
    """The pass entry by entry with the scalar node step (the loop the sweeps replace)."""
    P, M, warm = P.copy(), M.copy(), warm.copy()
    db = np.zeros(P.size)
    for t in range(P.size):
        v = (P[t] + M[t]) * 0.5
        vn, ok, warm[0, t], warm[1, t] = lk._stribeck_warm(v, lam[t], qT[0, t], qT[1, t], qT[3, t], qT[4, t],
                                                           qT[5, t], qT[6, t], qT[7, t], warm[0, t], warm[1, t])
        assert ok
        d = v - vn
        db[t] = d
        P[t] -= d
        M[t] -= d
    return P, M, db, warm


@pytest.mark.parametrize("unit", [1e-3, 1.0, 1e3, 1e6])
def test_the_sweeps_equal_the_scalar_node_step_bit_for_bit(unit):
    rng = np.random.default_rng(int(math.log10(unit)) + 10)
    n = 600
    q, lam = _table(rng, n, unit)
    qT = np.ascontiguousarray(q.T)
    for trial in range(6):
        # velocities: stuck (|v| <= λμ_s), barely sliding, fast; warm states none, near the root, far
        v = rng.normal(0.0, 1.0, n) * rng.choice([0.1, 1.0, 10.0], n)
        v[rng.random(n) < 0.15] = 0.0
        half = rng.normal(0.0, 0.3, n)
        P, M = v + half, v - half
        ref_root = np.abs(v) * rng.uniform(0.0, 1.0, n)
        wp = np.select([rng.random(n) < 0.2, rng.random(n) < 0.5], [0.0, ref_root * (1 + 1e-6 * rng.normal(size=n))],
                       rng.uniform(0.0, 20.0, n))
        warm = np.zeros((6, n))                          # rows 0, 1: (w, e); 2..5 the sweeps' scratch
        warm[0], warm[1] = np.abs(wp), np.exp(-np.abs(wp) / q[:, 2])
        if trial == 0:                                   # the warm states of a first pass: none
            warm[:] = 0.0
        want = _reference(P, M, qT, lam, warm)
        got_P, got_M, db, got_w = P.copy(), M.copy(), np.zeros(n), warm.copy()
        st = lk._stribeck_block(got_P, got_M, db, qT, lam, got_w, 0, n)
        assert st == lk.STATUS_OK
        for x, w in zip((got_P, got_M, db, got_w[:2]), want[:3] + (want[3][:2],)):
            np.testing.assert_array_equal(x, w)
        # the sweeps saw every kind of entry: stuck, accepted at the first step, and left for the scalar step
        stuck = np.abs(v) <= lam * q[:, 0]
        assert 0 < stuck.sum() < n
        # a second pass from the new warm states (the run's common case: near the root)
        want2 = _reference(got_P + 1e-3 * half, got_M - 1e-3 * half, qT, lam, got_w)
        P2, M2, w2 = got_P + 1e-3 * half, got_M - 1e-3 * half, got_w.copy()
        assert lk._stribeck_block(P2, M2, db, qT, lam, w2, 0, n) == lk.STATUS_OK
        for x, w in zip((P2, M2, db, w2[:2]), want2[:3] + (want2[3][:2],)):
            np.testing.assert_array_equal(x, w)


def test_a_non_finite_velocity_is_named_as_the_node_input():
    rng = np.random.default_rng(3)
    q, lam = _table(rng, 50, 1.0)
    qT = np.ascontiguousarray(q.T)
    for bad in (math.nan, math.inf, -math.inf):
        P, M = rng.normal(size=50), rng.normal(size=50)
        P[17] = bad
        st = lk._stribeck_block(P, M, np.zeros(50), qT, lam, np.zeros((6, 50)), 0, 50)
        assert st == lk.STATUS_NODE_INPUT


def _varying(unit):
    """Levels and v_s varying node to node (a rough wellbore), a steep drop f_rat 0.3, torques in ``unit``."""
    def law(x):
        level = unit * 0.04 * (1.0 + 0.8 * math.sin(7.0 * x) ** 2)
        return Stribeck(level, 0.3 * level, 0.1 + 0.15 * (1.0 + math.cos(11.0 * x)), viscous=unit * 0.002 * x)
    secs = [drill.Section(1.0, unit * 1.0, unit * 1.0), drill.Section(0.5 * math.sqrt(2.0), unit * 2.0, unit * 4.0)]
    return drill.DrillString.from_sections(secs, bit_inertia=unit * 0.5, Gamma=1.0, bit_friction=Coulomb(unit * 0.2),
                                           distributed_friction=law, top_inertia=unit * 0.7)


@pytest.mark.parametrize("unit", [1.0, 1e-3])
def test_a_law_varying_along_the_string_in_other_units_against_the_numpy_path(unit):
    """Stribeck with its own levels and v_s at every node, f_rat 0.3, torques in N m or kN m (the same
    string: every torque quantity times ``unit``), under a PI loop: the compiled sweeps against the numpy
    path's vectorised root (to the drift of its 1e-14 stopping rule over the run), and the velocities the
    same in both units (to rounding: the scheme is unit-invariant)."""
    m = _varying(unit)
    ctrl = drill.PI(1.0, unit * 0.5, unit * 0.5)    # target 1 rad/s, gains in the torque unit
    out = []
    for compiled in (True, False):
        LayeredPlant.use_compiled = compiled
        try:
            out.append(drill.simulate(m, controller=ctrl, T=4.0, dt=0.005, solver="layered"))
        finally:
            LayeredPlant.use_compiled = True
    a, b = out
    assert a.params["loop"] == "compiled" and b.params["loop"] == "python"
    n = a.t.size - 1
    vmax = 1.0 + max(np.max(np.abs(b.z)), np.max(np.abs(b.y)))
    tol = n * 1e-14 * vmax / (1.0 - 0.999)
    for x, w in ((a.y, b.y), (a.z, b.z)):
        assert np.max(np.abs(x - w)) <= tol
    assert np.max(np.abs(a.u - b.u)) <= tol * max(1.0, np.max(np.abs(b.u)))
    assert np.max(np.abs(b.y)) > 0.1            # the bit moved
    if unit != 1.0:
        ref = drill.simulate(_varying(1.0), controller=drill.PI(1.0, 0.5, 0.5), T=4.0, dt=0.005, solver="layered")
        assert np.max(np.abs(a.z - ref.z)) <= 1e-9 and np.max(np.abs(a.y - ref.y)) <= 1e-9
