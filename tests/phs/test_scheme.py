"""monotone.phs.discretise / scheme: the staggered discretisation of random port-Hamiltonian
systems is a boundary control system satisfying Prop. 2.9 (skew D by dot tests, (2.5), 0 ∈ int dom B),
the θ-step through the banded engine agrees with the library's generic resolvent path (direct
and lifted, Lemma 2.8), and the discrete energy balance (EB) holds to 1e-12 at every step."""
import numpy as np
import pytest

from monotone import Coulomb, NormalCone, Partition, Relay, Saturation
from monotone.phs import Capacitor, Effort, Flow, PHSStepper, PortHamiltonianSystem, Relation, StaggeredPHS


def random_system(seed: int, k: int, ports: str):
    rng = np.random.default_rng(seed)
    n = 2 * k
    P1 = np.zeros((n, n))
    kap = rng.choice([-1.0, 1.0], k) * rng.uniform(0.5, 2.0, k)
    for a in range(k):
        P1[2 * a, 2 * a + 1] = P1[2 * a + 1, 2 * a] = kap[a]
    P0 = np.zeros((n, n))
    if k > 1:   # a cell-node coupling (the Timoshenko term)
        c = rng.uniform(0.5, 2.0)
        P0[0, 3], P0[3, 0] = -c, c
    amp = rng.uniform(0.5, 2.0, n)
    H = lambda x: np.array([np.diag(amp * (1.0 + 0.3 * np.sin(3 * s + np.arange(n)))) for s in np.atleast_1d(x)])
    if ports == "relations":
        left = [Effort(True, mass=0.3)] + [Flow(False)] * (k - 1)
        right = [Relation(Coulomb(0.2, 0.5), factor=0.7, mass=0.2)] + [Relation(Relay(-0.3, 0.3))] * (k - 1)
        dist = {1: lambda x: Coulomb(0.1 * (1 + x), 0.2)}
    elif ports == "capacitor":
        left = [Flow(True)] + [Effort(False)] * (k - 1)
        right = [Capacitor(0.4, NormalCone(-np.inf, 0.3))] + [Effort(True)] * (k - 1)
        dist = None
    else:  # lossless
        left = [Effort(True)] + [Flow(True)] * (k - 1)
        right = [Flow(False)] + [Capacitor(0.5)] * (k - 1)
        dist = None
    return PortHamiltonianSystem(P1, H, 1.3, P0=P0, left=left, right=right, distributed=dist)


CASES = [(s, k, p) for s, (k, p) in enumerate([(1, "relations"), (2, "relations"), (1, "capacitor"), (2, "capacitor"),
                                               (1, "lossless"), (2, "lossless")])]


@pytest.mark.parametrize("seed, k, ports", CASES)
def test_prop_2_9_holds_for_the_discretisation(seed, k, ports):
    d = StaggeredPHS(random_system(seed, k, ports), 9)
    rep = d.boundary_control_system().check(samples=16)
    assert rep.ok, str(rep)
    assert rep.skew_defect < 1e-13


@pytest.mark.parametrize("seed, k, ports", CASES)
@pytest.mark.parametrize("theta", [1.0, 0.5])
def test_step_agrees_with_the_generic_resolvent_path(seed, k, ports, theta):
    d = StaggeredPHS(random_system(seed, k, ports), 7)
    bcs = d.boundary_control_system()
    t = Partition.uniform(1.5, 30)
    u = lambda s: np.array([np.sin(2 * s + i) for i in range(d.m)])
    y0 = d.state(effort=lambda x: 0.3 * np.cos(np.arange(k) + x), flow=lambda x: 0.2 * np.sin(np.arange(k) - x))
    tr = PHSStepper(d, theta, tol=1e-14).simulate(u, y0, t)
    X = np.array([d.to_bcs_state(y) for y in tr.values])
    direct = bcs.simulate(u, d.to_bcs_state(y0), t, theta=theta)
    lifted = bcs.simulate(u, d.to_bcs_state(y0), t, theta=theta, lifted=True)
    scale = np.abs(X).max()
    assert np.abs(X - direct.values).max() <= 1e-9 * scale
    assert np.abs(X - lifted.values).max() <= 1e-9 * scale


@pytest.mark.parametrize("seed, k, ports", CASES)
@pytest.mark.parametrize("theta", [1.0, 0.5, 0.7])
def test_energy_balance_every_step(seed, k, ports, theta):
    d = StaggeredPHS(random_system(seed, k, ports), 40)
    u = lambda s: np.array([np.sin(2 * s + i) for i in range(d.m)])
    y0 = d.state(effort=lambda x: 0.3 * np.cos(np.arange(k) + x), flow=lambda x: 0.2 * np.sin(np.arange(k) - x))
    tr = PHSStepper(d, theta, tol=1e-14).simulate(u, y0, Partition.uniform(2.0, 200))
    assert tr.balance_residual.max() <= 1e-12
    if ports == "relations" and theta == 1.0:
        assert np.all(tr.dissipated >= -1e-14)       # implicit Euler: h ȳ·W f_k >= 0 for monotone laws with F(0) ∋ 0


@pytest.mark.parametrize("k", [1, 2])
def test_midpoint_rule_conserves_the_energy_of_the_lossless_system(k):
    d = StaggeredPHS(random_system(4 + k, k, "lossless"), 50)
    y0 = d.state(effort=lambda x: np.cos(np.arange(k) + 2 * x), flow=lambda x: np.sin(np.arange(k) - 3 * x))
    tr = PHSStepper(d, 0.5).simulate(np.zeros((401, d.m)), y0, Partition.uniform(4.0, 400))
    assert np.abs(np.diff(tr.energy)).max() <= 1e-13 * tr.energy[0]
    assert np.all(tr.numerical == 0.0)


def test_H_is_banded_with_half_bandwidth_below_2k():
    for k in (1, 2):
        d = StaggeredPHS(random_system(1, k, "relations"), 30)
        F = PHSStepper(d).factor(0.01)
        assert len(F.bands) - 1 <= 2 * k - 1 + (k > 1)


def test_relations_on_both_classes_are_refused():
    s = PortHamiltonianSystem([[0, 1], [1, 0]], np.eye(2), 1.0, left=[Relation(Coulomb(1.0))],
                              right=[Capacitor(1.0, NormalCone(-1.0, 1.0))])
    with pytest.raises(ValueError, match="relations on both flows"):
        StaggeredPHS(s, 10)


@pytest.mark.parametrize("bad, match", [(0, "cells must be an integer >= 1"), (2.5, "cells must be an integer"),
                                        ("x", "cells must be an integer")])
def test_bad_cells(bad, match):
    s = random_system(0, 1, "relations")
    with pytest.raises(ValueError, match=match):
        StaggeredPHS(s, bad)


def test_bad_theta_and_inputs():
    d = StaggeredPHS(random_system(0, 1, "relations"), 5)
    with pytest.raises(ValueError, match="theta must satisfy"):
        PHSStepper(d, 0.2)
    with pytest.raises(ValueError, match="y0 must be a finite vector"):
        PHSStepper(d).simulate(0.0, np.zeros(3), [0.0, 0.1])
    with pytest.raises(ValueError, match="u must be finite"):
        PHSStepper(d).simulate(lambda t: np.nan, np.zeros(d.dim), [0.0, 0.1])
