"""Tests of monotone.evolution.boundary: boundary control systems (2.4), lifting (Lemma 2.8), Prop. 2.9."""
import numpy as np
import pytest

import monotone as mt
from monotone.evolution import BoundaryControlSystem, BoundaryTrajectory, check_prop_2_9, Partition, implicit_euler
from monotone.operators import MaximalMonotone, ResolventResult


# ------------------------------------------------------------------------------------------------
# a small boundary control system: a string, stress input at ξ = 0, tip mass with friction at ξ = ℓ
# ------------------------------------------------------------------------------------------------
def staggered_K(N):
    """The antisymmetric coupling of N cell strains τ_c with the N + 1 node velocities v_j
    (τ_c' ∝ v_{c+1} − v_c, v_j' ∝ τ_{j−1/2} − τ_{j+1/2}), state ordered (τ, v)."""
    n = 2 * N + 1
    K = np.zeros((n, n))
    tau, v = np.arange(N), N + np.arange(N + 1)
    for c in range(N):
        K[tau[c], v[c + 1]] += 1
        K[tau[c], v[c]] -= 1
        K[v[c + 1], tau[c]] -= 1
        K[v[c], tau[c]] += 1
    return K


def string_system(N=6, J=0.5, law=None, damping=0.0, lifts_on_tip=False, generator=None):
    """Staggered string: strains τ_c on cells, velocities v_0..v_{N-1} at nodes, tip velocity v_N.

    W = diag(Δξ, Δ_j, J); W x' = K x - e_{v0} s - F(v_N) e_{vN} with K antisymmetric; boundary trace
    s = τ(0) = u(t).  D = -W^{-1} K, E = e_{v0}/Δ_0, lift P = (1, ..., 1, 0, ..., 0) (constant strain).
    """
    dx = 1.0 / N
    n = 2 * N + 1
    w = np.concatenate([np.full(N, dx), [dx / 2], np.full(N - 1, dx), [J]])
    X = mt.Space(w)
    K = staggered_K(N)
    tau, v = np.arange(N), N + np.arange(N + 1)
    D = -K / w[:, None] + damping * np.eye(n)
    E = np.zeros(n)
    E[v[0]] = 1.0 / w[v[0]]
    P = np.zeros(n)
    P[tau] = 1.0
    if lifts_on_tip:
        P[-1] = 1.0
    law = mt.Coulomb(0.5, 0.1) if law is None else law
    B = mt.Nemytskii(X, [mt.Zero()] * (n - 1) + [law])
    if generator == "exact":
        generator = TipLawResolvent(X, D, law)
    return BoundaryControlSystem(X, D, E, B, lifts=P, generator=generator)


class TipLawResolvent(MaximalMonotone):
    """Exact resolvent of D + F(x_n) e_n (D monotone in X) by the Schur complement: with
    M = I + λD, w = M^{-1}(y - λ b e_n), b ∈ F(w_n) gives w_n = J_{λ g F}((M^{-1} y)_n), g = (M^{-1})_{nn} > 0.
    Independent of monotone.solvers.dispatch; used to cross-check it and to keep the tests fast."""

    def __init__(self, X, D, law):
        self.space, self.D, self.law = X, np.asarray(D, float), law
        self._cache = {}

    def resolve(self, y, lam):
        lam = mt.check_lambda(lam)
        if lam not in self._cache:
            self._cache[lam] = np.linalg.inv(np.eye(self.dim) + lam * self.D)
        Minv = self._cache[lam]
        c = Minv @ y
        g = Minv[-1, -1]
        wn = self.law.resolvent(c[-1], lam * g)
        b = (c[-1] - wn) / (lam * g)
        w = c - lam * b * Minv[:, -1]
        w[-1] = wn
        return ResolventResult(w, exact=True, tol=0.0, method="Schur complement (test)")

    def image(self, x):  # pragma: no cover - not needed
        raise NotImplementedError


def u_input(s):
    return -0.3 * min(s, 1.0) + 0.1 * np.sin(3.0 * s)


def u_dot(s):
    return (-0.3 if s < 1.0 else 0.0) + 0.3 * np.cos(3.0 * s)


