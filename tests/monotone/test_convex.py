"""monotone.Subdifferential: A = ∂φ for φ written with cvxpy atoms, J_λ = prox_{λφ} by clarabel.

Verified against the closed forms: Coulomb = level·∂|·| (soft thresholding), the normal cone of an
interval (projection), Huber, the friction disc μ‖·‖₂ (block soft thresholding) and the norm of
the space itself (block soft thresholding in ‖·‖_W, for diagonal and full Gram matrices), on
random x, λ and weights.  Agreement is asserted to AGREE = 1e-7 (1 + ‖x‖_∞) for x at a distance
>= KINK (1 + ‖x‖_∞) from the kinks of the closed form (where strict complementarity holds):
clarabel runs with tolerances 1e-10 (monotone.operators.convex.DEFAULT_TOL); the worst error seen over
these ranges is ~2e-8.  AT a kink (and for exponential-cone atoms) the interior point method is
only sqrt(gap)-accurate: there the error is asserted against ``info["error_bound"]``
= sqrt(2 tol max(1, |objective|)), the strong-convexity bound (~1e-5).
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

cp = pytest.importorskip("cvxpy", reason="monotone.Subdifferential needs the optional extra 'convex' (cvxpy)")

import monotone as mt  # noqa: E402
from monotone.checks import check_firmly_nonexpansive  # noqa: E402
from monotone.operators.convex import DEFAULT_TOL  # noqa: E402
from monotone.operators import Subdifferential  # noqa: E402
from monotone.errors import ConvergenceError, SolverFailure  # noqa: E402

AGREE = 1e-7
KINK = 1e-3
SET = settings(max_examples=30, deadline=None)

logs = st.floats(-2.0, 2.0)
lams = st.floats(-4.0, 3.0).map(np.exp)


def vec(n, lo=-3.0, hi=4.0):
    """A random vector with entries of scale e^lo..e^hi (and signs)."""
    return st.tuples(st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n), st.floats(lo, hi)).map(
        lambda p: np.asarray(p[0]) * np.exp(p[1]))


def weights(n):
    return st.lists(logs, min_size=n, max_size=n).map(lambda a: np.exp(np.asarray(a)))


def soft(x, t):
    return np.sign(x) * np.maximum(np.abs(x) - t, 0.0)


def close(a, b, x):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) <= AGREE * (1.0 + np.max(np.abs(x)))


def off_kinks(x, *gaps):
    """assume: every |gap| (the distance of x to a kink of the closed form) is >= KINK (1 + |x|)."""
    assume(all(np.min(np.abs(np.atleast_1d(g))) >= KINK * (1.0 + np.max(np.abs(x))) for g in gaps))


# ----------------------------------------------------------------------------------------------
# closed forms
# ----------------------------------------------------------------------------------------------
@SET
@given(x=vec(3), lam=lams, w=weights(3), lev=weights(3))
def test_coulomb_is_soft_thresholding(x, lam, w, lev):
    """φ(v) = Σ level_i |v_i|: ∂_W φ = W⁻¹ level ∂|·|, J_λ x = soft(x, λ level / w)."""
    off_kinks(x, np.abs(x) - lam * lev / w)
    A = Subdifferential(lambda v: cp.sum(cp.multiply(lev, cp.abs(v))), w)
    r = A.resolve(x, lam)
    assert close(r.value, soft(x, lam * lev / w), x)
    assert not r.exact and r.tol == DEFAULT_TOL and r.method == "cvxpy/clarabel prox"
    assert r.info["status"] == "optimal" and r.iterations >= 1


@SET
@given(x=st.floats(-50.0, 50.0), lam=lams, lev=st.floats(0.0, 3.0))
def test_scalar_coulomb_matches_the_toolkit_law(x, lam, lev):
    off_kinks([x], abs(x) - lam * lev)
    A = Subdifferential(lambda v: lev * cp.abs(v))
    assert close(A.resolvent(x, lam), [mt.Coulomb(level=lev).resolvent(x, lam)], [x])


@SET
@given(x=vec(3), lam=lams, w=weights(3), lo=weights(3), hi=weights(3))
def test_normal_cone_of_an_interval_is_the_projection(x, lam, w, lo, hi):
    """φ = ι_[−lo, hi] (constraints only): J_λ = projection, for every λ and every weight."""
    off_kinks(x, x + lo, x - hi)
    A = Subdifferential(lambda v: (0, [-lo <= v, v <= hi]), w)
    assert close(A.resolvent(x, lam), np.clip(x, -lo, hi), x)
    assert not A.full_domain
    assert A.in_domain(np.clip(x, -lo, hi)) and not A.in_domain(hi + 1.0)
    y = float(np.clip(x[0], -lo[0], hi[0]))
    B = Subdifferential(lambda v: (0, [-lo[0] <= v, v <= hi[0]]))
    assert close(B.resolvent(x[0], lam), [mt.NormalCone(-lo[0], hi[0]).resolvent(x[0], lam)], x[:1]) and \
        close(B.resolvent(x[0], lam), [y], x[:1])


@SET
@given(x=vec(3), lam=lams, w=weights(3), M=st.floats(-2.0, 1.0).map(np.exp))
def test_huber_prox(x, lam, w, M):
    """cvxpy's huber(v, M) = v² (|v| ≤ M), 2M|v| − M² (else): J_λ x = w x/(w + 2λ) if
    |x| ≤ M (w + 2λ)/w, x − sign(x) 2λM/w otherwise."""
    off_kinks(x, np.abs(x) - M * (w + 2 * lam) / w)
    A = Subdifferential(lambda v: cp.sum(cp.huber(v, M)), w)
    inner = np.abs(x) <= M * (w + 2 * lam) / w
    exact = np.where(inner, w * x / (w + 2 * lam), x - np.sign(x) * 2 * lam * M / w)
    assert close(A.resolvent(x, lam), exact, x)
    assert A.full_domain and A.potential(x) == pytest.approx(float(np.sum(np.where(
        np.abs(x) <= M, x ** 2, 2 * M * np.abs(x) - M ** 2))), rel=1e-12)


@SET
@given(x=vec(2), lam=lams, w=logs.map(np.exp), mu=st.floats(0.0, 3.0))
def test_friction_disc_is_block_soft_thresholding(x, lam, w, mu):
    """φ(v) = μ‖v‖₂ on R² with W = w I: J_λ x = x max(0, 1 − λμ/(w‖x‖))."""
    nx = np.linalg.norm(x)
    off_kinks(x, nx - lam * mu / w)
    A = Subdifferential(lambda v: mu * cp.norm(v, 2), np.full(2, w))
    exact = x * max(0.0, 1.0 - lam * mu / (w * nx)) if nx > 0 else x
    assert close(A.resolvent(x, lam), exact, x)


@SET
@given(x=vec(3), lam=lams, w=weights(3), mu=st.floats(0.0, 3.0))
def test_anisotropic_norm_of_the_space(x, lam, w, mu):
    """φ(v) = μ‖v‖_W = μ sqrt(Σ w_i v_i²) (an anisotropic norm), prox in X = (R³, W):
    J_λ x = x max(0, 1 − λμ/‖x‖_W)."""
    nw = np.sqrt(np.sum(w * x * x))
    off_kinks(x, nw - lam * mu)
    A = Subdifferential(lambda v: mu * cp.norm(cp.multiply(np.sqrt(w), v), 2), w)
    exact = x * max(0.0, 1.0 - lam * mu / nw) if nw > 0 else x
    assert close(A.resolvent(x, lam), exact, x)


@SET
@given(x=vec(3), lam=lams, seed=st.integers(0, 2 ** 32 - 1), mu=st.floats(0.1, 3.0))
def test_full_gram_matrix(x, lam, seed, mu):
    """X with a full SPD Gram matrix W = L Lᵀ; φ(v) = μ‖Lᵀv‖₂ = μ‖v‖_W: the same closed form."""
    rng = np.random.default_rng(seed)
    B = rng.standard_normal((3, 3))
    W = B @ B.T + 0.5 * np.eye(3)
    L = np.linalg.cholesky(W)
    nw = np.sqrt(x @ W @ x)
    off_kinks(x, nw - lam * mu)
    A = Subdifferential(lambda v: mu * cp.norm(L.T @ v, 2), mt.Space(W))
    exact = x * max(0.0, 1.0 - lam * mu / nw) if nw > 0 else x
    assert close(A.resolvent(x, lam), exact, x)


# ----------------------------------------------------------------------------------------------
# properties without a closed form
# ----------------------------------------------------------------------------------------------
def _aniso(w):
    d = np.array([1.0, 3.0, 0.5])
    return Subdifferential(lambda v: cp.norm(cp.multiply(d, v), 1) + 0.5 * cp.norm(v, "inf")
                           + cp.sum(cp.huber(v[:2], 0.3)), w)


@settings(max_examples=10, deadline=None)
@given(lam=lams, w=weights(3), seed=st.integers(0, 2 ** 32 - 1))
def test_firmly_nonexpansive(lam, w, seed):
    """‖Jx − Jy‖²_W ≤ ⟨Jx − Jy, x − y⟩_W (Lemma 2.3), to the solver's accuracy."""
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((12, 3)) * 3.0
    r = check_firmly_nonexpansive(_aniso(w), lam, samples=X, tol=AGREE)
    assert r.passed, r


