"""Tests of monotone.evolution: the implicit Euler (Evans) scheme (2.2), Def. 2.4, Remark 2.6."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import monotone as mt
from monotone.evolution import Partition, Trajectory, convergence_study, implicit_euler
from monotone.operators import MaximalMonotone, ResolventResult, Point

LN2 = np.log(2.0)


def exact_sgn(t):
    """x' ∈ -Sgn(x) - x, x(0) = 1:  x = 2 e^{-t} - 1 until ln 2, then exactly 0."""
    return np.array([2.0 * np.exp(-t) - 1.0 if t < LN2 else 0.0])


# ------------------------------------------------------------------------------------------------
# partitions
# ------------------------------------------------------------------------------------------------
def test_partition_uniform_and_refine_nested():
    P = Partition.uniform(2.0, 10)
    assert P.n == 10 and P.T == 2.0 and P.mesh == pytest.approx(0.2)
    for k in (2, 3, 7):
        R = P.refine(k)
        assert R.n == 10 * k
        assert R.mesh == pytest.approx(0.2 / k, rel=1e-12)
        # nested: every old point is a new point, bit for bit
        assert np.all(np.isin(P.t, R.t))
        assert R.T == P.T


def test_partition_nonuniform_refine():
    t = np.array([0.0, 0.1, 0.5, 0.55, 2.0])
    P = Partition(t)
    assert P.mesh == pytest.approx(1.45)
    R = P.refine(4)
    assert np.all(np.isin(t, R.t)) and R.mesh == pytest.approx(1.45 / 4)
    assert np.all(np.diff(R.t) > 0)


@pytest.mark.parametrize("t, msg", [
    ([0.1, 0.5, 1.0], "start at 0"),
    ([0.0, 0.5, 0.5], "strictly increasing"),
    ([0.0, 0.7, 0.5], "strictly increasing"),
    ([0.0, np.nan], "finite"),
    ([0.0], "at least 2"),
    ([[0.0, 1.0]], "1-D"),
])
def test_partition_rejects_bad_input(t, msg):
    with pytest.raises(ValueError, match=msg):
        Partition(t)


def test_partition_uniform_rejects():
    with pytest.raises(ValueError, match="T must be"):
        Partition.uniform(-1.0, 3)
    with pytest.raises(ValueError, match="n must be"):
        Partition.uniform(1.0, 0)
    with pytest.raises(ValueError, match="k must be"):
        Partition.uniform(1.0, 3).refine(0)


# ------------------------------------------------------------------------------------------------
# acceptance: x' ∈ -Sgn(x) - x
# ------------------------------------------------------------------------------------------------
def test_acceptance_shape_and_sticking_exactly_zero():
    A = mt.Coulomb(1.0, 1.0)  # Sgn(x) + x
    t = np.linspace(0.0, 2.0, 201)
    xs = mt.implicit_euler(A, 1.0, t)
    assert xs.shape == (201, 1)
    stuck = t > LN2 + 0.02
    assert np.all(xs[stuck, 0] == 0.0)  # exactly zero, not 1e-17
    assert np.all(xs[t < LN2 - 0.02, 0] > 0.0)


def test_acceptance_observed_order_against_exact_solution():
    A = mt.Coulomb(1.0, 1.0)
    parts = [Partition.uniform(2.0, 25).refine(2 ** j) for j in range(6)]
    study = convergence_study(lambda p: implicit_euler(A, 1.0, p, return_trajectory=True), parts, exact_sgn)
    assert study.mode == "exact"
    assert study.observed_order >= 0.9
    assert np.all(study.orders >= 0.85)
    assert np.all(np.diff(study.errors) < 0)
    assert 0.9 <= study.fitted_order() <= 1.1


def test_sticking_on_random_nonuniform_partition():
    rng = np.random.default_rng(3)
    t = np.concatenate([[0.0], np.sort(rng.uniform(0, 3.0, 300)), [3.0]])
    t = np.unique(t)
    xs = implicit_euler(mt.Coulomb(1.0, 1.0), -1.0, t)
    assert np.all(xs[t > LN2 + 0.1, 0] == 0.0)