# ------------------------------------------------------------------------------------------------
# structure and Prop. 2.9
# ------------------------------------------------------------------------------------------------
def test_structure_D_f_and_lifting():
    sys_ = string_system()
    n, N = sys_.n, 6
    assert sys_.m == 1 and sys_.D_f.shape == (n, n + 1)
    # D_f p = (0, ..., 0, 1/J): the discrete analogue of the continuum D_f p = (0, 0, Γ)
    expect = np.zeros(n)
    expect[-1] = 1.0 / 0.5
    np.testing.assert_allclose(sys_.D_f_lifts[:, 0], expect, atol=1e-12)
    np.testing.assert_array_equal(sys_.lifting(2.0), 2.0 * np.r_[np.ones(N), np.zeros(N + 1)])


def test_prop_2_9_holds_for_the_string():
    rep = string_system().validate()
    assert rep.ok and rep.skew_defect < 1e-14 and rep.shift_defect < 1e-12 and rep.zero_interior
    assert "(iii)" in str(rep)


def test_prop_2_9_fails_i_when_D_not_skew():
    sys_ = string_system(damping=0.3)  # monotone but dissipative: not skew-adjoint
    rep = check_prop_2_9(sys_)
    assert not rep.skew_adjoint and rep.shift_invariant and rep.zero_interior
    with pytest.raises(ValueError, match=r"\(i\) D = D_f restricted to ker p is not skew-adjoint"):
        sys_.validate()


def test_prop_2_9_fails_ii_when_lift_moves_the_friction_coordinate():
    sys_ = string_system(lifts_on_tip=True)
    rep = check_prop_2_9(sys_)
    assert rep.skew_adjoint and not rep.shift_invariant and rep.zero_interior
    with pytest.raises(ValueError, match=r"\(ii\) B is not shift-invariant"):
        sys_.validate()
    with pytest.raises(ValueError, match=r"Prop. 2.9 \(ii\)"):
        sys_.simulate(u_input, np.zeros(sys_.n), np.linspace(0, 1, 5), lifted=True)


def test_prop_2_9_fails_iii_for_one_sided_constraint():
    # ideal diode / unilateral constraint v_N >= 0: dom B has 0 on its boundary
    sys_ = string_system(law=mt.NormalCone(0.0, np.inf))
    rep = check_prop_2_9(sys_)
    assert rep.skew_adjoint and rep.shift_invariant and not rep.zero_interior
    with pytest.raises(ValueError, match=r"\(iii\) 0 is not in the interior of dom B"):
        sys_.validate()


def test_prop_2_9_reports_all_failures_at_once():
    sys_ = string_system(law=mt.NormalCone(0.0, np.inf), damping=0.2, lifts_on_tip=True)
    with pytest.raises(ValueError) as ei:
        sys_.validate()
    msg = str(ei.value)
    assert "(i)" in msg and "(ii)" in msg and "(iii)" in msg


# ------------------------------------------------------------------------------------------------
# the scheme for (2.4), direct and lifted (Lemma 2.8)
# ------------------------------------------------------------------------------------------------
def test_exact_test_generator_agrees_with_library_resolvent():
    a = string_system()
    b = string_system(generator="exact")
    t = np.linspace(0.0, 2.0, 81)
    ta = a.simulate(u_input, np.zeros(a.n), t)
    tb = b.simulate(u_input, np.zeros(b.n), t)
    assert ta.sup_distance(tb) <= 1e-10
    assert np.any(ta.values[:, -1] == 0.0)  # exact sticking at the tip in the library path too


def test_direct_scheme_inclusion_and_boundary_values():
    sys_ = string_system(generator="exact")
    t = np.linspace(0.0, 3.0, 121)
    tr = sys_.simulate(u_input, np.zeros(sys_.n), t)
    assert isinstance(tr, BoundaryTrajectory) and tr.values.shape == (121, sys_.n)
    np.testing.assert_allclose(tr.inputs[:, 0], [u_input(s) for s in t])  # 𝔭(x_k, s_k) = u(t_k)
    dq = tr.difference_quotients()
    for k in range(1, t.size):
        xk = tr.values[k]
        v = -(dq[k - 1] + sys_.D @ xk + sys_.E[:, 0] * tr.inputs[k, 0])   # ∈ B(x_k)
        assert sys_.B.image(xk).contains(v, tol=1e-9 * (1 + np.linalg.norm(v)))


def test_direct_scheme_via_time_dependent_operators_A_t():
    """simulate(...) equals implicit_euler on the operator family t -> A_t of (2.4)."""
    sys_ = string_system(generator="exact")
    t = np.linspace(0.0, 2.0, 41)
    a = sys_.simulate(u_input, np.zeros(sys_.n), t).values
    b = implicit_euler(lambda s: sys_.A(u_input(s)), np.zeros(sys_.n), t)
    np.testing.assert_allclose(a, b, atol=1e-13)


