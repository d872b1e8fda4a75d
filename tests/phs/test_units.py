"""The step's convergence test is units-free: the same system written in other units takes the
same iterations and gives the same iterates to rounding (monotone.phs.PHSStepper with the banded
engine's ``units_free`` rows test).

A change of units that keeps the state x and scales the co-energy y = Hx by α (H → αH) is, for
the PDE ∂ₜx = P₁∂ξ(Hx) − F(y), the change of time unit t → t/α with the laws F → αF(·/α)
(Coulomb(level, viscous) → Coulomb(α·level, viscous)), the effort inputs u → αu and the step
h → h/α: then y_k → α y_k exactly in exact arithmetic.  With α = 1e-6 and 1e6 the absolute floor
of the former test (tol·(1 + max|b|/H_jj), the 1 a velocity in the caller's units) would have
decided differently."""
import numpy as np
import pytest

from monotone import Coulomb
from monotone.phs import Effort, PHSStepper, PortHamiltonianSystem, Relation, StaggeredPHS


def _string(alpha: float):
    P1 = np.array([[0.0, 1.0], [1.0, 0.0]])
    H = alpha * np.diag([3.0, 0.5])
    return PortHamiltonianSystem(P1, H, 1.0, left=[Effort(True)], right=[Relation(Coulomb(alpha * 0.4, 0.05))],
                                 distributed={1: lambda x: Coulomb(alpha * (0.05 + 0.1 * x), 0.02)})


@pytest.mark.parametrize("alpha", [1e-6, 1e6])
def test_the_same_system_in_other_units_takes_the_same_iterates(alpha):
    N, h, n = 40, 0.02, 300
    runs = {}
    for a in (1.0, alpha):
        d = StaggeredPHS(_string(a), N)
        st = PHSStepper(d, 1.0, solver="banded")
        assert st.factor(h / a).inc is not None                   # the banded engine solves the step
        y = a * d.state(flow=lambda x: np.array([np.cos(3.0 * x)]))
        ys, its = [y / a], []
        for k in range(1, n):
            u_old, u_new = a * 0.8 * np.sin(0.05 * (k - 1)), a * 0.8 * np.sin(0.05 * k)
            y, f, it = st.step(y, [u_old], [u_new], h / a)
            ys.append(y / a)
            its.append(it)
        runs[a] = (np.array(ys), np.array(its))
    (Y1, it1), (Ya, ita) = runs[1.0], runs[alpha]
    assert np.array_equal(it1, ita)                              # the same decisions, step by step
    assert it1.sum() > n                                         # (the engine did iterate)
    assert np.abs(Ya - Y1).max() <= 1e-12 * np.abs(Y1).max()
