"""The random two-block resolvent of issue 25 (the bench's ``twoblock_random``) is exact: per-entry
resolvent tables (laws and metrics interleaved entry by entry) against the laws' own resolvents,
the cold start's chain-first solve against an independent solve (clarabel, or Newton without local
passes) to the inclusion residual 1e-10, and firm nonexpansiveness."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, assume, given, settings, strategies as st

import monotone as mt
from monotone.checks import check_firmly_nonexpansive
from monotone.laws import Coulomb, DeadZone, Relay, Saturation, Zero
from monotone.solvers import resolve_sum
from monotone.solvers.banded import BandedInclusion, BandedResolvent

POOL = [Coulomb(0.3), Coulomb(0.5, 0.1), Coulomb(0.5, 0.2), DeadZone(0.4, 1.5), Saturation(0.7, 2.0),
        Relay(-0.5, 0.8), Zero()]


def random_problem(seed: int, n: int, wlo: float, whi: float, kinds: list[int]):
    """issue 25's random two-block problem (bench: drill.bench.banded_figures.random_twoblock) with
    weights and couplings uniform in [wlo, whi] and the laws drawn per entry from POOL[kinds]."""
    rng = np.random.default_rng(seed)
    n2 = (n - 1) // 2
    n1 = n - n2
    w1, w2 = rng.uniform(wlo, whi, n1), rng.uniform(wlo, whi, n2)
    a, b = rng.uniform(wlo, whi, n2), rng.uniform(wlo, whi, n2)
    M12 = sp.diags([-a, b], [0, -1], shape=(n1, n2)).tocsr()
    M21 = -(sp.diags(1.0 / w2) @ M12.T @ sp.diags(w1)).tocsr()
    X1, X2 = mt.Space(w1), mt.Space(w2)
    X = mt.ProductSpace(X1, X2)
    D = mt.Linear(X, sp.bmat([[None, M12], [M21, None]]).tocsr())
    laws = [POOL[kinds[int(k)]] for k in rng.integers(0, len(kinds), n2)]
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, laws))
    return X, D, B, laws, rng


def inclusion_distance(D, B, x, y, lam):
    """dist((x − y)/λ − D y, B(y)) relative to the size of the terms it is the difference of
    (max |x|/λ and max |D||y|: with weights and couplings over two decades H is ill-conditioned and
    rounding in y shows in D y at that size)."""
    v = (x - y) / lam - D.matrix @ y
    return B.image(y).distance(v) / (1.0 + np.max(np.abs(x)) / lam + np.max(abs(D.matrix) @ np.abs(y)))


def assert_independent_solves(X, D, B, laws, x, y, lam, max_iter: int) -> None:
    """y = J_λ(D + B) x to the inclusion residual 1e-10, the solution of Newton without local passes
    (``max_iter``) to 1e-9 and, for Coulomb laws at n <= 120, clarabel + polish to 1e-8 (relative
    to 1 + ‖x‖)."""
    assert inclusion_distance(D, B, x, y, lam) <= 1e-10
    ref = BandedResolvent(D, B, lam, window=None, max_iter=max_iter).solve(x).value
    nx = 1.0 + np.sqrt(X.inner(x, x))
    d = y - ref
    assert np.sqrt(X.inner(d, d)) <= 1e-9 * nx
    if all(isinstance(l, Coulomb) for l in laws) and X.dim <= 120:
        cl = resolve_sum(D + B, x, lam, method="clarabel")
        d = y - np.asarray(cl.value)
        assert np.sqrt(X.inner(d, d)) <= 1e-8 * nx


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), n=st.integers(40, 400), lam=st.floats(0.05, 5.0),
       kinds=st.lists(st.integers(0, len(POOL) - 1), min_size=1, max_size=4, unique=True))
def test_per_entry_tables_equal_the_laws_resolvents(seed, n, lam, kinds):
    """Laws and metric groups interleaved entry by entry (more runs than resolvent_tables pays for):
    T(u), R, ‖R‖ from the per-entry tables equal the laws' own resolvents (the numpy path of the
    same inclusion) to rounding; the solves agree."""
    rng = np.random.default_rng(seed)
    laws = [POOL[kinds[int(k)]] for k in rng.integers(0, len(kinds), n)]
    e = -rng.uniform(0.1, 10.0, n - 1)
    rows = np.zeros(n)
    rows[:-1] += np.abs(e)
    rows[1:] += np.abs(e)
    d = rows + rng.uniform(0.1, 10.0, n)
    w, s = rng.uniform(0.1, 10.0, n), rng.uniform(0.5, 2.0, n)
    inc = BandedInclusion([d, e], laws, w, lam, scale=s, window=None)
    ref = BandedInclusion([d, e], laws, w, lam, scale=s, window=None)
    ref._pwl = None
    assert inc._pwl is not None
    u = rng.standard_normal(n) * rng.choice([0.01, 1.0, 10.0])
    bu = rng.standard_normal(n) * 3
    z, p, R, nR = inc._eval(u, bu)
    z0, p0, R0, n0 = ref._eval(u, bu)
    scale = 1.0 + np.abs(z0).max()
    assert np.allclose(z, z0, rtol=0, atol=1e-14 * scale)
    assert np.allclose(p, p0, rtol=0, atol=1e-13 * scale)
    assert nR == pytest.approx(n0, rel=1e-10, abs=1e-13 * scale)
    b = rng.standard_normal(n) * rng.choice([0.1, 1.0, 5.0])
    y, y0 = inc.solve(b).value, ref.solve(b).value
    assert np.max(np.abs(y - y0)) <= 1e-9 * (1.0 + np.max(np.abs(b) / d))


def test_interleaved_metrics_take_the_per_entry_tables():
    """The bench's case (one Coulomb law, random weights: the metric groups interleave) uses the
    compiled per-entry tables, not the laws' numpy resolvents."""
    X, D, B, laws, rng = random_problem(100, 4001, 0.5, 2.0, [1])
    br = BandedResolvent(D, B, 0.5)
    runs = br.inc._resolvent_runs(list(range(len(br.inc.groups))))
    assert runs is None                                # more than n/8 runs
    assert br.inc._pwl is not None and br.inc._pwl[8][0] >= 1      # one run, one table per entry