@settings(max_examples=10, deadline=None)
@given(x=vec(3), lam=lams, w=weights(3))
def test_resolvent_inclusion_by_the_fenchel_young_gap(x, lam, w):
    """(x − J_λx)/λ ∈ ∂_W φ(J_λx): the Fenchel-Young gap φ(y) + φ*(Wg) − ⟨g, y⟩_W vanishes there
    (computed by a second problem, independent of the prox), and not for a wrong g."""
    A = _aniso(w)
    y = A.resolvent(x, lam)
    g = (x - y) / lam
    assert A.fenchel_young_gap(y, g) <= AGREE * (1.0 + np.max(np.abs(x))) * (1.0 + np.max(np.abs(g)))
    assert A.fenchel_young_gap(y, g + 1e3) == np.inf        # Wg outside dom φ* (a bounded set here)


def test_fenchel_young_gap_detects_a_wrong_subgradient():
    """φ = μ‖·‖₂ on R², y ≠ 0: ∂φ(y) = {μy/‖y‖}; for g = ½μy/‖y‖ (‖g‖ <= μ, φ*(g) = 0) the gap
    is μ‖y‖ − ⟨g, y⟩ = ½μ‖y‖."""
    mu, y = 0.8, np.array([0.3, -0.4])
    A = Subdifferential(lambda v: mu * cp.norm(v, 2), 2)
    assert A.fenchel_young_gap(y, mu * y / 0.5) <= AGREE
    assert A.fenchel_young_gap(y, 0.5 * mu * y / 0.5) == pytest.approx(0.5 * mu * 0.5, abs=AGREE)
    assert A.fenchel_young_gap(y, 2.0 * mu * y / 0.5) == np.inf        # ‖g‖ > μ: outside dom φ*
    assert A.fenchel_young_gap(np.zeros(2), [0.5, 0.0]) <= AGREE      # ∂φ(0) = the disc of radius μ