def test_lifting_with_difference_quotients_reproduces_direct_iterates():
    """Lemma 2.8 with the g_k correction: x_k = z_k + P u(t_k), identical to solver tolerance."""
    for gen in ("exact", None):
        sys_ = string_system(generator=gen)
        rng = np.random.default_rng(1)
        t = np.unique(np.concatenate([[0.0, 2.5], rng.uniform(0, 2.5, 60 if gen is None else 200)]))
        x0 = 0.1 * rng.standard_normal(sys_.n)
        a = sys_.simulate(u_input, x0, t)
        b = sys_.simulate(u_input, x0, t, lifted=True)
        tol = 1e-13 if gen == "exact" else 1e-10
        assert a.sup_distance(b) <= tol * (1 + np.abs(a.values).max())
        np.testing.assert_allclose(b.lifted, b.values - b.inputs @ sys_.P.T, atol=1e-15)
        # z_k is genuinely different from x_k (the lift is not zero)
        assert np.abs(b.lifted - b.values).max() > 0.1


def test_lifting_with_exact_derivative_differs_by_O_h_with_same_limit():
    sys_ = string_system(generator="exact")
    x0 = np.zeros(sys_.n)
    d = []
    for n in (50, 100, 200, 400):
        t = np.linspace(0.0, 2.0, n + 1)
        a = sys_.simulate(u_input, x0, t)
        c = sys_.simulate(u_input, x0, t, lifted=True, difference_quotient=False, udot=u_dot)
        d.append(a.sup_distance(c))
    d = np.array(d)
    assert d[-1] > 1e-5                       # not identical: g_k ≠ 0
    orders = np.log2(d[:-1] / d[1:])
    assert np.all((orders > 0.8) & (orders < 1.2))   # O(h) apart, hence the same limit


def test_energy_inequality_of_direct_scheme():
    """½||x_k||² - ½||x_{k-1}||² <= h <f_k, x_k> with f_k = -E u(t_k): B monotone with 0 ∈ B(0), D skew."""
    sys_ = string_system(generator="exact")
    X = sys_.space
    t = np.linspace(0.0, 4.0, 201)
    tr = sys_.simulate(u_input, np.zeros(sys_.n), t)
    for k in range(1, t.size):
        h = t[k] - t[k - 1]
        lhs = 0.5 * X.norm(tr.values[k]) ** 2 - 0.5 * X.norm(tr.values[k - 1]) ** 2
        rhs = h * X.inner(-sys_.E[:, 0] * tr.inputs[k, 0], tr.values[k])
        assert lhs <= rhs + 1e-14


def test_two_inputs_lifting_equivalence():
    """m = 2: stress inputs at both ends and viscous-Coulomb damping at the interior nodes."""
    N = 5
    dx = 1.0 / N
    n = 2 * N + 1
    w = np.concatenate([np.full(N, dx), [dx / 2], np.full(N - 1, dx), [dx / 2]])
    X = mt.Space(w)
    K = staggered_K(N)
    tau, v = np.arange(N), N + np.arange(N + 1)
    D = -K / w[:, None]
    E = np.zeros((n, 2))
    E[v[0], 0] = 1.0 / w[v[0]]
    E[v[-1], 1] = -1.0 / w[v[-1]]
    P = np.zeros((n, 2))
    P[tau, 0] = 1.0
    P[tau, 1] = np.linspace(0.0, 1.0, N)
    laws = [mt.Zero()] * (N + 1) + [mt.Coulomb(0.05, 0.2)] * (N - 1) + [mt.Zero()]
    sys_ = BoundaryControlSystem(X, mt.Linear(X, D), E, mt.Nemytskii(X, laws), lifts=P)
    sys_.validate()
    u = lambda s: np.array([np.sin(s), 0.5 * np.cos(2 * s)])
    t = np.linspace(0.0, 1.5, 31)
    a = sys_.simulate(u, np.zeros(n), t)
    b = sys_.simulate(u, np.zeros(n), t, lifted=True)
    assert a.inputs.shape == (31, 2)
    assert a.sup_distance(b) <= 1e-10


