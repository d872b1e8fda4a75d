"""monotone.solvers.banded: the O(N) resolvent of banded two-block skew D + separable B (issue 13).

Every test checks mathematics independently of the solver: the inclusion with the laws'
``bounds`` (through ``B.image``), firm nonexpansiveness (monotone.checks), agreement with the
general path (clarabel / Douglas-Rachford + polish), the certificate ``tol``.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings, strategies as st

import monotone as mt
from monotone.solvers.banded import BandedInclusion, BandedResolvent, banded_resolvent
from monotone.solvers.banded.twoblock import banded_resolvent_reason
from monotone.checks import check_firmly_nonexpansive
from monotone.solvers import resolve_sum

from drill.model.friction import ArctanFriction, Stribeck

TANH = mt.MonotoneFunction(lambda v: 0.7 * np.tanh(v), lipschitz=0.7, name="0.7tanh")


def staggered(rng, m):
    """D = [[0, -W1⁻¹K], [W2⁻¹Kᵀ, 0]] with K (m x m+1) bidiagonal of random signs: skew in X."""
    w1, w2 = rng.uniform(0.2, 5.0, m), rng.uniform(0.2, 5.0, m + 1)
    a = rng.uniform(0.2, 4.0, m) * rng.choice([-1.0, 1.0], m)
    b = rng.uniform(0.2, 4.0, m) * rng.choice([-1.0, 1.0], m)
    K = sp.diags([a, b], [0, 1], shape=(m, m + 1))
    X1, X2 = mt.Space(w1, name="tau"), mt.Space(w2, name="v")
    X = mt.ProductSpace(X1, X2)
    M = sp.bmat([[None, -sp.diags(1 / w1) @ K], [sp.diags(1 / w2) @ K.T, None]]).tocsr()
    return X1, X2, X, mt.Linear(X, M)


def random_law(rng, kind, lam, s):
    if kind == "coulomb":
        return mt.Coulomb(rng.uniform(0.1, 1.0))
    if kind == "viscous":
        return mt.Coulomb(rng.uniform(0.1, 1.0), rng.uniform(0.05, 1.0))
    if kind == "cone":
        return mt.NormalCone(-rng.uniform(0.1, 2.0), rng.uniform(0.1, 2.0))
    if kind == "arctan":
        return ArctanFriction(rng.uniform(0.1, 1.0))
    if kind == "tanh":
        return TANH
    # Stribeck with γ = (mu_s - mu_k)/v_s; λ γ s <= 0.6 keeps H - λ W γ s positive definite (H ⪰ W)
    mu_s = rng.uniform(0.3, 1.0)
    mu_k = mu_s * rng.uniform(0.2, 0.9)
    gam = 0.6 / (lam * s)
    return Stribeck(mu_s, mu_k, max((mu_s - mu_k) / gam, 1e-3))


KINDS = ["coulomb", "viscous", "cone", "arctan", "tanh", "stribeck"]


def build(seed, m, lam, kinds):
    rng = np.random.default_rng(seed)
    X1, X2, X, D = staggered(rng, m)
    s = rng.uniform(0.5, 2.0, m + 1)
    laws = [random_law(rng, kinds[int(rng.integers(len(kinds)))], lam, s[i]) for i in range(m + 1)]
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, laws, scale=s))
    x = 3 * rng.standard_normal(X.dim)
    return X, D, B, x, laws


def inclusion_distance(D, B, x, y, lam):
    """dist((x - y)/λ - D y, B(y)), B(y) from the laws' bounds (B.image), relative to the scale."""
    v = (x - y) / lam - D.matrix @ y
    return B.image(y).distance(v) / (1.0 + np.max(np.abs(x)) / lam)


@settings(deadline=None, max_examples=30, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), m=st.integers(1, 25), lam=st.floats(0.05, 3.0),
       kinds=st.lists(st.sampled_from(KINDS), min_size=1, max_size=4, unique=True))
