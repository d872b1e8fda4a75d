"""The implicit step's elimination is monotone's :class:`TwoBlockElimination` (issue 26.3): the
step matrix of :class:`StepFactor` against the dense Schur complement of the step operator, and
the stepper's fused in-place formulas (:meth:`StepFactor.rhs`, :meth:`StepFactor.advance`) against
the general right-hand side and back substitution."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from drill.model.drill_string import DrillString
from drill.model.friction import Coulomb
from drill.numerics.grid import StaggeredGrid
from drill.numerics.stepper import Stepper


def _stepper(scheme: str, sections: bool):
    """A string with a top rotor and, if ``sections``, density and shear modulus varying along it."""
    rho = (lambda x: 1.0 + 0.5 * (np.asarray(x) > 0.6)) if sections else 1.0
    G = (lambda x: 2.0 - 1.0 * (np.asarray(x) > 0.3)) if sections else 1.0
    m = DrillString(1.0, rho, G, 0.8, 1.3, Coulomb(0.5, 0.1), distributed_friction=Coulomb(0.2),
                    initial_velocity=lambda x: np.cos(3 * x), initial_bit_velocity=1.0, top_inertia=0.3)
    return Stepper(StaggeredGrid(m, 23), scheme=scheme, theta=0.6)


def _dense_H(st, h, kappa):
    """S⁻¹W2 (I + hθκK22 − (hθ)² D21 D12) S⁻¹ in the velocities, dense (independent of the bands)."""
    g = st.grid
    N, th = g.N, st.theta
    D = g.D.toarray()
    w2 = g.X.weights[N:]
    s = np.concatenate([1.0 / g.rho_n, [1.0 / g.J]])
    K22 = np.zeros((N + 1, N + 1))
    K22[0, 0] = 1.0 / (g.dual[0] * g.rho_n[0])
    inner = np.eye(N + 1) + h * th * kappa * K22 - (h * th) ** 2 * D[N:, :N] @ D[:N, N:]
    return np.diag(1 / s) @ np.diag(w2) @ inner @ np.diag(1 / s)


@pytest.mark.parametrize("scheme", ["euler", "theta"])
@pytest.mark.parametrize("sections", [False, True])
@pytest.mark.parametrize("kappa", [0.0, 0.9])
def test_step_matrix_is_the_schur_complement(scheme, sections, kappa):
    st = _stepper(scheme, sections)
    h = 2e-3
    F = st.factor(h, kappa)
    g = st.grid
    H = np.diag(F.diag) + np.diag(F.off, 1) + np.diag(F.off, -1)
    ref = _dense_H(st, h, kappa)
    assert np.allclose(H, ref, rtol=1e-13, atol=1e-13 * np.abs(ref).max())
    assert np.allclose(F.mass, np.concatenate([g.rho_n * g.dual, [g.J / g.Gamma]]), rtol=1e-14, atol=0)


@pytest.mark.parametrize("scheme", ["euler", "theta"])
@pytest.mark.parametrize("kappa", [0.0, 0.9])
def test_fused_rhs_and_advance_are_the_general_elimination(scheme, kappa):
    """The θ-step x_k = (I + h(θD' + B))⁻¹ x', x' = x − h(1−θ)D x + h b((1−θ)σ⁻ + θu): the stepper's
    r equals TwoBlockElimination.rhs(x', θh) and its τ update equals back(x', v, θh)."""
    st = _stepper(scheme, True)
    g = st.grid
    N, th, h = g.N, st.theta, 3e-3
    F = st.factor(h, kappa)
    el = st.elimination
    rng = np.random.default_rng(7)
    v_old = rng.standard_normal(N + 1)
    tau = rng.standard_normal(N)
    x = g.state(v_old, tau)
    trac_old, u = 0.4, -0.3
    r, sig, d = np.empty(N + 1), np.empty(N), np.empty(N)
    F.rhs(th, tau, v_old, trac_old, u, r, sig, d)
    xp = x - h * (1 - th) * (g.D @ x) + h * g.b * ((1 - th) * trac_old + th * u)
    ref = el.rhs(xp, th * h)
    assert np.allclose(r, ref, rtol=1e-13, atol=1e-13 * np.abs(ref).max())
    v = rng.standard_normal(N + 1)                      # any new velocities: the back substitution
    t2, vbar = tau.copy(), np.empty(N + 1)
    F.advance(th, v, v_old, t2, vbar, d)
    xb = el.back(xp, v, th * h)
    assert np.allclose(t2, xb[:N], rtol=1e-12, atol=1e-13 * np.abs(xb[:N]).max())
    assert np.allclose(xb[N:], g.state(v, t2)[N:], rtol=1e-14, atol=0)
