"""Operator axioms of the θ = 1 step (hypothesis): with the inputs held at 0 one step of
PHSStepper is the resolvent J = (I + h(D + B))⁻¹ of the maximal monotone D + B in the energy
space, hence firmly nonexpansive there, ‖Jx − Jy‖² <= ⟨Jx − Jy, x − y⟩ (dot tests on random
pairs); non-monotone laws (F + γI monotone, a Stribeck bit and distributed Stribeck friction)
step where the banded engine's condition holds and are refused with the reason where it fails."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from drill.model.friction import Stribeck
from monotone import Coulomb, NormalCone, Relay
from monotone.phs import Capacitor, Effort, Flow, PHSStepper, PortHamiltonianSystem, Relation, StaggeredPHS
from monotone.phs.examples.timoshenko import timoshenko_beam


def _systems():
    P1 = [[0.0, 1.0], [1.0, 0.0]]
    H = lambda x: np.array([np.diag([2.0 + np.sin(3 * s), 0.5 + 0.2 * s]) for s in np.atleast_1d(x)])
    return [
        StaggeredPHS(PortHamiltonianSystem(P1, H, 1.0, left=[Effort(mass=0.2)], right=[Relation(Coulomb(0.3, 0.1), mass=0.4)],
                                           distributed={1: Relay(-0.2, 0.2)}), 12),
        StaggeredPHS(PortHamiltonianSystem(P1, H, 1.0, left=[Flow()], right=[Relation(NormalCone(0.0, np.inf))]), 12),
        StaggeredPHS(PortHamiltonianSystem(P1, H, 1.0, left=[Effort()], right=[Capacitor(0.3, NormalCone(-np.inf, 0.1))]), 12),
        StaggeredPHS(timoshenko_beam(damper=300.0), 8),
    ]


SYSTEMS = _systems()


@settings(max_examples=40, deadline=None)
@given(which=st.integers(0, len(SYSTEMS) - 1), seed=st.integers(0, 2 ** 31 - 1),
       logh=st.floats(-6.0, -1.0), scale=st.floats(0.01, 100.0))
def test_the_step_is_firmly_nonexpansive(which, seed, logh, scale):
    d = SYSTEMS[which]
    A = np.concatenate([d.A_Q, d.A_P])
    rng = np.random.default_rng(seed)
    x, y = (scale * rng.standard_normal(d.dim) / np.sqrt(A) for _ in range(2))   # O(scale) energies
    if which == 1:           # the valve's flow >= 0: start inside dom B (the resolvent is defined everywhere anyway)
        x[-1], y[-1] = abs(x[-1]), abs(y[-1])
    st_ = PHSStepper(d, 1.0, tol=1e-14)
    h = 10.0 ** logh
    zero = np.zeros(d.m)
    Jx, Jy = st_.step(x, zero, zero, h)[0], st_.step(y, zero, zero, h)[0]
    dJ, dx = Jx - Jy, x - y
    lhs, rhs = float(np.dot(A * dJ, dJ)), float(np.dot(A * dJ, dx))
    assert lhs <= rhs + 1e-9 * float(np.dot(A * dx, dx))


def test_non_monotone_laws_step_and_are_refused_beyond_the_step_condition():
    bit = Stribeck(1.0, 0.6, 0.1)                        # γ = 4
    s = PortHamiltonianSystem([[0, 1], [1, 0]], np.diag([1.0, 1.0]), 1.0, left=[Effort()],
                              right=[Relation(bit, factor=1.0, mass=0.05)], distributed={1: Stribeck(0.05, 0.03, 0.1)})
    assert "not monotone" in s.admissibility()["notes"][0]
    d = StaggeredPHS(s, 20)
    tr = PHSStepper(d).simulate(lambda t: -2.0 * np.sin(3 * t), np.zeros(d.dim), np.linspace(0.0, 3.0, 301))
    assert tr.balance_residual.max() <= 1e-12
    assert np.all(np.isfinite(tr.values))
    with pytest.raises(ValueError, match="not positive definite|reduce"):
        PHSStepper(d).factor(5.0)                        # H − h W diag(γ) indefinite: refused, not a wrong answer


def test_a_non_monotone_port_law_alone_is_refused_beyond_the_step_condition():
    s = PortHamiltonianSystem([[0, 1], [1, 0]], np.diag([1.0, 1.0]), 1.0, left=[Effort()],
                              right=[Relation(Stribeck(1.0, 0.6, 0.1), mass=0.05)])
    d = StaggeredPHS(s, 20)
    assert np.isfinite(PHSStepper(d).step(np.zeros(d.dim), [0.0], [-2.0], 0.01)[0]).all()
    with pytest.raises(ValueError, match=r"dt=1 is too large for the non-monotone port law Stribeck \(gamma=4\)"):
        PHSStepper(d).step(np.zeros(d.dim), [0.0], [-2.0], 1.0)
