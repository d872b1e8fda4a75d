"""Two port relations after the Schur complement (monotone.phs.scheme.TwoPorts): the nested exact
solve of M y + Λ F(y) ∋ c agrees with the banded engine on the 2 × 2 problem and satisfies the
inclusion with the selection in F(y); a four-field system with relations at both pairs of one end
steps as the banded engine on the whole kept class does."""
import numpy as np
from hypothesis import given, settings, strategies as st

from monotone import Coulomb
from monotone.laws import DeadZone, MonotoneFunction, NormalCone, Relay, Saturation
from monotone.phs import Effort, Flow, PHSStepper, PortHamiltonianSystem, Relation, StaggeredPHS
from monotone.phs.scheme import TwoPorts
from monotone.solvers.banded import BandedInclusion

LAWS = [Coulomb(0.4), Coulomb(0.2, 0.3), NormalCone(-0.3, 0.5), NormalCone(0.0, np.inf), Relay(-0.2, 0.7),
        Saturation(0.5, 2.0), DeadZone(0.3, 1.5), MonotoneFunction(np.tanh)]


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), i=st.integers(0, len(LAWS) - 1), j=st.integers(0, len(LAWS) - 1),
       coupling=st.floats(-0.999, 0.999), scale=st.sampled_from([1.0, 1e-6, 1e6]))
def test_two_ports_solve_the_inclusion(seed, i, j, coupling, scale):
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.1, 10.0, 2)
    M = np.array([[d[0], coupling * np.sqrt(d[0] * d[1])], [coupling * np.sqrt(d[0] * d[1]), d[1]]])
    lam = rng.uniform(0.01, 3.0, 2)
    c = scale * rng.standard_normal(2) * 3.0
    laws = [LAWS[i], LAWS[j]]
    tp = TwoPorts(M, laws, lam)
    y, n = tp.solve(c, scale * rng.standard_normal(2))
    assert n <= TwoPorts.MAX_EVAL
    # the inclusion: f = (c − M y)/Λ ∈ F(y)
    f = (c - M @ y) / lam
    tolf = 1e-13 * (np.abs(c).max() + np.abs(M @ y).max()) / lam.min()
    if not all(l.exact_resolvent for l in laws):      # MonotoneFunction: its resolvent to 1e-13 (1 + |x|)
        tolf += 1e-12 * M.max() / lam.min()
    for k in range(2):
        lo, hi = laws[k].bounds(np.array([y[k]]))
        assert lo[0] - tolf <= f[k] <= hi[0] + tolf
    # the banded engine on the same 2 × 2 problem: the same point to 1e-9 (the engine's own answer is the
    # less exact one where they differ most: inclusion residual 1e-9 of F's scale against 1e-16, with
    # two saturations strongly coupled)
    ref = BandedInclusion([np.diag(M).copy(), np.array([M[0, 1]])], laws, lam, 1.0, tol=1e-15, window=None,
                          max_iter=400, units_free=True).solve(c).value
    ys = max(np.abs(ref).max(), np.abs(c).max() / M.diagonal().min(), 1e-300)
    assert np.abs(y - ref).max() <= 1e-9 * ys


def _four_field():
    P1 = np.zeros((4, 4))
    P1[0, 1] = P1[1, 0] = 1.0
    P1[2, 3] = P1[3, 2] = 2.0
    P0 = np.zeros((4, 4))
    P0[0, 3], P0[3, 0] = -0.7, 0.7
    P0[2, 1], P0[1, 2] = 0.3, -0.3
    H = lambda x: np.diag([1.0 + 0.5 * x, 2.0, 0.5, 1.0 / (1.0 + x)])
    return PortHamiltonianSystem(P1, H, 2.0, P0=P0, left=[Effort(True), Flow(False)],
                                 right=[Relation(Coulomb(0.3, 0.05)), Relation(NormalCone(-0.2, 0.5))])


def test_a_four_field_system_with_two_port_relations_steps_as_the_banded_engine():
    d = StaggeredPHS(_four_field(), 40)
    a, b = PHSStepper(d), PHSStepper(d, solver="banded", max_iter=200)
    assert isinstance(a.factor(0.02).schur[3], TwoPorts)
    ya = yb = np.zeros(d.dim)
    A = np.concatenate([d.A_Q, d.A_P])
    norm = lambda y: np.sqrt(np.sum(A * y * y))
    worst, stuck = 0.0, 0
    for k in range(1, 400):
        u0, u1 = [1.5 * np.sin(0.05 * (k - 1))], [1.5 * np.sin(0.05 * k)]
        ya, fa, _ = a.step(ya, u0, u1, 0.02)
        yb, fb, _ = b.step(yb, u0, u1, 0.02)
        worst = max(worst, norm(ya - yb) / max(norm(yb), 1e-300))
        rel = np.flatnonzero(d.relation_mask)
        stuck += ya[d.nQ + rel[0]] == 0.0
    assert worst <= 1e-10
    assert stuck > 10             # the Coulomb port sticks (exactly) for part of the run