def test_banded_resolvent_inclusion_and_general_path(seed, m, lam, kinds):
    X, D, B, x, laws = build(seed, m, lam, kinds)
    S = D + B
    r = S.resolve(x, lam)
    assert r.method.startswith("banded"), r.method
    assert r.info["fallbacks"] == 0 and r.iterations <= 40
    y = r.value
    assert inclusion_distance(D, B, x, y, lam) <= 1e-10
    # the first block is eliminated exactly: y1 = x1 - λ (D y)_1
    assert np.allclose(y[:m], x[:m] - lam * (D.matrix @ y)[:m], rtol=0, atol=1e-12 * (1 + np.abs(x).max()))
    conic = all(isinstance(l, (mt.Coulomb, mt.NormalCone)) for l in laws)
    ref = resolve_sum(S, x, lam, method="clarabel" if conic else "splitting", tol=1e-12 if not conic else None,
                      max_iter=20000 if not conic else None)
    d = y - np.asarray(ref.value)
    assert np.sqrt(X.inner(d, d)) <= 1e-9 * (1 + np.sqrt(X.inner(x, x)))
    if conic:
        assert r.exact and r.tol <= 1e-11 * (1 + np.sqrt(X.inner(x, x)))


@settings(deadline=None, max_examples=15, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), m=st.integers(1, 12), lam=st.floats(0.05, 3.0),
       kinds=st.lists(st.sampled_from(KINDS[:5]), min_size=1, max_size=3, unique=True))
def test_banded_resolvent_is_firmly_nonexpansive(seed, m, lam, kinds):
    X, D, B, x, _ = build(seed, m, lam, kinds)
    S = D + B
    assert S.resolve(x, lam).method.startswith("banded")
    res = check_firmly_nonexpansive(S, lam, n=12, scale=3.0, rng=seed, tol=1e-9)
    assert res.passed, res


def test_certificate_bounds_the_error():
    X, D, B, x, _ = build(7, 30, 0.8, ["coulomb", "viscous", "arctan"])
    br = BandedResolvent(D, B, 0.8, tol=1e-6)                  # stop early: the bound must hold
    r = br.solve(x)
    exact = BandedResolvent(D, B, 0.8).solve(x).value
    d = r.value - exact
    assert np.sqrt(X.inner(d, d)) <= r.tol * (1 + 1e-9) + 1e-15


def test_warm_start_and_selection():
    X, D, B, x, _ = build(3, 40, 0.5, ["coulomb", "cone"])
    br = BandedResolvent(D, B, 0.5)
    r0 = br.solve(x)
    r1 = br.solve(x, y0=r0.value)
    assert r1.iterations == 0 and np.abs(r0.value - r1.value).max() <= 1e-13 * (1 + np.abs(x).max())
    f = r0.info["selection"]                                   # f ∈ B(y): x = y + λ D y + λ f
    assert np.abs(x - r0.value - 0.5 * (D.matrix @ r0.value) - 0.5 * f).max() <= 1e-12 * (1 + np.abs(x).max())
    assert B.image(r0.value).distance(f) <= 1e-12 * (1 + np.abs(f).max())


def test_dispatch_falls_back_when_structure_is_absent():
    rng = np.random.default_rng(1)
    X = mt.Space(rng.uniform(0.5, 2.0, 6))
    A = rng.standard_normal((6, 6))
    D = mt.Linear(X, np.diag(1 / X.weights) @ (A - A.T))      # skew, but no Zero block to eliminate
    B = mt.Nemytskii(X, mt.Coulomb(0.5))
    S = D + B
    assert banded_resolvent(S, D, B, 0.3) is None and "symmetric" in banded_resolvent_reason(S, D, B, 0.3)
    r = (D + B).resolve(rng.standard_normal(6), 0.3)
    assert not r.method.startswith("banded")


def test_too_large_step_for_stribeck_is_rejected():
    X1, X2, X, D = staggered(np.random.default_rng(0), 5)
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, Stribeck(1.0, 0.2, 0.01)))   # γ = 80
    with pytest.raises(ValueError, match="not positive definite"):
        BandedResolvent(D, B, 1.0)