# ------------------------------------------------------------------------------------------------
# the scheme's defining inclusion, checked through images (independent of the resolvent)
# ------------------------------------------------------------------------------------------------
@settings(deadline=None, max_examples=40)
@given(level=st.floats(0.0, 3.0), visc=st.floats(0.0, 3.0), x0=st.floats(-5, 5),
       steps=st.lists(st.floats(0.01, 0.5), min_size=1, max_size=20), a=st.floats(-2, 2), w=st.floats(0.1, 5))
def test_scheme_inclusion_residual(level, visc, x0, steps, a, w):
    t = np.concatenate([[0.0], np.cumsum(steps)])
    f = lambda s: a * np.cos(w * s)
    A = mt.Coulomb(level, visc)
    tr = implicit_euler(A, x0, t, f, return_trajectory=True)
    dq = tr.difference_quotients()[:, 0]
    fk = np.array([f(s) for s in t[1:]])
    for k in range(1, t.size):
        lo, hi = A.bounds(tr.values[k, 0])
        # (x_k - x_{k-1})/h_k - f_k ∈ -A(x_k)
        v = -(dq[k - 1] - fk[k - 1])
        scale = 1.0 + abs(v)
        assert lo - 1e-9 * scale <= v <= hi + 1e-9 * scale


@settings(deadline=None, max_examples=30)
@given(level=st.floats(0.0, 3.0), visc=st.floats(0.0, 3.0), x0=st.floats(-5, 5), y0=st.floats(-5, 5),
       steps=st.lists(st.floats(0.01, 1.0), min_size=1, max_size=15))
def test_scheme_is_a_contraction(level, visc, x0, y0, steps):
    """Monotonicity makes each step nonexpansive: ||x_k - y_k|| is non-increasing (Crandall-Liggett)."""
    t = np.concatenate([[0.0], np.cumsum(steps)])
    A = lambda s: mt.Coulomb(level * (1 + np.sin(s) ** 2), visc)  # time-dependent A_t
    xs = implicit_euler(A, x0, t)[:, 0]
    ys = implicit_euler(A, y0, t)[:, 0]
    d = np.abs(xs - ys)
    assert np.all(np.diff(d) <= 1e-12 * (1 + d[:-1]))


def test_time_dependent_operator_uses_A_at_t_k():
    # A_t = level(t) Sgn: the inclusion must hold with A_{t_k}, not A_{t_{k-1}}
    lev = lambda s: 0.5 + s
    t = np.linspace(0, 1, 11)
    tr = implicit_euler(lambda s: mt.Coulomb(lev(s), 0.0), 3.0, t, return_trajectory=True)
    dq = tr.difference_quotients()[:, 0]
    for k in range(1, 11):
        if tr.values[k, 0] != 0.0:
            assert dq[k - 1] == pytest.approx(-lev(t[k]), rel=1e-12)


# ------------------------------------------------------------------------------------------------
# inhomogeneities (Remark 2.6)
# ------------------------------------------------------------------------------------------------
def test_average_mode_gauss_is_exact_for_polynomials():
    A = mt.Coulomb(0.3, 1.0)
    f = lambda s: 1 - 2 * s + 3 * s ** 2 - s ** 5
    F = lambda s: s - s ** 2 + s ** 3 - s ** 6 / 6
    t = np.array([0.0, 0.3, 0.35, 1.0, 1.7])
    xa = implicit_euler(A, 0.2, t, f, f_mode="average", quad_points=3)
    xF = implicit_euler(A, 0.2, t, antiderivative=F)
    np.testing.assert_allclose(xa, xF, rtol=0, atol=1e-13)
    xp = implicit_euler(A, 0.2, t, f, f_mode="point")
    assert np.max(np.abs(xp - xa)) > 1e-3  # the two choices differ on a coarse partition


