"""The implicit step: fast path vs clarabel path (to 1e-7), inclusion residuals of the step,
purity, the θ-scheme, the top impedance, non-monotone step restrictions, Newton failures."""
import numpy as np
import pytest

from drill import DrillString
from drill.model.friction import (ArctanFriction, Coulomb, PaperBitFriction, RegularisedCoulomb, Stribeck)
from drill.numerics.grid import StaggeredGrid
from drill.numerics.stepper import Stepper, StepSolveError


def model(bit=None, fd=None, **kw):
    args = dict(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0)
    args.update(kw)
    return DrillString(bit_friction=bit or Coulomb(0.5, 0.1), distributed_friction=fd, **args)


def trajectory_states(st, n, dt, torque, impedance=0.0):
    s = st.initial_state(u0=torque(0.0), impedance=impedance)
    out = [s]
    for k in range(1, n + 1):
        s = st.step(s, k * dt, torque(k * dt), impedance=impedance)
        out.append(s)
    return out


def inclusion_defect(grid, s, h, st):
    """Residual of H v + h ∂Φ(v) ∋ r in velocity units: max over nodes of
    λ_j dist(f_j, F(v_j)) / H_jj, λ_j = h Δ_j at nodes and h/Γ at the bit."""
    Hd = st.factor(h).diag
    lo, hi = grid.bit_friction.bounds(s.v[-1])
    d = max(lo - s.fe, s.fe - hi, 0.0) * h / grid.Gamma / Hd[-1]
    if grid.fd_laws is not None:
        for j, law in enumerate(grid.fd_laws):
            lo, hi = law.bounds(s.v[j])
            d = max(d, (lo - s.fd[j]) * h * grid.dual[j] / Hd[j], (s.fd[j] - hi) * h * grid.dual[j] / Hd[j])
    return d


CASES = {
    "coulomb bit": dict(),
    "coulomb bit + coulomb F_d": dict(fd=Coulomb(0.05, 0.02)),
    "coulomb bit + regularised F_d": dict(fd=RegularisedCoulomb(0.05, 1e-2)),
    "variable string, coulomb everywhere": dict(fd=Coulomb(0.03), density=lambda x: 1 + 0.5 * x,
                                                shear_modulus=lambda x: 2 - x),
}


@pytest.mark.parametrize("scheme", ["euler", "theta"])
@pytest.mark.parametrize("case", list(CASES))
def test_fast_and_clarabel_paths_agree(case, scheme):
    m = model(**CASES[case])
    g = StaggeredGrid(m, 40)
    fast, clar = Stepper(g, scheme=scheme), Stepper(g, scheme=scheme, solver="clarabel")
    torque = lambda t: -min(2 * t, 1.2)
    dt = 4e-3
    states = trajectory_states(fast, 500, dt, torque, impedance=0.3)
    worst = 0.0
    for k in range(0, 500, 7):       # the same step from the same states by both paths
        s = states[k]
        a = fast.step(s, s.t + dt, torque(s.t + dt), impedance=0.3)
        b = clar.step(s, s.t + dt, torque(s.t + dt), impedance=0.3)
        worst = max(worst, np.max(np.abs(a.v - b.v)), np.max(np.abs(a.x - b.x)))
    print(f"{case}, {scheme}: max |fast - clarabel| = {worst:.2e}")
    assert worst <= 1e-7
    # the trajectory passes through sticking and sliding of the bit
    y = np.array([s.y for s in states])
    assert np.any(y == 0.0) and np.any(np.abs(y) > 0.05)


@pytest.mark.parametrize("fd", [None, ArctanFriction(0.3), Coulomb(0.05, 0.02), RegularisedCoulomb(0.05, 1e-3),
                                Stribeck(0.08, 0.05, 0.1, 0.4)], ids=repr)