def test_pentadiagonal_H_uses_the_banded_solver():
    rng = np.random.default_rng(5)
    n = 40
    w = rng.uniform(0.5, 2.0, n)
    R = sp.diags([rng.uniform(-1, 1, n - 2)], [2], shape=(n, n))
    H = (sp.diags(w + 5.0) + R + R.T).tocsr()
    laws = mt.Coulomb(0.7, 0.1)
    inc = BandedInclusion(H, laws, w, 0.9)
    b = 4 * rng.standard_normal(n)
    r = inc.solve(b)
    f = r.info["selection"]
    e = H @ r.value + 0.9 * w * f - b                           # = the residual the certificate bounds
    # tol bounds the error in the H-norm by the residual's dual norm: ‖e‖_{H⁻¹} <= tol
    Hd = H.toarray()
    assert np.sqrt(e @ np.linalg.solve(Hd, e)) <= r.tol * (1 + 1e-9) + 1e-14
    exact = BandedInclusion(H, laws, w, 0.9, tol=1e-15).solve(b).value
    dv = r.value - exact
    assert np.sqrt(dv @ Hd @ dv) <= r.tol * (1 + 1e-9) + 1e-14
    assert r.tol <= 1e-12 * np.sqrt(np.sum(b * b / w))
    lo, hi = laws.bounds(r.value)
    assert np.all(f >= lo - 1e-12) and np.all(f <= hi + 1e-12)


def test_bad_inputs():
    with pytest.raises(ValueError, match="weights"):
        BandedInclusion([np.ones(3)], mt.Coulomb(), [1.0, -1.0, 1.0], 1.0)
    with pytest.raises(ValueError, match="lam"):
        BandedInclusion([np.ones(3)], mt.Coulomb(), np.ones(3), 0.0)
    with pytest.raises(ValueError, match="bands"):
        BandedInclusion([np.ones(3), np.ones(3)], mt.Coulomb(), np.ones(3), 1.0)


def test_worst_step_of_the_distributed_coulomb_benchmark():
    """The step that took 287 Newton-window rounds (9.4 s): step 71 of the benchmark string
    (1e5 cells, Δt = 1e-3, v0 = cos 6πξ, Coulomb 0.2 at every node, Coulomb bit), built from
    the stepper's state after 70 steps.  The globalised method needs a bounded number of
    iterations (measured: 9 warm-started, 6 cold), and the inclusion holds with the bounds."""
    from drill.bench.harness import openloop_torque
    from drill.model.friction import Coulomb
    from drill.numerics.grid import StaggeredGrid
    from drill.model.drill_string import DrillString
    from drill.numerics.stepper import Stepper

    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1), distributed_friction=Coulomb(0.2),
                    initial_velocity=lambda x: np.cos(6 * np.pi * x), initial_bit_velocity=1.0)
    N, h = 100_000, 1e-3
    g = StaggeredGrid(m, N)
    stp = Stepper(g, scheme="euler")
    s = stp.initial_state(u0=openloop_torque(0.0))
    for k in range(1, 71):
        s = stp.step(s, k * h, openloop_torque(k * h))
    w = g.G_c / g.dxi
    mass = np.concatenate([g.rho_n * g.dual, [g.J / g.Gamma]])
    diag = mass.copy()
    diag[:-1] += h * h * w
    diag[1:] += h * h * w
    off = -h * h * w
    sig = g.G_c * s.x[:N]
    r = mass * s.v
    r[0] += h * sig[0]
    r[1:N] -= h * (sig[:-1] - sig[1:])
    r[N] -= h * sig[N - 1]
    r[0] -= h * openloop_torque(71 * h)
    W = np.concatenate([g.dual, [1.0 / g.Gamma]])
    laws = list(g.fd_laws) + [g.bit_friction]
    inc = BandedInclusion([diag, off], laws, W, h)
    for y0 in (s.v, None):
        res = inc.solve(r, y0=y0)
        assert res.iterations <= 15 and res.info["fallbacks"] == 0
        v, f = res.value, res.info["selection"]
        Hv = diag * v
        Hv[:-1] += off * v[1:]
        Hv[1:] += off * v[:-1]
        scale = np.abs(diag * v).max() + np.abs(r).max()             # rounding level of H v − r
        assert np.abs(Hv + h * W * f - r).max() <= 1e-14 * scale
        # the torques f_j = (r − Hv)_j/(hW_j) in the laws' images, to the rounding level of r − Hv
        # (64 ulps of scale, divided by hW_j = 1e-8: 1.4e-7 torque units; the torques are O(0.5))
        lo, hi = np.empty(N + 1), np.empty(N + 1)
        lo[:N], hi[:N] = Coulomb(0.2).bounds(v[:N])
        lo[N], hi[N] = g.bit_friction.bounds(v[N])
        slack = 64 * np.finfo(float).eps * scale / (h * W)
        for t in (f, (r - Hv) / (h * W)):
            assert np.all(t >= lo - slack) and np.all(t <= hi + slack)
        assert np.sum(v[:N] == 0.0) == 3        # the sticking set grows at this step (2 -> 3 nodes)