def test_integral_method_used_for_discontinuous_f():
    """f = indicator of (0.5, 1]: only the exact cell average sees the jump inside a cell."""
    class Step:
        def __call__(self, s):
            return 1.0 if s > 0.5 else 0.0

        def integral(self, a, b):
            return max(0.0, b - max(a, 0.5))

    A = mt.Coulomb(0.0, 1.0)  # x' = -x + f
    t = np.array([0.0, 0.4, 0.8, 1.2])
    xs = implicit_euler(A, 0.0, t, Step(), f_mode="average")
    # by hand: f_1 = 0, f_2 = 0.3/0.4, f_3 = 1
    x1 = 0.0
    x2 = (x1 + 0.4 * 0.75) / 1.4
    x3 = (x2 + 0.4 * 1.0) / 1.4
    np.testing.assert_allclose(xs[:, 0], [0.0, x1, x2, x3], rtol=1e-14)


@pytest.mark.parametrize("mode", ["point", "average"])
def test_inhomogeneous_linear_first_order(mode):
    # x' = -x + cos t, x(0) = 0: x = (cos t + sin t - e^{-t})/2
    A = mt.Coulomb(0.0, 1.0)
    ex = lambda s: np.array([(np.cos(s) + np.sin(s) - np.exp(-s)) / 2])
    parts = [Partition.uniform(3.0, 20).refine(2 ** j) for j in range(5)]
    study = convergence_study(lambda p: implicit_euler(A, 0.0, p, np.cos, f_mode=mode, return_trajectory=True),
                              parts, ex)
    assert 0.9 <= study.observed_order <= 1.1


def test_f_as_step_values_array():
    A = mt.Coulomb(0.1, 0.5)
    t = np.linspace(0, 1, 6)
    fk = np.arange(5.0)[:, None]
    np.testing.assert_allclose(implicit_euler(A, 0.3, t, fk), implicit_euler(A, 0.3, t, lambda s: 5 * s - 1),
                               atol=1e-14)


# ------------------------------------------------------------------------------------------------
# trajectories
# ------------------------------------------------------------------------------------------------
def test_step_function_evaluation_def_2_4():
    t = np.array([0.0, 1.0, 2.5, 3.0])
    tr = Trajectory(t, np.array([[0.0], [1.0], [2.0], [3.0]]))
    assert tr(0.0)[0] == 0.0
    assert tr(1e-12)[0] == 1.0
    assert tr(1.0)[0] == 1.0          # x_k on the half-open (t_{k-1}, t_k]
    assert tr(1.0 + 1e-12)[0] == 2.0
    assert tr(3.0)[0] == 3.0
    np.testing.assert_array_equal(tr(np.array([0.0, 0.5, 2.5, 2.6]))[:, 0], [0, 1, 2, 3])
    with pytest.raises(ValueError, match=r"\[0, T\]"):
        tr(3.5)


def _random_traj(rng, T, n, dim, space=None):
    t = np.unique(np.concatenate([[0.0, T], rng.uniform(0, T, n)]))
    return Trajectory(t, rng.standard_normal((t.size, dim)), space)


@settings(deadline=None, max_examples=30)
@given(seed=st.integers(0, 10 ** 6), n1=st.integers(1, 12), n2=st.integers(1, 12))
def test_sup_distance_exact_against_dense_evaluation(seed, n1, n2):
    rng = np.random.default_rng(seed)
    X = mt.Space(rng.uniform(0.5, 3.0, 3))
    a, b = _random_traj(rng, 2.0, n1, 3, X), _random_traj(rng, 2.0, n2, 3, X)
    d = a.sup_distance(b)
    # brute force: every union cell is an interval; sample its interior and the points themselves
    u = np.union1d(a.times, b.times)
    s = np.concatenate([u, (u[:-1, None] + np.diff(u)[:, None] * np.linspace(0.01, 0.99, 5)).ravel()])
    brute = max(X.norm(a(si) - b(si)) for si in s)
    assert d == pytest.approx(brute, rel=1e-13)
    assert b.sup_distance(a) == pytest.approx(d, rel=1e-14)
    c = _random_traj(rng, 2.0, 5, 3, X)
    assert a.sup_distance(b) <= a.sup_distance(c) + c.sup_distance(b) + 1e-12


