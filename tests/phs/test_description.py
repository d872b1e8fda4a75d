"""monotone.phs.description: parameter validation (messages name the parameter) and the
admissibility of boundary configurations (Le Gorrec–Zwart–Maschke: W_B full rank, W_B Σ W_Bᵀ ⪰ 0)."""
import numpy as np
import pytest

from monotone import Coulomb, NormalCone
from monotone.phs import (Capacitor, Effort, Flow, LinearPort, PortHamiltonianSystem, Relation, check_boundary_form,
                          piecewise_constant)

P1 = [[0.0, 1.0], [1.0, 0.0]]


def wave(**kw):
    args = dict(left=[Effort()], right=[Relation(Coulomb(1.0))])
    args.update(kw)
    return PortHamiltonianSystem(P1, np.diag([2.0, 0.5]), 1.0, **args)


def test_a_valid_wave_system():
    s = wave()
    assert s.n == 2 and s.k == 1 and s.m == 1
    assert s.cell_vars == [0] and s.node_vars == [1]
    assert s.admissibility()["ok"]


@pytest.mark.parametrize("kw, match", [
    (dict(P1=[[0.0, 1.0], [2.0, 0.0]]), "P1 must be symmetric"),
    (dict(P1=[[0.0, 0.0], [0.0, 0.0]]), "P1 must be invertible"),
    (dict(P1=[[1.0, 0.0], [0.0, -1.0]]), "P1 must pair the variables"),
    (dict(P0=[[0.0, 1.0], [1.0, 0.0]]), "P0 must be skew"),
    (dict(H=np.diag([2.0, -1.0])), r"H must be positive definite: H\[1, 1\]"),
    (dict(H=[[2.0, 0.1], [0.1, 1.0]]), "H must be diagonal"),
    (dict(H=lambda x: np.diag([1.0, np.nan])), "H must be finite"),
    (dict(length=-1.0), "length must be finite and > 0"),
    (dict(left=None), "left must give one port per pair"),
    (dict(right=[Effort(), Effort()]), "right must give exactly one port per pair"),
    (dict(right=["free"]), r"right\[0\] must be an Effort"),
    (dict(nodes=[0, 1]), "nodes must contain exactly one variable of each pair"),
    (dict(distributed={0: Coulomb(1.0)}), "distributed: variable 0 is not a node variable"),
    (dict(distributed={1: 3.0}), "distributed: a law must be a monotone.ScalarLaw"),
])
def test_bad_parameters_are_named(kw, match):
    args = dict(P1=P1, H=np.diag([2.0, 0.5]), length=1.0, left=[Effort()], right=[Flow(False)])
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        PortHamiltonianSystem(args.pop("P1"), args.pop("H"), args.pop("length"), **args)


@pytest.mark.parametrize("make, match", [
    (lambda: Relation(Coulomb(1.0), factor=-1.0), "factor must be finite and > 0"),
    (lambda: Relation(3.0), "law must be a monotone.ScalarLaw"),
    (lambda: Effort(mass=-1.0), "Effort: mass must be finite and >= 0"),
    (lambda: Capacitor(0.0), "Capacitor: capacitance must be finite and > 0"),
])
def test_bad_ports_are_named(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_boundary_form_theory():
    # e = -r f (a resistor, r >= 0) is dissipative; r < 0 supplies energy; [0, 0] has rank 0
    assert check_boundary_form([[2.0, 1.0]]).ok
    rep = check_boundary_form([[-2.0, 1.0]])
    assert not rep.ok and "supplies energy" in rep.reason and rep.min_eig == pytest.approx(-4.0)
    rep = check_boundary_form([[1.0, 0.0, 1.0, 0.0], [1.0, 0.0, 1.0, 0.0]])
    assert not rep.ok and "rank 1 < 2" in rep.reason
    # a lossless coupling of two ports: f1 = e2, f2 = -e1 (gyrator): W Σ Wᵀ = 0
    W = [[1.0, 0.0, 0.0, -1.0], [0.0, 1.0, 1.0, 0.0]]
    assert check_boundary_form(W).ok


def test_an_energy_generating_port_is_refused_with_the_reason():
    with pytest.raises(ValueError, match="refused: .*supplies energy"):
        wave(right=[LinearPort(-1.0, 1.0)])
    # the same row with the dissipative sign is a resistor
    s = wave(right=[LinearPort(2.0, 1.0)])
    assert isinstance(s.right[0], Relation) and s.right[0].law.viscous == 2.0
    assert wave(right=[LinearPort(1.0, 0.0)]).right[0] == Flow(False)


def test_non_monotone_port_law_is_noted():
    from monotone import MonotoneFunction

    class Stribeck(Coulomb):
        monotone = False
        gamma = 0.5
    s = wave(right=[Relation(Stribeck(1.0))])
    rep = s.admissibility()
    assert rep["ok"] and "not monotone" in rep["notes"][0]


def test_piecewise_constant_H_sets_the_breakpoints():
    H = piecewise_constant([0.0, 0.3, 1.0], [[2.0, 0.5], [4.0, 1.0]])
    s = PortHamiltonianSystem(P1, H, 1.0, left=[Effort()], right=[Flow(False)])
    assert np.allclose(s.breakpoints, [0.0, 0.3, 1.0])
    assert s.H_at(0.5)[0, 0, 0] == 4.0
    with pytest.raises(ValueError, match="breakpoints must run from 0 to length"):
        PortHamiltonianSystem(P1, H, 2.0, left=[Effort()], right=[Flow(False)])
