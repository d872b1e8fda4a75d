"""The optional top-drive rotor J_t (DrillString.top_inertia): J_t z' = G φ_ξ(0⁺) − u lumped into the
mass of node 0 of the staggered grid.  0 is the paper's model exactly; the step stays implicit Euler
of a maximal monotone operator (momentum and energy identities exact)."""
import numpy as np
import pytest

import drill
from drill.model.drill_string import DrillString
from drill.numerics.grid import StaggeredGrid
from monotone import Coulomb
from monotone.laws import Zero


def _string(Jt, law=None, **kw):
    return DrillString(1.0, 1.0, 1.0, 0.5, 1.0, law if law is not None else Zero(), top_inertia=Jt, **kw)


def test_zero_top_inertia_is_the_paper_model():
    a = drill.simulate(_string(0.0, Coulomb(0.3)), torque=lambda t: -min(t, 1.0), T=3.0, dt=0.01, cells=40)
    b = drill.simulate(DrillString(1.0, 1.0, 1.0, 0.5, 1.0, Coulomb(0.3)), torque=lambda t: -min(t, 1.0), T=3.0,
                       dt=0.01, cells=40)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.z, b.z)


@pytest.mark.parametrize("Jt", [0.0, 0.7, 5.0])
def test_momentum_identity_with_a_top_rotor(Jt):
    """F_e = F_d = 0: the discrete angular momentum P_h = J_t z + Σ ρ_j Δ_j v_j + (J/Γ) y changes by
    −h u_k per step exactly (implicit Euler keeps linear invariants), J_t included."""
    m = _string(Jt)
    r = drill.simulate(m, torque=lambda t: -np.sin(3 * t) - 0.5, T=2.0, dt=0.01, cells=30, store_fields=True)
    g = StaggeredGrid(m, 30)
    v = r.fields["velocity"]
    mass = g.rho_n * g.dual
    assert mass[0] == pytest.approx(0.5 / 30 + Jt)
    P = v[:, :-1] @ mass + g.J / g.Gamma * v[:, -1]
    np.testing.assert_allclose(np.diff(P), -0.01 * r.u[1:], rtol=0, atol=1e-12)


def test_energy_balance_with_a_top_rotor():
    """The rotor's ½J_t z² is stored energy: at t = 0 with a rigid rotation ω0 the stored energy is
    ½(J_t + ρℓ + J/Γ)ω0² (node 0 carries J_t), and the balance stored + friction + numerical = supplied
    holds with nonnegative numerical dissipation (implicit Euler)."""
    Jt, w0 = 2.0, 0.8
    m = _string(Jt, Coulomb(0.2), initial_velocity=w0, initial_bit_velocity=w0)
    r = drill.simulate(m, torque=-0.1, T=4.0, dt=0.01, cells=40)
    e = r.energy
    assert e.stored[0] == pytest.approx(0.5 * (Jt + 1.0 + 0.5) * w0 ** 2, rel=1e-12)
    np.testing.assert_allclose(e.stored - e.stored[0] + e.dissipated_friction + e.numerical_dissipation, e.supplied,
                               atol=1e-12)
    assert np.all(np.diff(e.numerical_dissipation) >= -1e-13)


@pytest.mark.parametrize("Jt", [1.0, 3.0])
def test_rotor_on_a_string_exact_solution(Jt):
    """Before the first reflection returns (t < 2ℓ/c = 2) the string at rest is a damper of impedance Z = 1
    at the top: J_t z' = −Z z − u, so under u = −1 from rest z(t) = (1 − e^{−Zt/J_t})/Z.  The PDE
    plant converges to it at first order (printed)."""
    errs = []
    for N in (50, 100, 200):
        r = drill.simulate(_string(Jt), torque=-1.0, T=1.5, dt=1.0 / N, cells=N)
        errs.append(float(np.max(np.abs(r.z - (1.0 - np.exp(-r.t / Jt))))))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    print("top rotor J_t =", Jt, "errors", errs, "orders", orders)
    assert errs[-1] < 0.01 and np.all(orders > 0.9)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), "x"])
def test_bad_top_inertia(bad):
    with pytest.raises(ValueError, match="top_inertia"):
        _string(bad)


def test_exact_formulas_of_the_paper_model_reject_a_top_rotor():
    """The characteristics solvers carry the rotor (tests/drill/test_layered_rotor.py); the delay
    form (3.12') is of the model (1.1) without it."""
    from drill.numerics.characteristics import delay_residual

    m = _string(1.0, Coulomb(0.3))
    r = drill.simulate(m, torque=-0.5, T=1.0, dt=0.01, solver="characteristics")
    with pytest.raises(ValueError, match="top_inertia"):
        delay_residual(r, m)
