"""The banded inclusion beside non-monotone laws (issue 25 item 3): the γ-shifted problem is convex,
the certificate has no division by 1 − λγ (the ZeroDivisionError reproducer), and random problems
with max λγ >= 1 that the constructor accepts are solved to the inclusion residual 1e-10, against an
independent forward-backward solve of the shifted problem; special entries (laws without a
piecewise-linear table beside tabled ones) through the compiled passes and the chain method."""
import numpy as np
import pytest
import scipy.sparse as sp

import drill
from drill import DrillString
from drill.friction import Coulomb, Stribeck
from monotone.solvers.banded import BandedInclusion


def test_zero_division_reproducer():
    r = BandedInclusion([[10.]], [Stribeck(1, .5, .25)], [1.], 1.).solve([5.])
    y, f = float(r.value[0]), float(r.info["selection"][0])
    law = Stribeck(1, .5, .25)
    assert abs(10 * y + f - 5.0) <= 1e-12
    lo, hi = law.bounds(y)
    assert lo - 1e-12 <= f <= hi + 1e-12
    assert np.isfinite(r.tol)


def _independent(H, laws, w, lam, b, iters=20000):
    """Forward-backward on the shifted convex problem ½yᵀH̃y − bᵀy + λΣ w_i φ̃_i(y_i), H̃ = H − λWγ,
    with the laws' resolvents of F + γI: J_{a(F+γ)}(x) = J_{a/(1+aγ)F}(x/(1+aγ)) (dense, no banded code)."""
    gam = np.array([l.gamma if not l.monotone else 0.0 for l in laws])
    Ht = H - np.diag(lam * w * gam)
    ev = np.linalg.eigvalsh(Ht)
    assert ev[0] > 0
    t = 1.0 / ev[-1]
    y = np.zeros(len(laws))
    for _ in range(iters):
        x = y - t * (Ht @ y - b)
        a = t * lam * w
        f = 1.0 + a * gam
        y_new = np.array([l.resolvent_batch(np.array([xi / fi]), ai / fi)[0] for l, xi, fi, ai in zip(laws, x, f, a)])
        if np.max(np.abs(y_new - y)) <= 1e-15 * (1 + np.max(np.abs(y))):
            return y_new
        y = y_new
    return y


@pytest.mark.parametrize("seed", range(6))
def test_random_problems_with_large_lambda_gamma(seed):
    rng = np.random.default_rng(seed)
    n = 25
    w = rng.uniform(0.5, 2.0, n)
    off = -rng.uniform(0.1, 1.0, n - 1)
    lam = rng.uniform(1.0, 3.0)
    laws = []
    for i in range(n):
        k = rng.integers(3)
        if k == 0:
            laws.append(Stribeck(rng.uniform(0.5, 1.5), rng.uniform(0.1, 0.5), rng.uniform(0.1, 0.5), 0.01))
        elif k == 1:
            laws.append(Coulomb(rng.uniform(0.2, 1.0), rng.uniform(0.0, 0.5)))
        else:
            laws.append(Stribeck(0.8, 0.3, 0.3, 0.0))
    gam = np.array([l.gamma if not l.monotone else 0.0 for l in laws])
    # the diagonal: the shifted rows diagonally dominant by a random margin, so H̃ ≻ 0 while λγ >= 1
    d = lam * w * gam + np.abs(np.concatenate([off, [0]])) + np.abs(np.concatenate([[0], off])) + rng.uniform(0.05, 1.0, n)
    H = np.diag(d) + np.diag(off, 1) + np.diag(off, -1)
    assert np.max(lam * gam) >= 1.0
    inc = BandedInclusion([d, off], laws, w, lam)
    b = 3.0 * rng.standard_normal(n)
    r = inc.solve(b)
    y, f = r.value, r.info["selection"]
    res = H @ y + lam * w * f - b
    assert np.max(np.abs(res)) <= 1e-10 * (1 + np.max(np.abs(b)))
    for law, yi, fi in zip(laws, y, f):
        lo, hi = law.bounds(float(yi))
        assert lo - 1e-10 <= fi <= hi + 1e-10
    ref = _independent(H, laws, w, lam, b)
    assert np.max(np.abs(y - ref)) <= 1e-10 * (1 + np.max(np.abs(ref)))
    # the certificate bounds the error in the H̃-norm
    Ht = H - np.diag(lam * w * gam)
    dv = y - ref
    assert np.sqrt(dv @ Ht @ dv) <= r.tol + 1e-12


def test_special_entries_beside_tabled_laws_agree_with_the_generic_path():
    # a Stribeck entry among Coulomb entries: the compiled passes and the chain method (special entry)
    # against the same inclusion with every law treated generically (a Stribeck everywhere's path)
    rng = np.random.default_rng(3)
    n = 400
    w = np.full(n, 0.8)
    off = -rng.uniform(0.8, 1.0, n - 1)
    d = 2.2 + rng.uniform(0.0, 0.1, n)
    laws = [Coulomb(0.3, 0.005)] * n
    laws[-1] = Stribeck(0.6, 0.35, 0.3, 0.02)
    laws[n // 2] = Stribeck(0.5, 0.2, 0.2, 0.0)
    inc = BandedInclusion([d, off], laws, w, 0.5, rows=True, window=20)
    assert inc._pwl is not None and inc._chain is not None and inc._spec_idx.tolist() == [n // 2, n - 1]
    H = sp.diags([off, d, off], [-1, 0, 1]).toarray()
    for _ in range(5):
        b = 2.0 * rng.standard_normal(n)
        r = inc.solve(b, y0=rng.standard_normal(n))
        y, f = r.value, r.info["selection"]
        assert np.max(np.abs(H @ y + 0.5 * w * f - b)) <= 1e-10 * (1 + np.max(np.abs(b)))
        for law, yi, fi in zip(laws, y, f):
            lo, hi = law.bounds(float(yi))
            assert lo - 1e-10 <= fi <= hi + 1e-10
        ref = BandedInclusion([d, off], laws, w, 0.5, window=None)      # no local passes
        assert np.max(np.abs(ref.solve(b).value - y)) <= 1e-10


def test_drill_stribeck_bit_with_dt_gamma_above_one():
    # dt·γ >= 1 at the bit while J/dt + ΓG/c > γ (the documented step condition) holds: it runs
    bit = Stribeck(0.6, 0.35, 0.01, 0.02)                      # γ ≈ 25
    m = DrillString(1.0, 1.0, 1.0, 2.0, 1.0, bit, distributed_friction=Coulomb(0.3, 0.005),
                    initial_velocity=lambda x: np.cos(3 * np.pi * x), initial_bit_velocity=1.0)
    dt = 0.05
    assert dt * bit.gamma >= 1.0 and 2.0 / dt + 1.0 > bit.gamma
    res = drill.simulate(m, torque=lambda t: -min(t, 1.0), T=2.0, dt=dt, cells=50)
    E = res.energy
    gap = np.diff(E.stored) - np.diff(E.supplied) + np.diff(E.dissipated_friction)
    assert np.all(gap <= 1e-12 * (1 + E.stored[1:]))
    assert res.params["newton_iterations_max"] >= res.params["newton_iterations_median"] >= 1