@pytest.mark.parametrize("bit", [Coulomb(0.5, 0.1), Stribeck(0.6, 0.4, 0.2), PaperBitFriction()], ids=repr)
def test_step_solves_the_inclusion(bit, fd):
    """Every step returns v with H v + h ∂Φ(v) ∋ r: selected torques lie in F(v), and the
    momentum balance of the scheme holds with them."""
    m = model(bit=bit, fd=fd)
    g = StaggeredGrid(m, 30)
    st = Stepper(g)
    states = trajectory_states(st, 300, 5e-3, lambda t: -min(t, 1.0) * 1.5)
    worst = max(inclusion_defect(g, s, 5e-3, st) for s in states[1:])
    vmax = max(np.max(np.abs(s.v)) for s in states)
    assert worst <= 1e-12 * (1 + vmax)
    # momentum balance of the bit: (J_h/Γ)(y_k − y_{k−1}) = −h σ_{N−1,k} − (h/Γ) fe_k
    s0, s1 = states[-2], states[-1]
    h = s1.t - s0.t
    sig = g.G_c[-1] * s1.x[g.N - 1]
    assert g.J / g.Gamma * (s1.y - s0.y) == pytest.approx(-h * sig - h / g.Gamma * s1.fe, abs=1e-12)


def test_fixed_point_path_for_smooth_lipschitz_friction_matches_newton():
    """Table 1's 0.3·arctan at small h takes the contraction (fixed-point) path; it must give the
    Newton solution."""
    g = StaggeredGrid(model(fd=ArctanFriction(0.3)), 40)
    st = Stepper(g)
    states = trajectory_states(st, 200, 1e-3, lambda t: -min(10 * t, 1.0))
    F = st.factor(1e-3)
    assert F.data("picard_q") < 0.05
    s = states[-1]
    a = st.step(s, s.t + 1e-3, -1.0)
    r = F.mass * s.v                       # rebuild the step's right-hand side and run Newton on it
    sig = g.G_c * s.x[:g.N]
    r[0] += 1e-3 * sig[0]
    r[1:g.N] -= 1e-3 * (sig[:-1] - sig[1:])
    r[g.N] -= 1e-3 * sig[-1]
    r[0] -= 1e-3 * (-1.0)
    v_newton, _, _ = st.friction.solve_banded(F, r, s.v)
    np.testing.assert_allclose(a.v, v_newton, atol=1e-13)


def test_step_is_pure():
    g = StaggeredGrid(model(fd=ArctanFriction()), 20)
    st = Stepper(g, scheme="theta")
    s = st.initial_state(u0=-0.3)
    s = st.step(s, 0.01, -0.5)
    x, v = s.x.copy(), s.v.copy()
    a = st.step(s, 0.02, -0.7, impedance=1.0)
    b = st.step(s, 0.02, -0.7, impedance=1.0)
    np.testing.assert_array_equal(s.x, x)
    np.testing.assert_array_equal(s.v, v)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.traction == pytest.approx(1.0 * a.z - 0.7)


def test_impedance_is_implicit_in_the_top_velocity():
    """σ_top = κ z_k + u_k: the step with impedance κ and input u equals the step without
    impedance and input κ z_k + u_k (fixed point), and the top impedance absorbs energy."""
    g = StaggeredGrid(model(), 25)
    st = Stepper(g)
    s = trajectory_states(st, 50, 1e-2, lambda t: -1.0)[-1]
    a = st.step(s, s.t + 1e-2, -0.4, impedance=2.0)
    b = st.step(s, s.t + 1e-2, 2.0 * a.z - 0.4, impedance=0.0)
    np.testing.assert_allclose(a.v, b.v, atol=1e-13)


