"""drill.numerics.phs_plant: a monotone.phs system behind drill's Plant contract, driven by the
controllers of drill.control.  The drill string through the layer gives drill's own closed loops
(PI and the funnel controller, whose funnel inequality is checked); the PI of drill.control
tracks the inlet flow of the water-hammer pipe (check valve at the outlet) and the source
current of the transmission line (whose diode clamps the load), with the tracking error asserted."""
import numpy as np
import pytest

from drill.control.closed_loop import funnel_check, simulate_closed_loop
from drill.control.controllers import PI
from drill import Funnel, FunnelController
from drill.model.drill_string import DrillString, Section
from drill.control.closed_loop import port_hamiltonian_loop as closed_loop
from drill.numerics.phs_plant import PHSPlant
from monotone import Coulomb
from monotone.phs.examples.transmission_line import transmission_line
from monotone.phs.examples.water_hammer import WATER, pipe, smoothstep


@pytest.mark.parametrize("sectioned", [False, True])
def test_pi_on_the_drill_string_through_the_layer_is_drills_loop(sectioned):
    if sectioned:
        ds = DrillString.from_sections([Section(0.6, 2.0, 3.0), Section(0.4, 4.0, 6.0)], 0.5, 1.5, Coulomb(0.4, 0.05),
                                       top_inertia=0.05)
    else:
        ds = DrillString(1.0, 2.0, 3.0, 0.5, 1.5, Coulomb(0.4, 0.05))
    pi = PI(1.0, kp=2.0, ki=1.0)
    a = simulate_closed_loop(ds, pi, T=8.0, dt=0.01, solver="pde")
    b = simulate_closed_loop(ds, pi, T=8.0, dt=0.01, solver=PHSPlant)
    assert b.params["plant"] == "PHSPlant" and b.params["cells"] == a.params["cells"]
    for s in ("y", "z", "u"):
        assert np.abs(getattr(a, s) - getattr(b, s)).max() <= 1e-12 * np.abs(getattr(a, s)).max()


def test_funnel_controller_on_the_drill_string_through_the_layer():
    m = DrillString(1.0, 1.0, 1.0, 1.0, 1.0, Coulomb(0.5))            # bounded F_e: Assumption 4.1 holds
    ctrl = FunnelController(Funnel(8.0, 1.0, 0.1), 5.0, 1.0)
    a = simulate_closed_loop(m, ctrl, T=6.0, dt=1 / 50, solver="pde")
    b = simulate_closed_loop(m, ctrl, T=6.0, dt=1 / 50, solver=PHSPlant)
    assert np.abs(a.y - b.y).max() <= 1e-10 * np.abs(a.y).max()
    chk = funnel_check(b, ctrl.psi, m.delay)
    assert chk.held and chk.ratio_independent < 1.0


def test_pi_tracks_the_inlet_flow_of_the_pipe_with_a_check_valve():
    Z = np.sqrt(WATER["K"] * WATER["rho"])
    target = lambda t: -0.5 * smoothstep(np.asarray(t) / 2.0)     # z = −v(0): the inlet flow ramps to 0.5 m/s
    r = closed_loop(pipe(outlet="check", inlet_input=True), PI(target, kp=Z, ki=2 * Z), T=12.0, dt=0.005, cells=100)
    e = np.abs(r.e)
    windows = [e[(r.t > a) & (r.t <= a + 2)].max() for a in range(2, 12, 2)]
    assert np.all(np.diff(windows) < 0) and windows[-1] < 0.015  # the tracking error decays (0.16 → 0.012)
    assert r.y.min() >= 0.0 and r.y[-1] > 0.45                     # the check valve's flow >= 0; open at the end


def test_pi_tracks_the_line_current_while_the_diode_clamps():
    target = lambda t: -0.5 * smoothstep(np.asarray(t) / 2.0)     # z = −I(0): 0.5 A into the line
    r = closed_loop(transmission_line(), PI(target, kp=1.0, ki=1.0), T=20.0, dt=0.01, cells=50,
                    output=("right", 0, "effort"))
    assert np.abs(r.e[r.t > 18.0]).max() < 0.005
    assert r.y.max() <= 1.2 and r.y[-1] == pytest.approx(1.2, abs=1e-12)   # V_L clamped: the diode carries the current


def test_the_funnel_controller_is_refused_on_a_general_system():
    with pytest.raises(ValueError, match="needs the drill string's constants"):
        closed_loop(pipe(), FunnelController(Funnel(8.0, 1.0, 0.1), 5.0, 1.0), T=1.0, dt=0.01)


def test_plant_parameters_are_checked():
    from drill.numerics.timegrid import TimeGrid
    g = TimeGrid(1.0, 0.01)
    with pytest.raises(ValueError, match="input must be an index"):
        PHSPlant(None, g, system=pipe(), input=3)
    with pytest.raises(ValueError, match="output must be"):
        PHSPlant(None, g, system=pipe(), output=("middle", 0, "flow"))
    with pytest.raises(ValueError, match="needs a system"):
        PHSPlant(None, g)
