"""Solver-based resolvents (monotone/solvers/dispatch.py): clarabel proximal problems, the two-block
elimination for skew D + B, Douglas-Rachford splitting and the active-set polish.

Reference values are independent of the path tested: closed forms of the scalar laws
(soft thresholding, projections, scalar roots), the inclusion (x - y)/lam - D y ∈ B(y) checked
with ``B.image``, and the other solver path.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import monotone as mt
from monotone.solvers import ConicResolvent, SplittingResolvent, prox_clarabel, resolve_sum, two_block_structure

RNG = np.random.default_rng(20261212)


def wnorm(X, v):
    return float(np.sqrt(np.sum(X.weights * v * v)))


# -------------------------------------------------------------------------------------------
# 1. clarabel proximal problems against closed forms
# -------------------------------------------------------------------------------------------
LAWS = {
    "coulomb": lambda r: mt.Coulomb(level=r.uniform(0.1, 1.0), viscous=r.uniform(0.0, 1.0)),
    "coulomb_dry": lambda r: mt.Coulomb(level=r.uniform(0.1, 1.0)),
    "normal_cone": lambda r: mt.NormalCone(-r.uniform(0.1, 1.0), r.uniform(0.1, 1.0)),
    "normal_cone_halfline": lambda r: mt.NormalCone(r.uniform(-0.5, 0.5), np.inf),
    "normal_cone_point": lambda r: mt.NormalCone(0.25, 0.25),
    "dead_zone": lambda r: mt.DeadZone(r.uniform(0.0, 0.6), r.uniform(0.5, 3.0)),
    "saturation": lambda r: mt.Saturation(r.uniform(0.2, 1.0), r.uniform(0.5, 3.0)),
    "relay": lambda r: mt.Relay(-r.uniform(0.0, 1.0), r.uniform(0.0, 1.0)),
    "relay_half": lambda r: mt.Relay(-r.uniform(0.0, 1.0), np.inf),
    "funnel_barrier": lambda r: mt.FunnelBarrier(r.uniform(0.2, 3.0)),
    "zero": lambda r: mt.Zero(),
}


@pytest.mark.parametrize("name", sorted(LAWS))
@pytest.mark.parametrize("lam", [0.05, 1.0, 7.0])
def test_prox_clarabel_matches_closed_form_on_weighted_nemytskii(name, lam):
    n = 40
    X = mt.Space(RNG.uniform(0.2, 5.0, n))
    scale = RNG.uniform(0.3, 3.0, n)
    laws = [LAWS[name](RNG) for _ in range(n)]
    B = mt.Nemytskii(X, laws, scale=scale)
    for _ in range(3):
        x = 2.0 * RNG.standard_normal(n)
        res = prox_clarabel(B, x, lam)
        y_exact = B.resolve(x, lam).value
        assert not res.exact and res.info["status"] == "Solved"
        # the reported tol is an error bound in the norm of X
        assert wnorm(X, res.value - y_exact) <= res.tol + 1e-12
        if name != "funnel_barrier":  # exp cones: clarabel runs at 1e-8 and is polished by Newton
            assert np.max(np.abs(res.value - y_exact)) <= 1e-7
        pol = prox_clarabel(B, x, lam, polish=True)
        assert np.max(np.abs(pol.value - y_exact)) <= 1e-7
        assert wnorm(X, pol.value - y_exact) <= pol.tol + 1e-12
        assert pol.exact == (name != "funnel_barrier")


def test_prox_clarabel_error_bound_holds_at_degenerate_points():
    # x exactly at the soft-thresholding kink |x| = lam*level: strict complementarity fails and an
    # interior-point method converges slowly; the reported bound sqrt(2 gap) must still hold
    lam, a = 0.5, 1.0
    x = np.array([lam * a, -lam * a, 0.0, 2.0, lam * a * (1 + 1e-9)])
    res = prox_clarabel(mt.Coulomb(level=a), x, lam)
    exact = np.sign(x) * np.maximum(np.abs(x) - lam * a, 0.0)
    assert np.linalg.norm(res.value - exact) <= res.tol
    assert res.tol < 1e-5


def test_prox_clarabel_scalar_law_acceptance_value():
    res = prox_clarabel(mt.Coulomb(level=1.0), 3.0, 0.5)
    assert isinstance(res.value, float)
    assert abs(res.value - 2.5) <= 1e-9
    # the operators' own method switch reaches the same solver
    assert abs(mt.Coulomb(level=1.0).resolve(3.0, 0.5, method="clarabel").value - 2.5) <= 1e-9


def test_prox_clarabel_product_and_translate_on_weighted_product_space():
    X1, X2, X3 = mt.Space(RNG.uniform(0.5, 2, 7)), mt.Space(RNG.uniform(0.5, 2, 9)), mt.Space([3.0])
    B = mt.Product(
        mt.Nemytskii(X1, [mt.Coulomb(0.4, 0.3)] * 7, scale=RNG.uniform(0.5, 2, 7)),
        mt.Nemytskii(X2, [mt.Saturation(0.5, 2.0) if i % 2 else mt.DeadZone(0.2, 1.5) for i in range(9)]),
        mt.Nemytskii(X3, [mt.FunnelBarrier(1.3)], scale=[0.7]),
    )
    f = RNG.standard_normal(B.dim)
    T = mt.Translate(B, f)
    for lam in (0.3, 2.0):
        x = 2 * RNG.standard_normal(B.dim)
        for op in (B, T):
            exact = op.resolve(x, lam).value
            raw = prox_clarabel(op, x, lam)  # exp cone present: clarabel at 1e-8
            assert wnorm(op.space, raw.value - exact) <= raw.tol + 1e-12
            res = prox_clarabel(op, x, lam, polish=True)
            assert np.max(np.abs(res.value - exact)) <= 1e-7
            assert wnorm(op.space, res.value - exact) <= res.tol + 1e-12
    B2 = mt.Product(*B.factors[:2])  # without the barrier: QP/SOCP at 1e-12, no polish needed
    x = 2 * RNG.standard_normal(B2.dim)
    assert np.max(np.abs(prox_clarabel(B2, x, 0.9).value - B2.resolve(x, 0.9).value)) <= 1e-7


def test_prox_clarabel_is_built_once_and_resolved_with_new_data():
    X = mt.Space(RNG.uniform(0.5, 2, 30))
    B = mt.Nemytskii(X, mt.Coulomb(0.5, 0.1), scale=2.0)
    solver = ConicResolvent(B, 0.7)
    for _ in range(4):  # the same solver object, only q updated
        x = RNG.standard_normal(30)
        assert np.max(np.abs(solver.solve(x).value - B.resolve(x, 0.7).value)) <= 1e-7


def test_monotone_function_has_no_conic_form():
    B = mt.Nemytskii(mt.Space(3), mt.MonotoneFunction(np.arctan))
    with pytest.raises(ValueError, match="MonotoneFunction"):
        prox_clarabel(B, np.zeros(3), 1.0)


@pytest.mark.parametrize("lam", [0.0, -1.0, np.nan, np.inf])
def test_bad_lambda_raises(lam):
    X = mt.Space(3)
    B = mt.Nemytskii(X, mt.Coulomb(1.0))
    D = mt.Linear(X, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="lam"):
        prox_clarabel(B, np.ones(3), lam)
    with pytest.raises(ValueError, match="lam"):
        resolve_sum(D + B, np.ones(3), lam)
    with pytest.raises(ValueError, match="lam"):
        SplittingResolvent(D, B, lam)


def test_bad_vector_raises():
    B = mt.Nemytskii(mt.Space(3), mt.Coulomb(1.0))
    with pytest.raises(ValueError, match="x"):
        prox_clarabel(B, np.ones(4), 1.0)
    with pytest.raises(ValueError, match="finite"):
        prox_clarabel(B, np.array([1.0, np.nan, 0.0]), 1.0)


def test_failing_clarabel_solve_raises_with_status():
    B = mt.Nemytskii(mt.Space(RNG.uniform(0.5, 2, 20)), mt.Coulomb(0.5))
    with pytest.raises(RuntimeError, match="MaxIterations"):
        prox_clarabel(B, RNG.standard_normal(20), 1.0, max_iter=1)


# -------------------------------------------------------------------------------------------
# 2. D + B: two-block elimination, splitting, polish
# -------------------------------------------------------------------------------------------
def skew_two_block(m, n, rng, density=0.3):
    """D = [[0, -W1^{-1} C], [W2^{-1} C^T, 0]]: skew in the weighted product space."""
    w1, w2 = rng.uniform(0.3, 3.0, m), rng.uniform(0.3, 3.0, n)
    X1, X2 = mt.Space(w1, name="X1"), mt.Space(w2, name="X2")
    X = mt.ProductSpace(X1, X2)
    C = sp.random(m, n, density=density, random_state=np.random.RandomState(int(rng.integers(1 << 30)))) * 3.0
    M = sp.bmat([[None, -sp.diags(1 / w1) @ C], [sp.diags(1 / w2) @ C.T, None]]).tocsr()
    return X1, X2, X, mt.Linear(X, M)


def coulomb_sum(rng, m=12, n=15):
    X1, X2, X, D = skew_two_block(m, n, rng)
    laws = [mt.Coulomb(rng.uniform(0.2, 1.0), rng.uniform(0.0, 0.5)) for _ in range(n)]
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, laws, scale=rng.uniform(0.5, 2.0, n)))
    return X, D, B


def inclusion_distance(D, B, x, y, lam):
    """dist((x - y)/lam - D y, B(y)) computed with B.image (independent of the solver)."""
    v = (x - y) / lam - D.matrix @ y
    return B.image(y).distance(v)


def test_skew_fixture_is_skew():
    _, D, _ = coulomb_sum(RNG)
    assert D.is_skew(1e-13)


@pytest.mark.parametrize("lam", [0.1, 1.0, 5.0])
def test_two_block_clarabel_matches_splitting_and_inclusion(lam):
    X, D, B = coulomb_sum(RNG)
    S = D + B
    assert two_block_structure(D, B, lam).I1.size == 12
    for _ in range(2):
        x = 2 * RNG.standard_normal(X.dim)
        rc = resolve_sum(S, x, lam, method="clarabel", polish=False)
        rs = resolve_sum(S, x, lam, method="splitting", polish=False)
        assert rc.method == "clarabel two-block" and not rc.exact
        assert not rs.exact
        assert np.max(np.abs(rc.value - rs.value)) <= 1e-7
        # polished result: exact to rounding, satisfies the inclusion checked by B.image
        rp = resolve_sum(S, x, lam, method="clarabel")
        assert rp.exact
        assert inclusion_distance(D, B, x, rp.value, lam) <= 1e-9
        assert np.max(np.abs(rc.value - rp.value)) <= 1e-7
        assert wnorm(X, rc.value - rp.value) <= rc.tol + 1e-12
        assert wnorm(X, rs.value - rp.value) <= rs.tol + 1e-12


def test_polish_gives_exact_sticking():
    # large Coulomb levels: many entries stick; the polished resolvent has exact zeros there
    X1, X2, X, D = skew_two_block(10, 12, RNG)
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, mt.Coulomb(3.0)))
    x = RNG.standard_normal(X.dim)
    r = resolve_sum(D + B, x, 0.5)
    y2 = r.value[10:]
    assert r.exact and np.sum(y2 == 0.0) >= 6
    assert inclusion_distance(D, B, x, r.value, 0.5) <= 1e-9


def drill_like(N, rng=None, level=0.4, viscous=0.1, bit=(0.5, 0.1)):
    """Staggered-grid torsional wave (tau cells | L nodes | L_b), variable rho, G; D skew in X."""
    rng = np.random.default_rng(0) if rng is None else rng
    ell = 1.0
    xi = np.linspace(0.0, ell, N + 1)
    dxi = np.diff(xi)
    G = rng.uniform(0.5, 2.0, N)
    rho_nodes = rng.uniform(0.5, 2.0, N + 1)
    Delta = np.empty(N)
    Delta[0] = dxi[0] / 2
    Delta[1:] = (dxi[:-1] + dxi[1:]) / 2
    rho = rho_nodes[:N]
    J, Gam = 0.7, 1.3
    # generator A (x' = A x): tau_c' = (v_{c+1} - v_c)/dxi_c, L_j' = (s_j - s_{j-1})/Delta_j, L_b' = -Gam s_{N-1}
    Vmap = sp.bmat([[sp.diags(1 / rho), None], [None, sp.csr_matrix([[1 / J]])]]).tocsr()  # (L, L_b) -> v
    Dv = sp.diags([-np.ones(N), np.ones(N)], [0, 1], shape=(N, N + 1))
    A_tau = sp.diags(1 / dxi) @ Dv @ Vmap
    Ds = sp.diags([np.ones(N), -np.ones(N - 1)], [0, -1], shape=(N, N))
    A_L = sp.diags(1 / Delta) @ Ds @ sp.diags(G)
    A_b = sp.csr_matrix(([-Gam * G[-1]], ([0], [N - 1])), shape=(1, N))
    A = sp.bmat([[None, A_tau], [sp.vstack([A_L, A_b]), None]]).tocsr()
    T = mt.Space(G * dxi, name="tau")
    L = mt.Space(Delta / rho, name="L")
    Lb = mt.Space([1.0 / (J * Gam)], name="L_b")
    X = mt.ProductSpace(T, L, Lb)
    D = mt.Linear(X, -A)
    B = mt.Product(mt.Zero(T), mt.Nemytskii(L, mt.Coulomb(level, viscous), scale=1 / rho),
                   mt.Nemytskii(Lb, [mt.Coulomb(*bit)], scale=[1 / J]))
    return X, D, B


def test_drill_like_three_block_case():
    X, D, B = drill_like(40)
    assert D.is_skew(1e-12)
    lam = 0.02
    S = D + B
    for _ in range(2):
        x = RNG.standard_normal(X.dim)
        rc = S.resolve(x, lam, method="clarabel")   # the call of drill/stepper
        assert rc.exact and "two-block" in rc.method
        assert inclusion_distance(D, B, x, rc.value, lam) <= 1e-9
        ru = resolve_sum(S, x, lam, method="clarabel", polish=False)
        rs = resolve_sum(S, x, lam, method="splitting")
        assert np.max(np.abs(ru.value - rc.value)) <= 1e-7
        assert np.max(np.abs(rs.value - rc.value)) <= 1e-10


def test_energy_dissipation_of_the_implicit_step():
    # one implicit Euler step x1 = J_h x0 with D skew and B(0) ∋ 0 dissipates energy:
    # ||x1||^2 - ||x0||^2 = -2h <x1, D x1 + b> - ||x1 - x0||^2 <= -2h <x1, b>, b ∈ B(x1)
    X, D, B = drill_like(30)
    h = 0.05
    x0 = RNG.standard_normal(X.dim)
    x1 = (D + B).resolve(x0, h, method="clarabel").value
    b = (x0 - x1) / h - D.matrix @ x1
    e0, e1 = X.inner(x0, x0), X.inner(x1, x1)
    assert e1 < e0
    assert abs((e1 - e0) - (-2 * h * X.inner(x1, b) - X.inner(x1 - x0, x1 - x0))) <= 1e-10 * e0
    assert X.inner(x1, b) >= -1e-12


def test_no_two_block_form_uses_the_gap_form():
    # a Zero block with D[I1, I1] != 0 (monotone, not skew, not two-block): no elimination; the
    # Fenchel-gap program of the monotone VI is solved instead and agrees with the splitting
    X1, X2, X, D0 = skew_two_block(6, 8, RNG)
    M = D0.matrix.tolil()
    for i in range(6):
        M[i, i] = 0.5
    D = mt.Linear(X, M.tocsr())
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, mt.Coulomb(0.5)))
    with pytest.raises(ValueError, match="two-block"):
        two_block_structure(D, B)
    x = RNG.standard_normal(X.dim)
    with pytest.raises(ValueError, match="two-block"):
        ConicResolvent(B, 1.0, D, form="two-block")
    rc = resolve_sum(D + B, x, 1.0, method="clarabel", polish=False)
    rs = resolve_sum(D + B, x, 1.0, method="splitting", polish=False)
    assert rc.method == "clarabel gap (monotone VI)"
    assert np.max(np.abs(rc.value - rs.value)) <= 1e-7
    r = resolve_sum(D + B, x, 1.0)
    assert r.exact
    assert inclusion_distance(D, B, x, r.value, 1.0) <= 1e-9
    assert wnorm(X, rc.value - r.value) <= rc.tol + 1e-12
    assert wnorm(X, rs.value - r.value) <= rs.tol + 1e-12


@pytest.mark.parametrize("lam", [0.8, 100.0])
def test_general_skew_D_without_zero_block(lam):
    # D skew on all coordinates: no elimination possible; gap form and splitting agree, and at
    # lam = 100 (lam ||D|| ~ 1e3) Douglas-Rachford stalls while the gap form still solves
    n = 20
    X = mt.Space(RNG.uniform(0.5, 2.0, n))
    C = RNG.standard_normal((n, n))
    M = np.diag(1 / X.weights) @ (C - C.T)
    D = mt.Linear(X, M)
    B = mt.Nemytskii(X, [mt.Coulomb(0.3, 0.2) if i % 3 else mt.NormalCone(-0.4, 0.4) for i in range(n)],
                     scale=RNG.uniform(0.5, 2.0, n))
    x = 2 * RNG.standard_normal(n)
    r = resolve_sum(D + B, x, lam)
    assert r.method.startswith("clarabel gap" if lam > 10 else "splitting") and r.exact
    assert inclusion_distance(D, B, x, r.value, lam) <= 1e-9
    rc = resolve_sum(D + B, x, lam, method="clarabel", polish=False)
    assert wnorm(X, rc.value - r.value) <= rc.tol + 1e-12
    assert np.max(np.abs(rc.value - r.value)) <= 1e-7
    if lam < 10:
        ru = resolve_sum(D + B, x, lam, method="splitting", polish=False)
        assert wnorm(X, ru.value - r.value) <= ru.tol + 1e-12
    else:
        with pytest.raises(RuntimeError, match="did not converge"):
            SplittingResolvent(D, B, lam, max_iter=300).solve(x)


def test_gap_form_for_all_polyhedral_laws():
    n = 12
    X = mt.Space(RNG.uniform(0.5, 2.0, n))
    C = RNG.standard_normal((n, n))
    D = mt.Linear(X, np.diag(1 / X.weights) @ (C - C.T) + 0.1 * np.eye(n))  # monotone, not skew
    for name in ("coulomb", "coulomb_dry", "normal_cone", "dead_zone", "saturation", "relay", "zero"):
        B = mt.Nemytskii(X, [LAWS[name](RNG) for _ in range(n)], scale=RNG.uniform(0.5, 2.0, n))
        x = 2 * RNG.standard_normal(n)
        rc = resolve_sum(D + B, x, 0.9, method="clarabel", polish=False)
        rs = resolve_sum(D + B, x, 0.9, method="splitting", polish=False)
        assert np.max(np.abs(rc.value - rs.value)) <= 1e-7, name
        assert inclusion_distance(D, B, x, resolve_sum(D + B, x, 0.9).value, 0.9) <= 1e-9, name


def test_symmetric_D_uses_clarabel_without_elimination():
    n = 15
    X = mt.Space(RNG.uniform(0.5, 2.0, n))
    C = RNG.standard_normal((n, n))
    M = np.diag(1 / X.weights) @ (C @ C.T) / n  # W M symmetric PSD
    D = mt.Linear(X, M)
    B = mt.Nemytskii(X, mt.DeadZone(0.3, 2.0))
    x = 2 * RNG.standard_normal(n)
    rc = resolve_sum(D + B, x, 0.6, method="clarabel", polish=False)
    rs = resolve_sum(D + B, x, 0.6, method="splitting", polish=False)
    assert rc.method == "clarabel symmetric"
    assert np.max(np.abs(rc.value - rs.value)) <= 1e-7
    rp = resolve_sum(D + B, x, 0.6)
    assert rp.exact and inclusion_distance(D, B, x, rp.value, 0.6) <= 1e-9


def test_translated_sum_and_funnel_barrier_block():
    # S = D + B + f with a non-polyhedral (exp-cone) law in B: clarabel and splitting agree
    X1, X2, X, D = skew_two_block(5, 6, RNG)
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, mt.FunnelBarrier(0.8)))
    f = 0.3 * RNG.standard_normal(X.dim)
    S = D + B + f
    x = RNG.standard_normal(X.dim)
    rc = S.resolve(x, 0.5, method="clarabel")
    rs = S.resolve(x, 0.5, method="splitting")
    assert not rc.exact and not rs.exact  # no polish for the barrier
    assert np.max(np.abs(rc.value - rs.value)) <= 1e-7
    y = rs.value
    v = (x - y) / 0.5 - D.matrix @ y - f
    assert B.image(y).distance(v) <= 1e-6
    assert np.all(np.abs(y[5:]) < 1)


def test_splitting_iteration_cap_raises():
    X, D, B = coulomb_sum(RNG)
    with pytest.raises(RuntimeError, match="did not converge"):
        SplittingResolvent(D, B, 1.0, max_iter=2, polish=False).solve(RNG.standard_normal(X.dim))


def test_clarabel_iteration_cap_raises_for_sum():
    X, D, B = coulomb_sum(RNG)
    with pytest.raises(RuntimeError, match="status"):
        resolve_sum(D + B, RNG.standard_normal(X.dim), 1.0, method="clarabel", max_iter=1)


def test_bad_method_raises():
    X, D, B = coulomb_sum(RNG)
    with pytest.raises(ValueError, match="method"):
        resolve_sum(D + B, np.zeros(X.dim), 1.0, method="newton")


# -------------------------------------------------------------------------------------------
# 3. operator axioms (hypothesis)
# -------------------------------------------------------------------------------------------
_X, _D, _B = coulomb_sum(np.random.default_rng(7), m=6, n=7)
_S = _D + _B
_vec = arrays(np.float64, _X.dim, elements=st.floats(-5, 5, allow_nan=False, allow_infinity=False))


@settings(deadline=None, max_examples=40)
@given(x=_vec, z=_vec, lam=st.floats(0.05, 5.0), method=st.sampled_from(["clarabel", "splitting"]))
def test_sum_resolvent_is_firmly_nonexpansive(x, z, lam, method):
    jx = _S.resolve(x, lam, method=method).value
    jz = _S.resolve(z, lam, method=method).value
    d = jx - jz
    assert _X.inner(d, d) <= _X.inner(d, x - z) + 1e-9 * (1 + _X.inner(x - z, x - z))


@settings(deadline=None, max_examples=30)
@given(x=_vec, lam=st.floats(0.05, 5.0))
def test_sum_resolvent_inclusion(x, lam):
    r = _S.resolve(x, lam)
    assert r.exact
    assert inclusion_distance(_D, _B, x, r.value, lam) <= 1e-9 * (1 + np.abs(x).max() / lam)


def test_two_block_with_gram_matrix_on_the_eliminated_block():
    # X1 with a full SPD Gram matrix (not diagonal), X2 diagonal; D skew in X
    m, n = 6, 8
    R = RNG.standard_normal((m, m))
    W1 = R @ R.T + m * np.eye(m)
    w2 = RNG.uniform(0.5, 2.0, n)
    X1, X2 = mt.Space(W1), mt.Space(w2)
    X = mt.ProductSpace(X1, X2)
    C = RNG.standard_normal((m, n))
    M = np.block([[np.zeros((m, m)), -np.linalg.solve(W1, C)], [np.diag(1 / w2) @ C.T, np.zeros((n, n))]])
    D = mt.Linear(X, M)
    assert D.is_skew(1e-12)
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, mt.Coulomb(0.6, 0.2)))
    x = 2 * RNG.standard_normal(m + n)
    rc = resolve_sum(D + B, x, 0.7, method="clarabel", polish=False)
    rs = resolve_sum(D + B, x, 0.7, method="splitting", polish=False)
    assert np.max(np.abs(rc.value - rs.value)) <= 1e-7
    rp = resolve_sum(D + B, x, 0.7)
    assert rp.exact and inclusion_distance(D, B, x, rp.value, 0.7) <= 1e-9
    d = rc.value - rp.value
    assert np.sqrt(X.inner(d, d)) <= rc.tol + 1e-12


def test_law_without_conic_form_in_a_sum_uses_splitting():
    X1, X2, X, D = skew_two_block(5, 7, RNG)
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, mt.MonotoneFunction(np.arctan)))
    x = 2 * RNG.standard_normal(X.dim)
    with pytest.raises(ValueError, match="MonotoneFunction"):
        resolve_sum(D + B, x, 0.5, method="clarabel")
    r = resolve_sum(D + B, x, 0.5)
    assert r.method.startswith("splitting") and not r.exact
    y = r.value
    v = (x - y) / 0.5 - D.matrix @ y
    # B is single-valued here: the inclusion residual is |v - arctan(y2)|, bounded via r.tol
    assert np.max(np.abs(v[5:] - np.arctan(y[5:]))) <= 1e-8
    assert np.max(np.abs(v[:5])) <= 1e-8


def test_cached_solvers_do_not_keep_operators_alive():
    import gc
    import weakref

    from monotone.solvers.conic import CONIC_CACHE
    from monotone.solvers.splitting import SPLIT_CACHE

    X1, X2, X, D = skew_two_block(3, 4, RNG)
    B = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, mt.Coulomb(0.5)))
    ref = weakref.ref(B)
    for method in ("clarabel", "splitting"):
        (D + B).resolve(np.ones(7), 0.3, method=method)
    assert B in CONIC_CACHE and B in SPLIT_CACHE
    del B
    gc.collect()
    assert ref() is None


def test_prox_clarabel_product_with_symmetric_linear_factor():
    # a symmetric monotone Linear factor (W M symmetric PSD) is the potential 1/2 <y, M y>_X
    X1, X2 = mt.Space(RNG.uniform(0.5, 2, 5)), mt.Space(RNG.uniform(0.5, 2, 6))
    C = RNG.standard_normal((5, 5))
    L = mt.Linear(X1, np.diag(1 / X1.weights) @ (C @ C.T))
    B = mt.Product(L, mt.Nemytskii(X2, mt.Coulomb(0.4, 0.1)))
    x = RNG.standard_normal(11)
    r = prox_clarabel(B, x, 0.6)
    assert np.max(np.abs(r.value - B.resolve(x, 0.6).value)) <= 1e-7
    skew = mt.Product(mt.Linear(X1, np.diag(1 / X1.weights) @ (C - C.T)), mt.Nemytskii(X2, mt.Coulomb(0.4)))
    with pytest.raises(ValueError, match="symmetric"):
        prox_clarabel(skew, x, 0.6)


def test_sum_with_several_nonlinear_terms_and_shift():
    # S = D + B1 + B2 + f: B = B1 + B2 (a composite rebuilt by S.nonlinear_part()), the potentials add
    X1, X2, X, D = skew_two_block(5, 6, RNG)
    B1 = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, mt.Coulomb(0.3)))
    B2 = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, mt.Coulomb(0.2, 0.5)))
    B12 = mt.Product(mt.Zero(X1), mt.Nemytskii(X2, mt.Coulomb(0.5, 0.5)))  # = B1 + B2, one law
    f = 0.2 * RNG.standard_normal(X.dim)
    S = D + B1 + B2 + f
    for _ in range(2):
        x = RNG.standard_normal(X.dim)
        ref = resolve_sum(D + B12 + f, x, 0.4, method="splitting").value
        for method in (None, "clarabel"):
            r = S.resolve(x, 0.4, method=method)
            assert np.max(np.abs(r.value - ref)) <= 1e-7