@settings(deadline=None, max_examples=30, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), n=st.integers(3, 300), lam=st.floats(0.05, 5.0),
       wide=st.booleans(), window=st.sampled_from(["auto", 4]),
       kinds=st.lists(st.integers(0, len(POOL) - 2), min_size=1, max_size=4, unique=True))
def test_random_twoblock_resolvent_against_independent_solves(seed, n, lam, wide, window, kinds):
    """The cold start's chain-first solve (``window`` 4: the chain method from n ≈ 80 on): the
    inclusion residual <= 1e-10, and the same solution as Newton without local passes and
    (Coulomb laws: a conic program) clarabel + polish."""
    X, D, B, laws, rng = random_problem(seed, n, 0.1 if wide else 0.5, 10.0 if wide else 2.0, kinds)
    x = 2.0 * rng.standard_normal(X.dim) * rng.choice([0.1, 1.0, 10.0])
    r = BandedResolvent(D, B, lam, window=window).solve(x)
    assert_independent_solves(X, D, B, laws, x, r.value, lam, max_iter=2000)


@settings(deadline=None, max_examples=10, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), n=st.integers(3, 40), lam=st.floats(0.05, 5.0),
       kinds=st.lists(st.integers(0, len(POOL) - 2), min_size=1, max_size=3, unique=True))
def test_random_twoblock_resolvent_is_firmly_nonexpansive(seed, n, lam, kinds):
    X, D, B, laws, rng = random_problem(seed, n, 0.1, 10.0, kinds)
    S = D + B
    assert S.resolve(2.0 * rng.standard_normal(X.dim), lam).method.startswith("banded")
    res = check_firmly_nonexpansive(S, lam, n=12, scale=3.0, rng=seed, tol=1e-9)
    assert res.passed, res