def test_a_fallback_is_counted_and_named(monkeypatch):
    import monotone.solvers.dispatch as dispatch

    X, D, B, x, _ = build(11, 20, 1.5, ["coulomb", "cone"])
    capped = BandedResolvent(D, B, 1.5, max_iter=1, tol=1e-15)
    monkeypatch.setattr(dispatch, "banded_resolvent", lambda own, D_, B_, lam: capped)
    r = dispatch.resolve_sum(D + B, x, 1.5)
    assert r.info["fallbacks"] == 1 and "fallback from the banded path" in r.method
    ref = BandedResolvent(D, B, 1.5).solve(x)
    assert ref.info["fallbacks"] == 0
    d = r.value - ref.value
    assert np.sqrt(X.inner(d, d)) <= 1e-9 * (1 + np.sqrt(X.inner(x, x)))


def test_step_where_a_cluster_of_thousands_of_nodes_sticks_at_once():
    """Step 83 of the benchmark string (1e5 cells): ~3200 nodes stick at once.  Without local
    passes the globalised method needed 111 O(N) iterations (heavy backtracking, ~25 nodes gained
    per iteration); with them (accepted only as records) a few global iterations and a few local
    rounds, and the same solution as without them."""
    from drill.bench.cases import openloop_torque
    from drill.model.drill_string import DrillString
    from drill.model.friction import Coulomb
    from drill.numerics.grid import StaggeredGrid
    from drill.numerics.stepper import Stepper

    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1), distributed_friction=Coulomb(0.2),
                    initial_velocity=lambda x: np.cos(6 * np.pi * x), initial_bit_velocity=1.0)
    N, h = 100_000, 1e-3
    g = StaggeredGrid(m, N)
    stp = Stepper(g, scheme="euler")
    loop = stp.compile(h)
    loop.reset(stp.initial_state(u0=openloop_torque(0.0)))
    for k in range(1, 83):
        loop.step(k * h, openloop_torque(k * h))
    F = stp.factor(h)
    v_old, tau = loop.velocities().copy(), loop.strains().copy()
    r, sig, d = np.empty(N + 1), np.empty(N), np.empty(N)
    F.rhs(1.0, tau, v_old, loop.traction, openloop_torque(83 * h), r, sig, d)
    W = np.concatenate([g.dual, [1.0 / g.Gamma]])
    laws = list(g.fd_laws) + [g.bit_friction]
    res = BandedInclusion([F.diag, F.off], laws, W, h).solve(r, y0=v_old)
    assert res.iterations <= 4 and 1 <= res.info["window_rounds"] <= 10 and res.info["fallbacks"] == 0
    v, f = res.value, res.info["selection"]
    assert np.sum(v[:N] == 0.0) > 3000
    Hv = F.H_matvec(v)
    scale = np.abs(F.diag * v).max() + np.abs(r).max()
    assert np.abs(Hv + h * W * f - r).max() <= 1e-14 * scale
    lo, hi = np.empty(N + 1), np.empty(N + 1)
    lo[:N], hi[:N] = Coulomb(0.2).bounds(v[:N])
    lo[N], hi[N] = g.bit_friction.bounds(v[N])
    slack = 64 * np.finfo(float).eps * scale / (h * W)
    assert np.all(f >= lo - slack) and np.all(f <= hi + slack)
    ref = BandedInclusion([F.diag, F.off], laws, W, h, window=None).solve(r, y0=v_old)
    assert ref.info["window_rounds"] == 0 and ref.iterations > 20
    assert np.max(np.abs(ref.value - v)) <= 1e-12


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), warm=st.booleans())
def test_local_passes_with_the_exact_chain_method_equal_plain_newton(seed, warm):
    """A long, weakly dominant M-matrix chain with Coulomb laws (with and without viscous part) and
    a relay: the local passes (windows of 12 entries, solved exactly by monotone.solvers.banded.chain) give the
    same solution as the method without local passes, and the inclusion holds."""
    from monotone.laws import Coulomb, Relay

    rng = np.random.default_rng(seed)
    n = 400
    e = -rng.uniform(0.5, 1.0, n - 1)
    rows = np.zeros(n)
    rows[:-1] += np.abs(e)
    rows[1:] += np.abs(e)
    d = rows + rng.uniform(1e-3, 1e-2, n)
    pool = [Coulomb(0.2), Coulomb(0.5, 0.1), Relay(-0.3, 0.4)]
    laws = [pool[k] for k in rng.integers(0, 3, n)]
    w = rng.uniform(0.5, 1.5, n)
    b = np.cumsum(rng.standard_normal(n)) * 0.05          # smooth: long sliding and sticking runs
    y0 = np.linalg.solve(np.diag(d) + np.diag(e, 1) + np.diag(e, -1), b) * rng.uniform(0.9, 1.1) if warm else None
    inc = BandedInclusion([d, e], laws, w, 0.05, window=12, rows=True, max_iter=400)
    assert inc._chain is not None
    res = inc.solve(b, y0=y0)
    ref = BandedInclusion([d, e], laws, w, 0.05, window=None, rows=True, max_iter=400).solve(b, y0=y0)
    scale = 1.0 + np.max(np.abs(b) / d)
    assert np.max(np.abs(res.value - ref.value)) <= 1e-9 * scale
    Hv = d * res.value
    Hv[:-1] += e * res.value[1:]
    Hv[1:] += e * res.value[:-1]
    assert np.abs(Hv + 0.05 * w * res.info["selection"] - b).max() <= 1e-12 * (np.abs(Hv).max() + np.abs(b).max())
    for j, law in enumerate(laws):
        lo, hi = law.bounds(res.value[j])
        f = res.info["selection"][j]
        assert lo - 1e-9 <= f <= hi + 1e-9