def test_theta_half_boundary_system_lifting_identity_and_second_order():
    """θ = 1/2 on D_f (boundary terms θ-weighted): the lifting identity still holds exactly, and
    on the linear string (B = 0) the nodal error is second order (first order for θ = 1)."""
    s0 = string_system()
    sys_ = BoundaryControlSystem(s0.space, s0.D, s0.E, None, lifts=s0.P)
    u = lambda s: 0.3 * np.sin(2.0 * s)
    x0 = np.zeros(sys_.n)
    t = np.linspace(0.0, 2.0, 41)
    a = sys_.simulate(u, x0, t, theta=0.5)
    b = sys_.simulate(u, x0, t, theta=0.5, lifted=True)
    assert a.sup_distance(b) <= 1e-13
    base = Partition.uniform(2.0, 80)
    parts = [base.refine(2 ** j) for j in range(4)]
    solve = lambda p, th: sys_.simulate(u, x0, p, theta=th)
    half = mt.convergence_study(lambda p: solve(p, 0.5), parts, solve(base.refine(2 ** 7), 0.5), metric="nodes")
    assert np.all(np.abs(half.orders - 2.0) < 0.05)
    # implicit Euler damps the grid's fastest modes (|ω| ~ 2/Δξ) by exp(-T h ω²/2): the first-order
    # regime needs T h ω² << 1, so the observed order approaches 1 from below on these meshes
    one = mt.convergence_study(lambda p: solve(p, 1.0), parts, solve(base.refine(2 ** 7), 1.0), metric="nodes")
    assert np.all(np.diff(one.orders) > 0) and 0.88 <= one.orders[-1] <= 1.1
    assert half.errors[-1] < 0.01 * one.errors[-1]


# ------------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------------
def test_bad_input():
    good = string_system()
    X, D, E, P = good.space, good.D, good.E, good.P
    n = good.n
    with pytest.raises(ValueError, match="D must have shape"):
        BoundaryControlSystem(X, D[:-1], E, None, lifts=P)
    with pytest.raises(ValueError, match="E must have shape"):
        BoundaryControlSystem(X, D, np.ones(n + 1), None, lifts=P)
    with pytest.raises(ValueError, match="lifts must have shape"):
        BoundaryControlSystem(X, D, E, None, lifts=np.ones((n, 2)))
    with pytest.raises(ValueError, match="lifts must be finite"):
        BoundaryControlSystem(X, D, E, None, lifts=np.full(n, np.nan))
    with pytest.raises(ValueError, match="B must be a MaximalMonotone"):
        BoundaryControlSystem(X, D, E, 3.0, lifts=P)
    with pytest.raises(ValueError, match="B acts on a space of dim"):
        BoundaryControlSystem(X, D, E, mt.Coulomb(), lifts=P)
    t = np.linspace(0, 1, 5)
    with pytest.raises(ValueError, match="u\\(t\\) must have length m = 1"):
        good.simulate(lambda s: [s, s], np.zeros(n), t)
    with pytest.raises(ValueError, match="x0"):
        good.simulate(u_input, np.zeros(n + 1), t)
    with pytest.raises(ValueError, match="needs udot"):
        good.simulate(u_input, np.zeros(n), t, lifted=True, difference_quotient=False)
    with pytest.raises(ValueError, match="only with difference_quotient=False"):
        good.simulate(u_input, np.zeros(n), t, lifted=True, udot=u_dot)
    with pytest.raises(ValueError, match="lifted=True only"):
        good.simulate(u_input, np.zeros(n), t, udot=u_dot)
    with pytest.raises(ValueError, match="shape \\(len\\(t\\), m\\)"):
        good.simulate(np.zeros(3), np.zeros(n), t)
    with pytest.raises(ValueError, match="samples"):
        check_prop_2_9(good, samples=0)
    with pytest.raises(ValueError, match="radius"):
        check_prop_2_9(good, radius=-1.0)


class HalfSpaceCone(MaximalMonotone):
    """Normal cone of H = {x : <a, x>_X >= c} (no domain_box: (iii) must be probed)."""

    def __init__(self, X, a, c):
        self.space, self.a, self.c = X, np.asarray(a, float), float(c)

    def in_domain(self, x, tol=0.0):
        return self.space.inner(self.a, x) >= self.c

    def image(self, x):
        raise NotImplementedError

    def resolve(self, x, lam):
        x = np.asarray(x, float)
        g = self.space.inner(self.a, x) - self.c
        y = x if g >= 0 else x - g * self.a / self.space.inner(self.a, self.a)
        return ResolventResult(y, exact=True, tol=0.0, method="projection")


