"""Staggered grid: exact skew-adjointness of D (dot test), consistency with the continuum
operator (3.4), lifting and boundary-control structure (Prop. 2.9), lumped masses."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from drill import DrillString, Section
from drill.model.friction import ArctanFriction, Coulomb
from drill.numerics.grid import StaggeredGrid

MODELS = {
    "uniform": lambda: DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1)),
    "variable": lambda: DrillString(2.0, lambda x: 1.0 + 0.5 * np.sin(3 * x), lambda x: 2.0 + x ** 2, 0.7, 1.3,
                                    Coulomb(0.5, 0.1)),
    "sections": lambda: DrillString.from_sections([Section(0.7, 1.0, 1.0), Section(0.25, 3.0, 2.0),
                                                   Section(0.05, 7.8, 8.0)], 1.0, 2.0, Coulomb(0.5)),
}


@pytest.mark.parametrize("name", list(MODELS))
@settings(deadline=None, max_examples=25)
@given(seed=st.integers(0, 2 ** 31 - 1), cells=st.integers(3, 120))
def test_dot_test_D_is_skew_adjoint(name, seed, cells):
    g = StaggeredGrid(MODELS[name](), cells)
    rng = np.random.default_rng(seed)
    x, y = rng.standard_normal(g.dim), rng.standard_normal(g.dim)
    X = g.X
    lhs = X.inner(x, g.D @ y) + X.inner(g.D @ x, y)
    assert abs(lhs) <= 1e-13 * X.norm(x) * X.norm(g.D @ y)


def test_section_boundaries_are_nodes():
    m = MODELS["sections"]()
    g = StaggeredGrid(m, 60)
    for b in m.breakpoints:
        assert np.min(np.abs(g.xi_nodes - b)) < 1e-14
    # piecewise constant coefficients are exact per cell, lumped masses sum to the total mass
    assert set(np.round(g.G_c, 12)) <= {1.0, 2.0, 8.0}
    total_mass = 0.7 * 1.0 + 0.25 * 3.0 + 0.05 * 7.8
    assert np.sum(g.rho_n * g.dual) + g.bit_half_cell_mass == pytest.approx(total_mass, rel=1e-13)
    assert g.J == pytest.approx(1.0 + 2.0 * g.bit_half_cell_mass)
    with pytest.raises(ValueError, match="cells"):
        StaggeredGrid(m, 2)


def test_bad_cells_raise():
    m = MODELS["uniform"]()
    for bad in (0, -3, 2.5, "ten"):
        with pytest.raises(ValueError, match="cells"):
            StaggeredGrid(m, bad)


@pytest.mark.parametrize("name", ["uniform", "variable"])
def test_D_is_consistent_with_the_continuum_operator(name):
    """On a smooth state in dom(D) (Gτ(0)=0, v(ℓ)=v_b), D x approximates
    (−∂ξ v, −∂ξ(Gτ), Γ Gτ(ℓ)) at second order at interior cells/nodes."""
    m = MODELS[name]()
    ell = m.length
    v = lambda x: np.cos(1.3 * x) + 0.2 * x
    dv = lambda x: -1.3 * np.sin(1.3 * x) + 0.2
    sig = lambda x: np.sin(0.9 * x) * (1 + x)           # σ = Gτ, σ(0) = 0
    dsig = lambda x: 0.9 * np.cos(0.9 * x) * (1 + x) + np.sin(0.9 * x)
    errs = []
    for N in (40, 80, 160):
        g = StaggeredGrid(m, N, lump_bit_mass=False)
        tau = sig(g.xi_cells) / m.shear_modulus(g.xi_cells)
        x = g.state(v(g.xi_nodes), tau)
        Dx = g.D @ x
        e_tau = np.max(np.abs(Dx[:N] + dv(g.xi_cells)))
        e_L = np.max(np.abs(Dx[N + 1:2 * N] + dsig(g.xi_nodes[1:N])))
        errs.append(max(e_tau, e_L))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    print(f"{name}: consistency errors {errs}, orders {orders}")
    assert np.all(orders > 1.7)


def test_lifting_and_boundary_trace():
    g = StaggeredGrid(MODELS["variable"](), 30)
    p = g.lifting()
    # boundary coordinate 1:  D_f p = D p − b·1 = (0, …, 0, Γ)
    Dfp = g.D @ p - g.b
    expect = np.zeros(g.dim)
    expect[-1] = g.Gamma
    np.testing.assert_allclose(Dfp, expect, atol=1e-12)
    # <x, b σ>_X = −z σ : the input supplies −σ z (energy identity of the semi-discrete system)
    rng = np.random.default_rng(1)
    x = rng.standard_normal(g.dim)
    assert g.X.inner(x, g.b) == pytest.approx(-g.velocities(x)[0], rel=1e-13)


def test_state_velocity_round_trip():
    g = StaggeredGrid(MODELS["sections"](), 25)
    rng = np.random.default_rng(2)
    v, tau = rng.standard_normal(26), rng.standard_normal(25)
    x = g.state(v, tau)
    np.testing.assert_allclose(g.velocities(x), v, rtol=1e-14)
    np.testing.assert_allclose(g.strains(x), tau)
    # stored energy = ½ Σ G τ² Δξ + ½ Σ ρΔ v² + ½ J_h v_N²/Γ
    E = 0.5 * np.sum(g.G_c * tau ** 2 * g.dxi) + 0.5 * np.sum(g.rho_n * g.dual * v[:-1] ** 2) \
        + 0.5 * g.J * v[-1] ** 2 / g.Gamma
    assert g.energy(x) == pytest.approx(E, rel=1e-13)


def test_boundary_control_system_prop_2_9():
    pytest.importorskip("monotone.evolution.boundary")
    from monotone.evolution import check_prop_2_9
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1), distributed_friction=ArctanFriction(0.3))
    g = StaggeredGrid(m, 24)
    rep = check_prop_2_9(g.as_boundary_system())
    print(rep)
    assert rep.ok


def test_B_operator_is_the_friction_product():
    pytest.importorskip("monotone.checks")
    from monotone.checks import check_monotone, check_resolvent_inclusion
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1), distributed_friction=Coulomb(0.1, 0.02))
    g = StaggeredGrid(m, 10)
    B = g.B_operator()
    rng = np.random.default_rng(3)
    assert check_monotone(B, rng=rng).passed
    x = rng.standard_normal(g.dim)
    assert check_resolvent_inclusion(B, x, 0.3).passed
    # the L-block images are F_d(L_j/ρ_j), the bit image F_e(L_b/J_h)
    lo, hi = g.B_image_bounds(x)
    v = g.velocities(x)
    assert lo[-1] == pytest.approx(0.5 * np.sign(v[-1]) + 0.1 * v[-1])