class _Staircase(mt.ScalarLaw):
    """F(u) = q u + h1 [u > c1] + h2 [u > c2]: two vertical pieces (a law with two sticking levels),
    the only kind whose table has more than one flat part of the resolvent."""

    def __init__(self, c1=-0.5, c2=0.8, h1=0.3, h2=0.6, q=0.4):
        self.c, self.h, self.q = (c1, c2), (h1, h2), q

    def pieces(self):
        (c1, c2), (h1, h2), q = self.c, self.h, self.q
        return [(0, 0.0, q, -np.inf, c1), (1, c1, 0.0, q * c1, q * c1 + h1), (0, h1, q, c1, c2),
                (1, c2, 0.0, q * c2 + h1, q * c2 + h1 + h2), (0, h1 + h2, q, c2, np.inf)]

    def _bounds(self, v):
        (c1, c2), (h1, h2), q = self.c, self.h, self.q
        v = np.asarray(v, float)
        lo = q * v + h1 * (v > c1) + h2 * (v > c2)
        return lo, q * v + h1 * (v >= c1) + h2 * (v >= c2)

    def _resolvent(self, x, lam):
        # p + lam F(p) ∋ x, case by case: on a sloped piece p = (x - lam·offset)/(1 + lam q), else a kink
        (c1, c2), (h1, h2), q = self.c, self.h, self.q
        x = np.asarray(x, float)
        p = (x - lam * np.where(x > c2 + lam * (q * c2 + h1 + h2), h1 + h2,
                                np.where(x > c1 + lam * (q * c1 + h1), h1, 0.0))) / (1 + lam * q)
        p = np.where((x >= c1 + lam * q * c1) & (x <= c1 + lam * (q * c1 + h1)), c1, p)
        return np.where((x >= c2 + lam * (q * c2 + h1)) & (x <= c2 + lam * (q * c2 + h1 + h2)), c2, p)