def test_theta_half_is_second_order_in_time_on_a_linear_string():
    """No friction, smooth compatible input: θ = 1/2 converges at order 2 in Δt (fixed grid),
    implicit Euler at order 1.  (With friction, which θ treats fully implicitly, θ = 1/2 is
    first order: measured 1.04 with a viscous bit.)"""
    g = StaggeredGrid(model(bit=Coulomb(0.0, 0.0)), 20)
    torque = lambda t: -np.sin(t) ** 4
    T = 2.0

    def final(scheme, n):
        st = Stepper(g, scheme=scheme)
        s = st.initial_state(u0=torque(0.0))
        for k in range(1, n + 1):
            s = st.step(s, k * T / n, torque(k * T / n))
        return s.x

    ref = final("theta", 8192)
    for scheme, order in (("theta", 2.0), ("euler", 1.0)):
        errs = [g.X.norm(final(scheme, n) - ref) for n in (128, 256, 512)]
        obs = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
        print(f"{scheme}: errors {errs}, observed orders {obs}")
        assert np.all(np.abs(obs - order) < 0.25)


def test_non_monotone_bit_step_restriction():
    law = PaperBitFriction()
    # soft string: J/h + Γ G/c = 0.01/0.1 + 0.01 = 0.11 < gamma ≈ 0.71  -> error naming dt and gamma
    m = model(bit=law, density=0.01, shear_modulus=0.01, bit_inertia=0.01)
    g = StaggeredGrid(m, 20)
    st = Stepper(g)
    s = st.initial_state()
    with pytest.raises(ValueError, match=r"dt=0\.1.*gamma=0\.70"):
        st.step(s, 0.1, -1.0)
    # J/h + ΓG/c = 0.01/0.005 + 0.01 = 2.01 > gamma: fine
    s1 = st.step(s, 0.005, -1.0)
    assert np.isfinite(s1.y)
    # the discrete condition 1 - h g_N gamma/Γ > 0 versus its characteristic form J_h/h + Γ G/c > gamma
    for h in (0.005, 0.01, 0.02, 0.05):
        F = st.factor(h) if 1 - h * law.gamma / (g.J / 1.0 + h * 0.01) > 0 else None
        if F is not None:
            approx = 1.0 / (g.J / g.Gamma + h * np.sqrt(0.01 * 0.01))
            assert F.gN == pytest.approx(approx, rel=0.1)
    # Stribeck: gamma = 4; J/h + 1 > 4 needs h < 1/3
    st2 = Stepper(StaggeredGrid(model(bit=Stribeck(1.0, 0.6, 0.1)), 10))
    with pytest.raises(ValueError, match="gamma=4"):
        st2.step(st2.initial_state(), 0.5, 0.0)
    assert np.isfinite(st2.step(st2.initial_state(), 0.1, 0.0).y)


def test_newton_failure_raises_with_reason():
    g = StaggeredGrid(model(fd=RegularisedCoulomb(0.5, 1e-3)), 20)   # stiff: Newton, not fixed point
    st = Stepper(g, newton_maxiter=1, admm_rounds=0)
    s = st.initial_state()
    with pytest.raises(StepSolveError, match="semismooth Newton failed and 0 ADMM iterations"):
        st.step(s, 0.05, -1.0)
    # with the globalisation the same step succeeds and matches the default stepper
    a = Stepper(g, newton_maxiter=1).step(s, 0.05, -1.0)
    np.testing.assert_allclose(a.v, Stepper(g).step(s, 0.05, -1.0).v, atol=1e-12)


@pytest.mark.parametrize("kw, match", [
    (dict(scheme="rk4"), "scheme"), (dict(solver="cvx"), "solver"), (dict(scheme="theta", theta=0.3), "theta"),
])
def test_bad_stepper_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        Stepper(StaggeredGrid(model(), 5), **kw)


def test_bad_step_arguments():
    st = Stepper(StaggeredGrid(model(), 5))
    s = st.initial_state()
    with pytest.raises(ValueError, match="t_new"):
        st.step(s, 0.0, 1.0)
    with pytest.raises(ValueError, match="u_new"):
        st.step(s, 0.1, np.nan)
    with pytest.raises(ValueError, match="impedance"):
        st.step(s, 0.1, 0.0, impedance=-1.0)
    with pytest.raises(ValueError, match="conic potential"):
        Stepper(StaggeredGrid(model(fd=ArctanFriction()), 5), solver="clarabel")
    with pytest.raises(ValueError, match="x0"):
        st.initial_state(x0=np.zeros(3))