def test_implicit_euler_on_the_friction_disc_stops_exactly():
    """x' ∈ −∂(μ‖·‖)(x) on R²: implicit Euler gives ‖x_k‖ = max(‖x0‖ − kμh, 0), direction kept
    (the resolvent is block soft thresholding), so the scheme stops at t = ‖x0‖/μ."""
    mu, x0 = 0.5, np.array([0.6, -0.8])
    A = Subdifferential(lambda v: mu * cp.norm(v, 2), 2)
    t = np.linspace(0.0, 3.0, 29)                 # hμ = 3/56: no step lands exactly on the kink ‖x‖ = hμ
    X = mt.implicit_euler(A, x0, t)
    X = np.asarray(getattr(X, "values", X))
    r = np.maximum(1.0 - mu * t, 0.0)
    assert np.max(np.abs(X - r[:, None] * x0)) <= AGREE * 2


# ----------------------------------------------------------------------------------------------
# built once, solved many times
# ----------------------------------------------------------------------------------------------
def test_the_parametrised_problem_is_built_once():
    A = Subdifferential(lambda v: 0.7 * cp.norm(v, 2), [1.0, 2.0])
    prob = A.problem
    assert prob.is_dcp(dpp=True) and {p.name() for p in prob.parameters()} == {"x", "lam"}
    rng = np.random.default_rng(1)
    for k in range(6):
        A.resolve(rng.standard_normal(2) * 3, float(np.exp(rng.uniform(-2, 1))))
        assert A.problem is prob
    assert A.builds == 1 and A.solves == 6


# ----------------------------------------------------------------------------------------------
# failures and bad input
# ----------------------------------------------------------------------------------------------
def test_clarabel_not_solving_is_a_convergence_error():
    A = Subdifferential(lambda v: cp.norm(v, 2) + cp.sum(cp.huber(v, 0.1)), 3, max_iter=1)
    with pytest.raises(ConvergenceError, match=r"status .*max_iter=1") as ei:
        A.resolve([1.0, -2.0, 3.0], 0.5)
    assert isinstance(ei.value, SolverFailure) and not isinstance(ei.value, ValueError)
    assert ei.value.status != "optimal"


