"""The exact finite method of monotone.solvers.banded.chain: dynamic programming along a tridiagonal M-matrix with
piecewise-linear laws, against the inclusion itself and against the banded semismooth Newton."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from monotone.solvers.banded import BandedInclusion
from monotone.solvers.banded.chain import chain_box, chain_solve
from monotone.solvers.banded.tables import law_table, law_tables, node_tables
from monotone.laws import batch_laws, Coulomb, DeadZone, NormalCone, Relay, Saturation, Zero

LAWS = [Coulomb(0.3), Coulomb(0.5, 0.2), Coulomb(2.0), DeadZone(0.4, 1.5), Saturation(0.7, 2.0), Relay(-0.5, 0.8), Zero()]


def _tables(laws):
    groups = batch_laws(laws)
    return node_tables(groups, law_tables(groups), len(laws))[:6]


def _problem(n, seed):
    rng = np.random.default_rng(seed)
    e = -rng.uniform(0.05, 1.0, n - 1)
    rows = np.zeros(n)
    rows[:-1] += np.abs(e)
    rows[1:] += np.abs(e)
    d = rows + rng.uniform(1e-4, 0.5, n)           # weakly dominant: long-range coupling
    laws = [LAWS[k] for k in rng.integers(0, len(LAWS), n)]
    c = rng.uniform(0.01, 1.0, n)
    s = rng.uniform(0.5, 2.0, n)
    b = rng.standard_normal(n) * rng.choice([0.01, 0.3, 3.0])
    return d, e, b, c, s, laws


def _f0(laws):
    out = []
    for l in laws:
        lo, hi = l.bounds(0.0)
        out.append(min(max(0.0, lo), hi))
    return np.array(out)


def _inclusion_residual(d, e, b, c, s, laws, y):
    """max_j dist((b − H y)_j / c_j, F_j(s_j y_j)) · c_j / d_j (velocity units)."""
    r = b - d * y
    r[1:] -= e * y[:-1]
    r[:-1] -= e * y[1:]
    f = r / c
    worst = 0.0
    for j, l in enumerate(laws):
        lo, hi = l.bounds(s[j] * y[j])
        worst = max(worst, max(lo - f[j], f[j] - hi, 0.0) * c[j] / d[j])
    return worst


@settings(max_examples=80, deadline=None)
@given(n=st.integers(1, 60), seed=st.integers(0, 2**31 - 1))
def test_chain_solve_is_exact_and_equals_banded_newton(n, seed):
    d, e, b, c, s, laws = _problem(max(n, 2), seed)
    n = d.size
    node, off, tu, tlo, thi, tq = _tables(laws)
    Y = chain_box(d, e, b, c, _f0(laws))
    y = np.empty(n)
    status, kmax = chain_solve(d, e, b, c, s, node, off, tu, tlo, thi, tq, -Y, Y, y, 10**7)
    assert status == 0
    scale = 1.0 + np.max(np.abs(b) / d)
    assert _inclusion_residual(d, e, b, c, s, laws, y) <= 1e-10 * scale
    assert np.all(np.abs(y) <= Y)                                     # the comparison box holds
    ref = BandedInclusion([d, e], laws, c, 1.0, s, window=None, max_iter=500).solve(b).value
    assert np.max(np.abs(y - ref)) <= 1e-9 * scale


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_a_tube_that_misses_the_solution_is_not_certified(seed):
    """A box that excludes the solution somewhere gives status 1 (never a silent wrong answer); a
    tube around the solution gives it back exactly."""
    d, e, b, c, s, laws = _problem(40, seed)
    node, off, tu, tlo, thi, tq = _tables(laws)
    Y = chain_box(d, e, b, c, _f0(laws))
    y = np.empty(40)
    assert chain_solve(d, e, b, c, s, node, off, tu, tlo, thi, tq, -Y, Y, y, 10**7)[0] == 0
    y_star = y.copy()
    y2 = np.empty(40)
    st_, _ = chain_solve(d, e, b, c, s, node, off, tu, tlo, thi, tq, y_star - 1e-6, y_star + 1e-6, y2, 10**7)
    assert st_ == 0 and np.max(np.abs(y2 - y_star)) <= 1e-9 * (1 + np.max(np.abs(y_star)))
    j = int(np.argmax(np.abs(y_star)))
    lo, hi = y_star - 1e-6, y_star + 1e-6
    shift = 1e-3 * (1.0 + abs(y_star[j]))
    lo[j], hi[j] = y_star[j] + shift, y_star[j] + 2 * shift            # the solution is outside
    assert chain_solve(d, e, b, c, s, node, off, tu, tlo, thi, tq, lo, hi, y2, 10**7)[0] == 1


def test_positive_coupling_is_refused():
    d, e, b, c, s, laws = _problem(10, 1)
    e = -e
    node, off, tu, tlo, thi, tq = _tables(laws)
    y = np.empty(10)
    assert chain_solve(d, e, b, c, s, node, off, tu, tlo, thi, tq, -np.ones(10), np.ones(10), y, 10**7)[0] == 2


def test_law_tables_only_where_the_pieces_own_the_resolvent():
    class Armed(Coulomb):                     # a subclass that changes the resolvent
        def _resolvent(self, x, lam):
            return super()._resolvent(x, lam)

    assert law_table(Coulomb(0.5)) is not None
    assert law_table(Armed(0.5)) is None
    assert law_table(NormalCone(-1.0, 1.0)) is None                   # bounded domain
    u, flo, fhi, q = law_table(Coulomb(0.5, 0.2))
    assert list(u) == [0.0] and list(flo) == [-0.5] and list(fhi) == [0.5] and list(q) == [0.2, 0.2]


def test_the_stored_maps_are_bounded():
    """A memory bound smaller than the maps needs: status 3 (the caller falls back), not an
    allocation of unbounded size."""
    d, e, b, c, s, laws = _problem(200, 7)
    node, off, tu, tlo, thi, tq = _tables(laws)
    Y = chain_box(d, e, b, c, _f0(laws))
    y = np.empty(200)
    assert chain_solve(d, e, b, c, s, node, off, tu, tlo, thi, tq, -Y, Y, y, 50)[0] == 3
    assert chain_solve(d, e, b, c, s, node, off, tu, tlo, thi, tq, -Y, Y, y, 10**7)[0] == 0


@settings(max_examples=80, deadline=None)
@given(n=st.integers(2, 80), seed=st.integers(0, 2**31 - 1), kcap=st.integers(1, 8),
       centre=st.sampled_from(["zero", "solution", "noisy", "far"]))
def test_the_adaptive_tube_certifies_only_the_exact_solution(n, seed, kcap, centre):
    """The adaptive tube (``kcap`` breakpoints per map kept around a centre, the tube shrunk to
    them): status 0 only for the exact solution (the box's own, to rounding), whatever the centre;
    about the solution itself the tube always certifies; the box is left unchanged."""
    d, e, b, c, s, laws = _problem(n, seed)
    node, off, tu, tlo, thi, tq = _tables(laws)
    Y = chain_box(d, e, b, c, _f0(laws))
    y_star = np.empty(n)
    assert chain_solve(d, e, b, c, s, node, off, tu, tlo, thi, tq, -Y, Y, y_star, 10**7)[0] == 0
    rng = np.random.default_rng(seed)
    scale = 1.0 + np.max(np.abs(y_star))
    cen = {"zero": np.zeros(n), "solution": y_star.copy(),
           "noisy": y_star + 0.1 * scale * rng.standard_normal(n),
           "far": y_star + 10 * scale * rng.standard_normal(n)}[centre]
    lo, hi = -Y, Y.copy()
    lo0, hi0 = lo.copy(), hi.copy()
    y = np.empty(n)
    status, kmax = chain_solve(d, e, b, c, s, node, off, tu, tlo, thi, tq, lo, hi, y, 10**7, center=cen, kcap=kcap)
    assert np.array_equal(lo, lo0) and np.array_equal(hi, hi0)
    assert status in (0, 1) and kmax <= kcap + 1
    if status == 0:
        assert np.max(np.abs(y - y_star)) <= 1e-9 * scale
        assert _inclusion_residual(d, e, b, c, s, laws, y) <= 1e-10 * (1.0 + np.max(np.abs(b) / d))
    if centre == "solution" and kcap >= 2:
        assert status == 0