@pytest.mark.parametrize("c, ok", [(-1.0, True), (0.0, False)])
def test_prop_2_9_iii_by_probing_without_domain_box(c, ok):
    s0 = string_system()
    a = np.zeros(s0.n)
    a[-2:] = [1.0, 2.0]                    # involves velocities only: shift-invariant along P
    B = HalfSpaceCone(s0.space, a, c)
    assert B.domain_box() is None
    rep = check_prop_2_9(BoundaryControlSystem(s0.space, s0.D, s0.E, B, lifts=s0.P))
    assert rep.skew_adjoint and rep.shift_invariant
    assert rep.zero_interior is ok
    # shifting along a direction that changes <a, x> breaks (2.5), seen through the resolvents
    P_bad = s0.P.copy()
    P_bad[-1, 0] = 1.0
    rep2 = check_prop_2_9(BoundaryControlSystem(s0.space, s0.D, s0.E, B, lifts=P_bad))
    assert not rep2.shift_invariant


def test_lifted_operator_family_matches_lifted_simulation():
    sys_ = string_system(generator="exact")
    t = np.linspace(0.0, 2.0, 41)
    x0 = np.zeros(sys_.n)
    c = sys_.simulate(u_input, x0, t, lifted=True, difference_quotient=False, udot=u_dot)
    z = implicit_euler(lambda s: sys_.lifted_operator(u_input(s), u_dot(s)), x0 - sys_.lifting(u_input(0.0)), t)
    np.testing.assert_allclose(c.lifted, z, atol=1e-13)


def test_w11_regularity_strong_versus_generalised():
    """Def. 2.4: a smooth initial strain (x0 ∈ dom 𝔄 in the limit) gives a strong solution, whose
    discrete W^{1,1} seminorm converges under space-time refinement; a strain with a jump
    (x0 only in the closure of the domain) gives a generalised solution whose seminorm grows."""
    smooth, jump = [], []
    for N in (16, 32, 64, 128):
        s = string_system(N=N, generator="exact")
        xi = (np.arange(N) + 0.5) / N
        t = np.linspace(0.0, 1.0, 2 * N + 1)
        for prof, out in ((np.sin(np.pi * xi) ** 2, smooth), ((xi > 0.5).astype(float), jump)):
            x0 = np.zeros(s.n)
            x0[:N] = prof
            out.append(s.simulate(lambda _t: 0.0, x0, t).w11_seminorm())
    ds, dj = np.diff(smooth), np.diff(jump)
    assert np.all(ds[1:] < 0.75 * ds[:-1])      # Cauchy: increments shrink geometrically
    assert np.all(dj[1:] > dj[:-1])             # increments grow: unbounded


from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(deadline=None, max_examples=20)
@given(seed=st.integers(0, 10 ** 6), n=st.integers(3, 9), m=st.integers(1, 3), level=st.floats(0.0, 2.0))
def test_lifting_identity_random_systems(seed, n, m, level):
    """Lemma 2.8 on random systems: skew D in a random weighted space, random E, lifts P that avoid
    the friction coordinate, random inputs and partitions -- lifted == direct to rounding."""
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.2, 5.0, n)
    X = mt.Space(w)
    S = rng.standard_normal((n, n))
    D = (S - S.T) / w[:, None]                       # W D antisymmetric
    E = rng.standard_normal((n, m))
    P = rng.standard_normal((n, m))
    P[-1] = 0.0                                      # (2.5): B acts on the last coordinate only
    law = mt.Coulomb(level, 0.3)
    B = mt.Nemytskii(X, [mt.Zero()] * (n - 1) + [law])
    sys_ = BoundaryControlSystem(X, D, E, B, lifts=P, generator=TipLawResolvent(X, D, law))
    rep = sys_.check(samples=4)
    assert rep.ok
    c = rng.standard_normal((m, 3))
    u = lambda s: c[:, 0] + c[:, 1] * s + c[:, 2] * np.sin(3 * s)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 0.3, 12))])
    x0 = rng.standard_normal(n)
    a = sys_.simulate(u, x0, t)
    b = sys_.simulate(u, x0, t, lifted=True)
    assert a.sup_distance(b) <= 1e-11 * (1 + np.abs(a.values).max())


def test_theta_variant_with_user_generator_uses_library_split():
    a, b = string_system(generator="exact"), string_system()
    t = np.linspace(0.0, 1.0, 21)
    ta = a.simulate(u_input, np.zeros(a.n), t, theta=0.5)
    tb = b.simulate(u_input, np.zeros(b.n), t, theta=0.5)
    assert ta.sup_distance(tb) <= 1e-12