def test_sup_distance_rejects_mismatch():
    rng = np.random.default_rng(0)
    a, b = _random_traj(rng, 1.0, 3, 2), _random_traj(rng, 2.0, 3, 2)
    with pytest.raises(ValueError, match="same T"):
        a.sup_distance(b)
    with pytest.raises(ValueError, match="dim"):
        a.sup_distance(_random_traj(rng, 1.0, 3, 1))


def test_w11_seminorm_is_discrete_total_variation_and_bounded():
    # x decreases monotonically from 1 to 0, so its W^{1,1} seminorm (total variation) is exactly 1
    for n in (10, 100, 1000):
        tr = implicit_euler(mt.Coulomb(1.0, 1.0), 1.0, np.linspace(0, 2, n + 1), return_trajectory=True)
        assert tr.w11_seminorm() == pytest.approx(1.0, rel=1e-12)
        dq = tr.difference_quotients()
        assert np.sum(tr.steps * np.abs(dq[:, 0])) == pytest.approx(1.0, rel=1e-12)
        assert tr.w11_norm() > tr.w11_seminorm()


def test_trajectory_to_pandas_and_info():
    tr = implicit_euler(mt.Coulomb(1.0, 1.0), 1.0, np.linspace(0, 1, 5), return_trajectory=True)
    df = tr.to_pandas()
    assert list(df.columns) == ["x0"] and df.index.name == "t" and len(df) == 5
    assert tr.info["exact"] is True and tr.info["methods"] == ["closed form"]


# ------------------------------------------------------------------------------------------------
# convergence studies
# ------------------------------------------------------------------------------------------------
def test_convergence_study_successive_and_reference_factor_3():
    A = mt.Coulomb(0.5, 1.0)
    solve = lambda p: implicit_euler(A, 2.0, p, np.sin, return_trajectory=True)
    base = Partition.uniform(4.0, 36)  # coarser meshes are pre-asymptotic (stick-slip switching)
    parts = [base.refine(3 ** j) for j in range(4)]
    succ = convergence_study(solve, parts)
    assert succ.mode == "successive" and succ.errors.size == 3
    assert 0.95 <= succ.observed_order <= 1.05  # general formula with ratio 3
    assert np.all(succ.orders > 0.85)
    ref = solve(base.refine(3 ** 5))
    st_ = convergence_study(solve, parts, ref)
    assert st_.mode == "reference" and st_.errors.size == 4
    assert np.all((st_.orders > 0.85) & (st_.orders < 1.1))
    assert 0.95 <= st_.orders[-2] <= 1.05
    df = st_.to_pandas()
    assert list(df.columns) == ["steps", "mesh", "error", "order", "runtime_s"]
    assert "order" in st_.table() and str(st_).startswith("convergence study")


def test_convergence_study_custom_norm_and_arrays():
    A = mt.Coulomb(0.5, 1.0)
    parts = [Partition.uniform(1.0, 10 * 2 ** j) for j in range(3)]
    s1 = convergence_study(lambda p: implicit_euler(A, 1.0, p), parts, exact_sgn)
    s2 = convergence_study(lambda p: implicit_euler(A, 1.0, p), parts, exact_sgn, norm=lambda v: float(np.abs(v).max()))
    np.testing.assert_allclose(s1.errors, s2.errors, rtol=1e-12)


def test_convergence_study_rejects_bad_input():
    solve = lambda p: implicit_euler(mt.Coulomb(), 1.0, p)
    with pytest.raises(ValueError, match="at least two"):
        convergence_study(solve, [Partition.uniform(1, 4)])
    with pytest.raises(ValueError, match="coarse to fine"):
        convergence_study(solve, [Partition.uniform(1, 8), Partition.uniform(1, 4)])
    with pytest.raises(ValueError, match="reference"):
        convergence_study(solve, [Partition.uniform(1, 4), Partition.uniform(1, 8)], reference=3.0)