@settings(deadline=None, max_examples=30, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), n=st.integers(60, 400), lam=st.sampled_from([0.05, 0.5, 5.0, 20.0, 50.0]),
       kcap=st.sampled_from([1, 2, 16]),
       kinds=st.lists(st.integers(0, len(POOL) - 2), min_size=1, max_size=3, unique=True))
def test_large_steps_against_independent_solves(seed, n, lam, kcap, kinds):
    """Steps up to λ = 50 (the laws stick far more; the cold start's chain pass on the adaptive tube
    of ``kcap`` breakpoints, recentred once, then the box): the inclusion residual <= 1e-10, the
    solution of Newton without local passes and, for Coulomb laws at n <= 120, clarabel + polish.
    ``kcap`` 1 and 2 make the adaptive tube miss often: the fallback is exact too."""
    from monotone.solvers.banded import local

    X, D, B, laws, rng = random_problem(seed, n, 0.5, 2.0, kinds)
    x = 2.0 * rng.standard_normal(X.dim) * rng.choice([0.1, 1.0, 10.0])
    old = local.CHAIN_FIRST_KCAP
    local.CHAIN_FIRST_KCAP = kcap
    try:
        r = BandedResolvent(D, B, lam).solve(x)
    finally:
        local.CHAIN_FIRST_KCAP = old
    assert_independent_solves(X, D, B, laws, x, r.value, lam, max_iter=5000)


@pytest.mark.parametrize("lam", [5.0, 50.0])
def test_large_step_resolvent_is_firmly_nonexpansive(lam):
    for seed in range(3):
        X, D, B, laws, rng = random_problem(seed, 41, 0.5, 2.0, [0, 1, 3])
        S = D + B
        assert S.resolve(2.0 * rng.standard_normal(X.dim), lam).method.startswith("banded")
        res = check_firmly_nonexpansive(S, lam, n=12, scale=3.0, rng=seed, tol=1e-9)
        assert res.passed, res


@settings(deadline=None, max_examples=20, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), n=st.integers(3, 300), lam=st.sampled_from([0.05, 0.5, 5.0, 50.0]),
       noise=st.sampled_from([0.0, 1e-9, 1e-3]),
       kinds=st.lists(st.integers(0, len(POOL) - 1), min_size=1, max_size=4, unique=True))
def test_compiled_error_bound_is_never_below_the_laws_bound(seed, n, lam, noise, kinds):
    """The error bound's compiled pass (the laws' intervals read from the chain tables,
    kernels.bound_pass) is never below the same bound with the laws' own intervals (the
    numpy path), and above it only by its extra rounding term; both bound the true error."""
    from monotone.solvers.banded import certificate

    X, D, B, laws, rng = random_problem(seed, n, 0.5, 2.0, kinds)
    assume(not all(isinstance(l, Zero) for l in laws))   # all Zero: linear, refused by BandedResolvent
    br = BandedResolvent(D, B, lam)
    inc, el = br.inc, br.elimination
    x = 2.0 * rng.standard_normal(X.dim)
    b = el.rhs(x, lam)
    r = inc.solve(b)
    if inc._chain is None:
        return
    y = r.value + noise * rng.standard_normal(r.value.size)
    f = r.info["selection"]
    fast = certificate.error_bound(inc, b, y, f, None)
    chain, inc._chain = inc._chain, None
    try:
        slow = certificate.error_bound(inc, b, y, f, None)
    finally:
        inc._chain = chain
    assert fast >= slow * (1.0 - 1e-12)
    assert fast <= slow * 1.5 + 1e-14 * (1.0 + np.sqrt(np.sum(b * b / inc.w)))
    ref = BandedResolvent(D, B, lam, window=None, max_iter=5000).solve(x).value[el.I2]
    d = y - ref
    H0, H1 = inc._bands_y
    err = np.sqrt(d @ (H0 * d) + 2 * d[:-1] @ (H1 * d[1:])) if n > 3 else 0.0
    assert err <= fast * (1.0 + 1e-9) + 1e-12 * (1.0 + np.sqrt(np.sum(b * b / inc.w)))
