"""Law groups by class and parameters (monotone.laws.batch_laws, as monotone.phs hands the laws of a
discretised system to the banded engine): equal laws given as separate objects, and a law with
array parameters (one value per node), form one group and give the same step as one shared law."""
import numpy as np

from monotone import Coulomb
from monotone.laws import MonotoneFunction, batch_laws
from monotone.phs import Effort, PHSStepper, PortHamiltonianSystem, Relation, StaggeredPHS


def test_two_equal_law_objects_are_one_group():
    a, b = MonotoneFunction(np.tanh), MonotoneFunction(np.tanh)
    assert a is not b
    groups = batch_laws([a, b, a, b])
    assert len(groups) == 1 and np.array_equal(groups[0][1], [0, 1, 2, 3])
    # another function, or another class, stays apart
    assert len(batch_laws([a, MonotoneFunction(np.arctan), b])) == 2
    assert len(batch_laws([Coulomb(0.3, 0.1), Coulomb(0.3, 0.1)])) == 1
    assert len(batch_laws([MonotoneFunction(np.tanh, tol=1e-13), MonotoneFunction(np.tanh, tol=1e-12)])) == 2


def _system(dist):
    P1 = np.array([[0.0, 1.0], [1.0, 0.0]])
    return PortHamiltonianSystem(P1, np.diag([2.0, 1.0]), 1.0, left=[Effort(True)],
                                 right=[Relation(Coulomb(0.3, 0.1))], distributed={1: dist})


def _run(dist, N=30, n=80, h=0.02):
    d = StaggeredPHS(_system(dist), N)
    st = PHSStepper(d, 1.0)
    inc = st.factor(h).inc
    y = d.state(flow=lambda x: np.array([np.sin(2.0 * x)]))
    ys = [y]
    for k in range(1, n):
        y = st.step(y, [np.sin(0.1 * (k - 1))], [np.sin(0.1 * k)], h)[0]
        ys.append(y)
    return inc, np.array(ys)


def test_separate_equal_laws_and_array_laws_give_one_group_and_the_same_steps():
    N = 30
    xi = np.linspace(0.0, 1.0, N + 1)
    shared = MonotoneFunction(np.tanh)
    inc1, Y1 = _run(shared, N)
    inc2, Y2 = _run(lambda x: MonotoneFunction(np.tanh), N)           # a new object at every node
    assert len(inc2._batches) == len(inc1._batches) == 2               # the distributed law, the port's Coulomb
    assert np.abs(Y2 - Y1).max() <= 1e-13 * np.abs(Y1).max()
    # a Coulomb family: as a callable of ξ, and as one law with array parameters (one value per node)
    levels = 0.05 + 0.1 * xi
    inc3, Y3 = _run(lambda x: Coulomb(0.05 + 0.1 * x, 0.1), N)
    inc4, Y4 = _run(Coulomb(levels, 0.1), N)
    assert len(inc3._batches) == len(inc4._batches) == 1             # with the port's Coulomb(0.3, 0.1): one family
    assert np.abs(Y4 - Y3).max() <= 1e-13 * np.abs(Y3).max()


def test_an_array_law_of_the_wrong_size_is_refused():
    import pytest
    with pytest.raises(ValueError, match="one entry per node, N \\+ 1 = 31"):
        StaggeredPHS(_system(Coulomb(np.full(30, 0.1))), 30)