# ------------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------------
class _NaNOp(MaximalMonotone):
    def __init__(self):
        self.space = mt.Space(2)

    def resolve(self, x, lam):
        return ResolventResult(np.full(2, np.nan), False, 1e-8, "broken")

    def image(self, x):
        return Point(np.zeros(2))


def test_bad_input_raises_value_error():
    A = mt.Coulomb()
    t = np.linspace(0, 1, 4)
    with pytest.raises(ValueError, match="x0"):
        implicit_euler(A, [1.0, 2.0], t)
    with pytest.raises(ValueError, match="x0 must be finite"):
        implicit_euler(A, np.nan, t)
    with pytest.raises(ValueError, match="theta"):
        implicit_euler(A, 1.0, t, theta=0.3)
    with pytest.raises(ValueError, match="f_mode"):
        implicit_euler(A, 1.0, t, np.sin, f_mode="midpoint")
    with pytest.raises(ValueError, match="f_mode"):
        implicit_euler(A, 1.0, t, f_mode="midpoint")
    with pytest.raises(ValueError, match=r"f\(t\)"):
        implicit_euler(A, 1.0, t, lambda s: [s, s])
    with pytest.raises(ValueError, match="step values"):
        implicit_euler(A, 1.0, t, np.ones(7))
    with pytest.raises(ValueError, match="either f or antiderivative"):
        implicit_euler(A, 1.0, t, np.sin, antiderivative=np.cos)
    with pytest.raises(ValueError, match="MaximalMonotone"):
        implicit_euler(3.0, 1.0, t)
    with pytest.raises(ValueError, match="MaximalMonotone"):
        implicit_euler(lambda s: 3.0, 1.0, t)
    with pytest.raises(mt.NonFiniteError, match="non-finite"):
        implicit_euler(_NaNOp(), np.zeros(2), t)
    with pytest.raises(ValueError, match="Linear or a Sum"):
        implicit_euler(A, 1.0, t, theta=0.5)


# ------------------------------------------------------------------------------------------------
# θ-variant (θ = 1/2 on the linear part, B fully implicit)
# ------------------------------------------------------------------------------------------------
def _oscillator():
    X = mt.Space(np.array([2.0, 0.5]))
    # skew-adjoint in X: W L antisymmetric
    L = np.linalg.solve(np.diag(X.weights), np.array([[0.0, 1.0], [-1.0, 0.0]]))
    return X, L


def _oscillator_exact(X, L, x0):
    lam, V = np.linalg.eig(L)
    c = np.linalg.solve(V, x0)
    return lambda s: np.real(V @ (np.exp(-s * lam) * c))


def test_theta_half_conserves_energy_of_skew_linear_part_and_theta_one_dissipates():
    X, L = _oscillator()
    A = mt.Linear(X, L)
    x0 = np.array([1.0, -0.3])
    t = np.linspace(0, 20, 201)
    tr = implicit_euler(A, x0, t, theta=0.5, return_trajectory=True)
    e = np.array([X.norm(x) for x in tr.values])
    np.testing.assert_allclose(e, X.norm(x0), rtol=1e-13)
    e1 = np.array([X.norm(x) for x in implicit_euler(A, x0, t)])
    assert np.all(np.diff(e1) < 0) and e1[-1] < 0.8 * e1[0]


