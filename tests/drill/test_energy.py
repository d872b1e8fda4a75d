"""Discrete energy: conservation (θ = 1/2, no friction, no input), monotone decay (implicit
Euler), the discrete dissipation inequality with friction and input at every step, and the
balance stored = supplied − friction − numerical with numerical = Σ ½‖x_k − x_{k−1}‖² (Euler)."""
import numpy as np
import pytest

import drill
from drill import DrillString, Section
from drill.model.friction import ArctanFriction, Coulomb, RegularisedCoulomb
from drill.numerics.grid import StaggeredGrid


def free_string(**kw):
    """No friction at all (F_e = F_d = 0), nonzero smooth initial data."""
    args = dict(length=1.0, density=1.0, shear_modulus=1.0, bit_inertia=1.0, Gamma=1.0,
                bit_friction=Coulomb(0.0, 0.0), initial_strain=lambda x: np.cos(3 * x),
                initial_velocity=lambda x: np.sin(2 * x) + 0.5)
    args.update(kw)
    return DrillString(**args)


def state_increments(r, model, cells):
    """½‖x_k − x_{k−1}‖²_X from the stored fields (independent of the energy bookkeeping)."""
    g = StaggeredGrid(model, cells)
    xs = np.array([g.state(v, tau) for v, tau in zip(r.fields["velocity"], r.fields["tau"])])
    d = np.diff(xs, axis=0)
    return 0.5 * np.einsum("ij,j,ij->i", d, g.X.weights, d)


@pytest.mark.parametrize("make", [free_string,
                                  lambda: free_string(density=lambda x: 1 + x, shear_modulus=lambda x: 2 + np.sin(x)),
                                  lambda: DrillString.from_sections([Section(0.6, 1.0, 1.0), Section(0.4, 4.0, 3.0)],
                                                                    1.0, 1.5, Coulomb(0.0, 0.0),
                                                                    initial_velocity=1.0)])
def test_theta_half_conserves_energy_without_friction_and_input(make):
    m = make()
    r = drill.simulate(m, torque=None, T=4.0, dt=2e-3, cells=60, scheme="theta")
    E = r.energy.stored
    assert E[0] > 0.1
    assert np.max(np.abs(E - E[0])) <= 1e-12 * E[0]
    assert np.max(np.abs(r.energy.numerical_dissipation)) <= 1e-12 * E[0]


def test_implicit_euler_dissipates_monotonically_without_friction():
    m = free_string()
    r = drill.simulate(m, T=4.0, dt=2e-3, cells=60, store_fields=True)
    E = r.energy.stored
    dE = np.diff(E)
    assert np.all(dE <= 1e-15 * E[0])
    assert E[-1] < 0.99 * E[0]                       # it really dissipates
    # the dissipated amount is exactly Σ ½‖x_k − x_{k−1}‖² (energy identity of the scheme)
    np.testing.assert_allclose(np.diff(r.energy.numerical_dissipation), state_increments(r, m, 60),
                               rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("fd", [None, ArctanFriction(0.3), Coulomb(0.05, 0.02)], ids=repr)
def test_dissipation_inequality_with_friction_every_step(fd):
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5, 0.1), distributed_friction=fd,
                    initial_velocity=lambda x: 0.3 * x)
    r = drill.simulate(m, torque=lambda t: -1.2 * np.sin(2 * t), T=6.0, dt=4e-3, cells=50, store_fields=True)
    en = r.energy
    dE, dS, dF = np.diff(en.stored), np.diff(en.supplied), np.diff(en.dissipated_friction)
    scale = max(1.0, np.max(en.stored))
    assert np.all(dF >= -1e-14 * scale)                          # friction only dissipates
    assert np.all(dE <= dS + 1e-13 * scale)                      # E_k − E_{k−1} <= −h u_k z_k
    assert np.max(dF) > 1e-4                                     # friction was active
    assert np.any(np.abs(dS) > 1e-4)                             # input was active
    np.testing.assert_allclose(np.diff(en.numerical_dissipation), state_increments(r, m, 50),
                               rtol=1e-7, atol=1e-13 * scale)
    assert np.max(np.abs(en.residual())) <= 1e-12 * scale


def test_theta_scheme_energy_with_input_and_friction_is_accounted():
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, RegularisedCoulomb(0.5, 0.05), distributed_friction=ArctanFriction(0.3))
    r = drill.simulate(m, torque=lambda t: -min(t, 1.0), T=5.0, dt=5e-3, cells=50, scheme="theta")
    en = r.energy
    # θ = ½: the numerical dissipation is −(h/2)Σ⟨x_k − x_{k−1}, f_k⟩, small compared to the friction
    assert abs(en.numerical_dissipation[-1]) <= 1e-2 * en.dissipated_friction[-1]
    assert np.all(np.diff(en.dissipated_friction) >= 0)