@pytest.mark.parametrize("phi, space, kw, match", [
    (lambda v: -cp.abs(v), 1, {}, r"phi\(v\) must be convex by cvxpy's DCP rules, got curvature CONCAVE"),
    (lambda v: cp.abs(v) ** 0.5, 1, {}, r"phi\(v\) must be convex"),
    (lambda v: cp.abs(v), 2, {}, r"phi\(v\) must be a scalar expression \(size 1\), got shape \(2,\)"),
    (lambda v: (cp.abs(v), [cp.abs(v) >= 1]), 1, {}, r"constraints\[0\] .* must be DCP"),
    (lambda v: (cp.abs(v), ["v >= 0"]), 1, {}, r"constraints\[0\] must be a cvxpy constraint"),
    (lambda v: "abs", 1, {}, r"phi\(v\) must return a cvxpy expression"),
    (lambda v: cp.abs(v) @ np.ones(3), 1, {}, r"phi\(v\) raised ValueError"),
    (lambda v: cp.abs(v), [1.0, -1.0], {}, r"space must be .*weights must be finite and > 0"),
    (lambda v: cp.abs(v), 1, {"tol": 0.0}, r"tol must be a number in \(0, 1\)"),
    (lambda v: cp.abs(v), 1, {"max_iter": 0}, r"max_iter must be an integer >= 1"),
    (3.0, 1, {}, r"phi must be a callable"),
])
def test_bad_input_names_the_parameter(phi, space, kw, match):
    with pytest.raises(ValueError, match=match):
        Subdifferential(phi, space, **kw)


def test_bad_arguments_of_resolve_and_empty_domain():
    A = Subdifferential(lambda v: cp.norm(v, 1), 2)
    with pytest.raises(ValueError, match=r"x must be a vector of .* shape \(2,\)"):
        A.resolve([1.0, 2.0, 3.0], 1.0)
    with pytest.raises(ValueError, match=r"x must be finite"):
        A.resolve([1.0, np.nan], 1.0)
    with pytest.raises(ValueError, match=r"lam must be > 0"):
        A.resolve([1.0, 2.0], 0.0)
    with pytest.raises(NotImplementedError, match="fenchel_young_gap"):
        A.image([0.0, 0.0])
    E = Subdifferential(lambda v: (cp.abs(v), [v >= 1, v <= -1]))
    with pytest.raises(ValueError, match="dom φ is empty"):
        E.resolve(0.0, 1.0)


def test_domain_by_finiteness():
    A = Subdifferential(lambda v: -cp.log(v) + cp.abs(v))      # dom φ = (0, ∞): from the atom's domain
    assert not A.full_domain and A.in_domain(2.0) and not A.in_domain(-1.0)
    assert A.potential(-1.0) == np.inf and A.potential(1.0) == pytest.approx(1.0)
    # J_λ x solves v − x − λ/v + λ = 0 (v > 0): v = ((x − λ) + sqrt((x − λ)² + 4λ))/2
    for x, lam in ((1.0, 0.5), (-3.0, 2.0), (10.0, 0.1)):
        exact = 0.5 * ((x - lam) + np.sqrt((x - lam) ** 2 + 4 * lam))
        r = A.resolve(x, lam)                   # an exponential cone: sqrt(gap)-accurate
        assert abs(r.value[0] - exact) <= r.info["error_bound"] and r.info["error_bound"] < 1e-4


@pytest.mark.parametrize("phi, n, x, lam, exact", [
    (lambda v: cp.abs(v), 1, [1.0], 1.0, [0.0]),                               # |x| = λ·level
    (lambda v: cp.sum(cp.abs(v)), 2, [2.0, -0.5], 0.5, [1.5, 0.0]),           # one component at its kink
    (lambda v: (0, [v >= -1, v <= 1]), 1, [1.0], 3.0, [1.0]),                  # x on the boundary
    (lambda v: 0.5 * cp.norm(v, 2), 2, [0.3, 0.4], 1.0, [0.0, 0.0]),          # ‖x‖ = λμ
])
def test_at_a_kink_the_error_is_within_the_reported_bound(phi, n, x, lam, exact):
    """At a kink strict complementarity fails and the interior point iterates approach the prox
    at the sqrt(gap) rate: the error stays below info['error_bound'] (= sqrt(2 tol max(1, |obj|)))."""
    r = Subdifferential(phi, n).resolve(x, lam)
    err = np.max(np.abs(r.value - np.asarray(exact)))
    assert err <= r.info["error_bound"] < 1e-4, (err, r.info)


def test_import_monotone_does_not_import_cvxpy():
    code = "import sys, monotone; assert 'cvxpy' not in sys.modules, 'cvxpy imported'; print(monotone.Subdifferential)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