def test_theta_half_second_order_at_nodes_first_order_in_sup():
    X, L = _oscillator()
    A = mt.Linear(X, L)
    x0 = np.array([1.0, -0.3])
    ex = _oscillator_exact(X, L, x0)
    parts = [Partition.uniform(5.0, 20).refine(2 ** j) for j in range(5)]
    solve = lambda p: implicit_euler(A, x0, p, theta=0.5, return_trajectory=True)
    nodes = convergence_study(solve, parts, ex, metric="nodes")
    assert 1.9 <= nodes.observed_order <= 2.1
    sup = convergence_study(solve, parts, ex)
    assert 0.9 <= sup.observed_order <= 1.1  # a step function is O(h) from a moving solution
    euler = convergence_study(lambda p: implicit_euler(A, x0, p, return_trajectory=True), parts, ex, metric="nodes")
    assert 0.9 <= euler.observed_order <= 1.1


def test_theta_scheme_inclusion_with_set_valued_part():
    X, L = _oscillator()
    Bn = mt.Nemytskii(X, [mt.Zero(), mt.Coulomb(0.4, 0.1)])
    A = mt.Linear(X, L) + Bn
    t = np.linspace(0, 6, 61)
    f = lambda s: np.array([np.sin(2 * s), 0.0])
    tr = implicit_euler(A, np.array([1.0, 0.5]), t, f, theta=0.5, return_trajectory=True)
    for k in range(1, t.size):
        h = t[k] - t[k - 1]
        xk, xp = tr.values[k], tr.values[k - 1]
        # (x_k - x_{k-1})/h + θ L x_k + (1-θ) L x_{k-1} - f_k ∈ -B(x_k)
        v = -((xk - xp) / h + 0.5 * L @ xk + 0.5 * L @ xp - f(t[k]))
        assert Bn.image(xk).contains(v, tol=1e-8 * (1 + np.linalg.norm(v)))
    # there is sticking of the second component in this run
    assert np.any(tr.values[1:, 1] == 0.0)


def test_convergence_study_nodes_needs_nested():
    A = mt.Coulomb(0.5, 1.0)
    solve = lambda p: implicit_euler(A, 1.0, p, return_trajectory=True)
    with pytest.raises(ValueError, match="nested"):
        convergence_study(solve, [Partition.uniform(1, 4), Partition.uniform(1, 7)], metric="nodes")
    with pytest.raises(ValueError, match="metric"):
        convergence_study(solve, [Partition.uniform(1, 4), Partition.uniform(1, 8)], metric="L2")


def test_convergence_study_from_base_partition_and_levels():
    A = mt.Coulomb(1.0, 1.0)
    solve = lambda p: implicit_euler(A, 1.0, p, return_trajectory=True)
    base = Partition.uniform(2.0, 25)
    s1 = convergence_study(solve, base, exact_sgn, levels=4)
    s2 = convergence_study(solve, [base.refine(2 ** j) for j in range(4)], exact_sgn)
    np.testing.assert_array_equal(s1.errors, s2.errors)
    s3 = convergence_study(solve, base, exact_sgn, levels=3, factor=3)
    np.testing.assert_array_equal(s3.steps, [25, 75, 225])
    with pytest.raises(ValueError, match="levels"):
        convergence_study(solve, base, exact_sgn)
    with pytest.raises(ValueError, match="levels is only used"):
        convergence_study(solve, [base, base.refine(2)], exact_sgn, levels=3)


class _FailingOp(MaximalMonotone):
    def __init__(self):
        self.space = mt.Space(2)

    def resolve(self, x, lam):
        raise mt.ConvergenceError("splitting did not converge: residual 1e-3 > tol")

    def image(self, x):
        return Point(np.zeros(2))


def test_solver_failure_is_reported_with_the_step():
    with pytest.raises(mt.ConvergenceError, match=r"step k=1 .*did not converge"):
        implicit_euler(_FailingOp(), np.zeros(2), np.linspace(0, 1, 3))


def test_vector_zero_operator_and_weighted_space():
    X = mt.Space(np.array([1.0, 4.0, 9.0]))
    xs = implicit_euler(mt.Zero(X), np.array([1.0, 2.0, 3.0]), np.linspace(0, 1, 4), lambda s: np.ones(3))
    np.testing.assert_allclose(xs[-1], [2.0, 3.0, 4.0], rtol=1e-14)
