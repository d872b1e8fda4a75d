"""Example B: the transmission line with a clamping diode and a capacitive load on monotone.phs
gives today's numbers (experiments/transmission_line.py, hand-built on the BoundaryControlSystem
API): the same load voltage to 1e-12, the same errors against the characteristics solution, the
diode's constraint exact, the energy balance per step, and the observed orders."""
import importlib.util
import pathlib

import numpy as np
import pytest

import monotone as mt
from monotone.phs import PHSStepper, StaggeredPHS
from monotone.phs.examples.transmission_line import characteristics, load_voltage, transmission_line, u_input

ROOT = pathlib.Path(__file__).resolve().parents[2]
T = 6.0


def _script():
    spec = importlib.util.spec_from_file_location("tl_script", ROOT / "experiments" / "transmission_line.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def ref():
    return characteristics(T, 2000)


@pytest.fixture(scope="module")
def runs():
    out = {}
    for N in (10, 20, 40, 80):
        d = StaggeredPHS(transmission_line(), N)
        out[N] = (d, PHSStepper(d).simulate(u_input, np.zeros(d.dim), mt.Partition.uniform(T, int(round(T * N)))))
    return out


def test_same_grid_and_same_numbers_as_the_script(runs):
    mod = _script()
    for N in (10, 40):
        s = mod.transmission_line(N)
        d, tr = runs[N]
        old = s.simulate(mod.u_input, np.zeros(s.n), tr.times)
        # the script's state is (V cells, I nodes, V_L) with weights (CΔξ, LΔ_j, C_L): the same ordering and weights
        assert np.allclose(np.concatenate([d.A_Q[:-1], d.A_P, d.A_Q[-1:]]), s.space.weights, rtol=1e-14, atol=0)
        VL = load_voltage(d, tr.values)
        assert np.abs(VL - old.values[:, -1]).max() <= 1e-12
        assert np.abs(tr.values[:, d.nQ:] - old.values[:, N:2 * N + 1]).max() <= 1e-12


def test_errors_and_orders_against_the_characteristics(runs, ref):
    errors = np.array([mt.Trajectory(tr.times, load_voltage(d, tr.values)[:, None]).sup_distance(ref)
                       for d, tr in runs.values()])
    # today's script (docs/tutorial_boundary_control.md, reference M = 2000): 0.648, 0.415, 0.252, 0.141
    assert errors == pytest.approx([0.6478644, 0.4150184, 0.2521677, 0.1412687], rel=1e-6)
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all(orders > 0.6) and orders[-1] > 0.8      # between the Crandall–Liggett 1/2 and 1


def test_diode_exact_and_energy_balance(runs):
    d, tr = runs[80]
    VL = load_voltage(d, tr.values)
    assert VL.max() <= 1.2 and VL.max() == pytest.approx(1.2, abs=1e-12)
    i_d = tr.selections[:, 0]                             # the diode current the step selected
    assert i_d.min() >= -1e-12 and np.abs(i_d[VL[1:] < 1.2]).max() <= 1e-12
    assert tr.balance_residual.max() <= 1e-12
    assert tr.dissipated.sum() > 0 and tr.numerical.sum() > 0
    assert tr.supplied.sum() == pytest.approx(tr.energy[-1] + tr.dissipated.sum() + tr.numerical.sum(), rel=1e-10)


def test_prop_2_9(runs):
    d, _ = runs[20]
    assert d.boundary_control_system().check().ok