@settings(deadline=None, max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), blocks=st.integers(1, 6))
def test_tabled_forward_backward_map_equals_the_laws_resolvents(seed, blocks):
    """With the laws in contiguous runs (one law object per run, the metric groups in runs), T(u), R, ‖R‖ and the slopes come from
    the laws' tables in one compiled pass (monotone.solvers.banded.kernels.pwl_eval); they equal the laws' own
    resolvents and slope hooks (the numpy path of the same inclusion) to rounding, and a solve gives
    the same solution and keeps the sticking entries exactly on their kinks."""
    from monotone.laws import Coulomb, DeadZone, Relay, Saturation, Zero

    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 300))
    pool = [Coulomb(0.3), Coulomb(0.5, 0.2), DeadZone(0.4, 1.5), Saturation(0.7, 2.0), Relay(-0.5, 0.8), Zero(),
            _Staircase()]
    cuts = np.sort(rng.choice(np.arange(1, n), size=min(blocks - 1, n - 1), replace=False)) if n > 1 else []
    laws = []
    for lo, hi in zip([0, *cuts], [*cuts, n]):
        laws += [pool[int(rng.integers(len(pool)))]] * int(hi - lo)
    e = -rng.uniform(0.1, 1.0) * (1.0 + 0.3 * np.sin(np.arange(n - 1) / 40.0))   # smooth coefficients:
    rows = np.zeros(n)                                                           # the metric groups
    rows[:-1] += np.abs(e)                                                       # (law, log2 μ) in runs
    rows[1:] += np.abs(e)
    d = rows + rng.uniform(1e-3, 1.0)
    w, s = np.full(n, rng.uniform(0.5, 2.0)), np.full(n, rng.uniform(0.5, 2.0))
    inc = BandedInclusion([d, e], laws, w, float(rng.uniform(0.05, 2.0)), scale=s, window=None)
    ref = BandedInclusion([d, e], laws, w, inc.lam, scale=s, window=None)
    ref._pwl = None
    assert inc._pwl is not None
    u = rng.standard_normal(n) * rng.choice([0.01, 1.0, 10.0])
    bu = rng.standard_normal(n) * 3
    if rng.uniform() < 0.5:                            # u on the kinks: T(u) on the flat parts
        kinks = np.concatenate([inc._pwl[2], [0.0]])
        u = kinks[rng.integers(0, kinks.size, n)] + rng.standard_normal(n) * 1e-3
        bu = inc._Ht[0] * u + np.concatenate([[0.0], inc._Ht[1] * u[:-1]]) + np.concatenate([inc._Ht[1] * u[1:], [0.0]])
    z, p, R, nR = inc._eval(u, bu)
    z0, p0, R0, n0 = ref._eval(u, bu)
    scale = 1.0 + np.abs(z0).max()
    assert np.allclose(z, z0, rtol=0, atol=1e-14 * scale)
    assert np.allclose(p, p0, rtol=0, atol=1e-13 * scale)
    assert nR == pytest.approx(n0, rel=1e-10, abs=1e-13 * scale)
    # the slopes against central differences of the laws' resolvents (exact on a piece), away from kinks
    hz = 1e-4 * (1.0 + np.abs(z0))
    Pref = np.empty(n)
    for sel, res, _, mu, _ in inc.groups:
        Pref[sel] = (res(z0[sel] + hz[sel], mu) - res(z0[sel] - hz[sel], mu)) / (2 * hz[sel])
    edges = np.concatenate([inc._pwl[3], inc._pwl[4]])
    away = np.min(np.abs(z0[:, None] - edges[None, :]), axis=1) > 10 * hz
    assert np.allclose(inc._slopes(z0, p0)[away], Pref[away], rtol=0, atol=1e-9)
    b = rng.standard_normal(n) * rng.choice([0.1, 1.0, 5.0])
    y, y0 = inc.solve(b).value, ref.solve(b).value
    assert np.max(np.abs(y - y0)) <= 1e-9 * (1.0 + np.max(np.abs(b) / d))
    # sticking entries of Coulomb / relay runs: exactly on the kink 0
    for j, law in enumerate(laws):
        if isinstance(law, (Coulomb, Relay, _Staircase)):
            kinks = [0.0] if not isinstance(law, _Staircase) else list(law.c)
            if s[j] * y0[j] in kinks:
                assert s[j] * y[j] in kinks or abs(y[j] - y0[j]) <= 1e-12