@pytest.mark.parametrize("scheme, impedance", [("euler", 0.0), ("theta", 0.7)])
def test_step_equals_the_resolvent_of_the_monotone_layer(scheme, impedance):
    """The eliminated velocity problem is the resolvent of the full operator: the fast step agrees
    with monotone's general resolvent (I + h(θD + θκK + B))⁻¹ on the energy space X."""
    pytest.importorskip("monotone.solvers.dispatch")
    m = model(fd=Coulomb(0.05, 0.02))
    g = StaggeredGrid(m, 16)
    fast, mono = Stepper(g, scheme=scheme), Stepper(g, scheme=scheme, solver="monotone")
    dt = 1e-2
    states = trajectory_states(fast, 150, dt, lambda t: -min(t, 1.0), impedance=impedance)
    worst = 0.0
    for s in states[::15]:
        a = fast.step(s, s.t + dt, -1.0, impedance=impedance)
        b = mono.step(s, s.t + dt, -1.0, impedance=impedance)
        worst = max(worst, np.max(np.abs(a.x - b.x)))
    assert worst <= 1e-7


def test_large_steps_with_strong_set_valued_distributed_friction():
    """Δt = 1 on 60 cells (H dominated by stiffness) with strong Coulomb F_d: plain semismooth
    Newton cycles here; the ADMM-globalised restart must still solve every step exactly."""
    m = model(fd=Coulomb(1.99, 0.035))
    g = StaggeredGrid(m, 60)
    st = Stepper(g)
    rng = np.random.default_rng(0)
    s = st.initial_state()
    its, worst = [], 0.0
    for k in range(1, 60):
        s = st.step(s, s.t + 1.0, 3 * np.sin(3.5 * k) + 0.5 * rng.normal())
        its.append(s.iterations)
        worst = max(worst, inclusion_defect(g, s, 1.0, st) / (1 + np.max(np.abs(s.v))))
    assert worst <= 1e-12
    assert max(its) > st.newton_maxiter          # the globalisation was exercised
    assert np.sum(s.v == 0.0) > 0                # nodes stick exactly


from hypothesis import given, settings, strategies as st_  # noqa: E402


@settings(deadline=None, max_examples=30)
@given(seed=st_.integers(0, 2 ** 31 - 1), h=st_.floats(1e-3, 0.5), u=st_.floats(-3, 3),
       kappa=st_.sampled_from([0.0, 1.0]), which=st_.sampled_from(["bit", "coulomb_fd", "arctan_fd"]))
def test_implicit_euler_step_is_firmly_nonexpansive_in_the_energy_space(seed, h, u, kappa, which):
    """x_{k−1} ↦ x_k is the resolvent (I + hA)⁻¹ of a maximal monotone A in X (shifted by h b u):
    ⟨x_k − x'_k, x_{k−1} − x'_{k−1}⟩_X >= ‖x_k − x'_k‖²_X for monotone friction laws."""
    fd = {"bit": None, "coulomb_fd": Coulomb(0.2, 0.05), "arctan_fd": ArctanFriction(0.3)}[which]
    g = StaggeredGrid(model(fd=fd), 12)
    st = Stepper(g)
    rng = np.random.default_rng(seed)
    X = g.X
    x1, x2 = rng.standard_normal(g.dim), 0.3 * rng.standard_normal(g.dim)
    s1, s2 = st.initial_state(x0=x1), st.initial_state(x0=x2)
    a, b = st.step(s1, h, u, impedance=kappa), st.step(s2, h, u, impedance=kappa)
    d = a.x - b.x
    assert X.inner(d, x1 - x2) >= X.inner(d, d) - 1e-10 * (1 + X.inner(x1 - x2, x1 - x2))