def test_read_only_and_broadcast_inputs_are_accepted():
    """The compiled passes are typed for writeable C-contiguous vectors; a read-only b or y0 (a frozen
    array, a broadcast view) is copied, not refused, and gives the same solution."""
    n = 60
    inc = BandedInclusion([np.full(n, 3.0), np.full(n - 1, -1.0)], mt.Coulomb(0.2), np.ones(n), 0.1)
    b = np.linspace(-1.0, 1.0, n)
    ref = inc.solve(b, y0=np.zeros(n)).value
    b_ro, y0_ro = b.copy(), np.zeros(n)
    b_ro.flags.writeable = y0_ro.flags.writeable = False
    assert np.array_equal(inc.solve(b_ro, y0=y0_ro).value, ref)
    assert np.array_equal(inc.solve(np.broadcast_to(0.5, (n,))).value, inc.solve(np.full(n, 0.5)).value)


@settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), n=st.integers(2, 120), bands=st.integers(2, 3), rows=st.booleans())
def test_far_factor_bounds_the_stopping_quantity(seed, n, bands, rows):
    """The skip of the first certificate rests on crit >= c·‖R‖ for every u (BandedInclusion._far_factor):
    checked at random points of random SPD banded problems, in both stopping tests; and a solve with
    the skip equals one without it."""
    rng = np.random.default_rng(seed)
    offs = [-rng.uniform(0.1, 1.0, n - k) for k in range(1, bands)]
    rs = np.zeros(n)
    for k, e in enumerate(offs, start=1):
        rs[:-k] += np.abs(e)
        rs[k:] += np.abs(e)
    d = rs + rng.uniform(1e-3, 1.0, n)
    laws = [mt.Coulomb(rng.uniform(0.1, 1.0)) if rng.uniform() < 0.7 else mt.Coulomb(0.3, 0.5) for _ in range(n)]
    w, s = rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n)
    inc = BandedInclusion([d, *offs], laws, w, float(rng.uniform(0.05, 2.0)), scale=s, rows=rows, window=None)
    assert inc._far > 0
    for _ in range(5):
        u = rng.standard_normal(n) * rng.choice([1e-3, 1.0, 1e3])
        bu = rng.standard_normal(n)
        z, p, R, nR = inc._eval(u, bu)
        _, _, crit = inc._grad(R)
        assert crit >= inc._far * nR * (1 - 1e-12)
    b = rng.standard_normal(n) * 3
    ref = BandedInclusion([d, *offs], laws, w, inc.lam, scale=s, rows=rows, window=None)
    ref._far = 0.0
    assert np.max(np.abs(inc.solve(b).value - ref.solve(b).value)) <= 1e-9 * (1 + np.max(np.abs(b) / d))
