"""Example D: the acoustic pipe (linearised water hammer).  (i) A valve closed within t_c < 2ℓ/c:
the pressure at the valve rises by Joukowsky's ρcv₀ and follows the exact solution of the Riemann
invariants at order 1 (implicit Euler) and 2 (θ = ½, read at t_{k−1/2}).  (ii) A check valve
(flow >= 0: the normal cone of [0, ∞)) under a pump trip: the valve is closed exactly on the exact
closed interval (to one step at each end), holds a suction p <= 0 only while closed, and its
pressure converges at first order."""
import numpy as np
import pytest

from monotone import Partition
from monotone.phs import PHSStepper, StaggeredPHS
from monotone.phs.examples.water_hammer import (WATER, check_valve_exact, closure, joukowsky_exact, pipe,
                                                pump_trip)

RHO, K, ELL = WATER["rho"], WATER["K"], WATER["length"]
C = np.sqrt(K / RHO)
Z, OM = RHO * C, ELL / C
V0 = 1.0


def _run(N, theta, system, u):
    d = StaggeredPHS(system, N)
    y0 = d.state(effort=lambda x: 0.0, flow=lambda x: V0)          # steady flow v0, p = 0
    T = 4 * OM if system.right[0].__class__.__name__ == "Flow" else 6 * OM
    n = int(round(T / (ELL / N / C)))                              # h = Δξ/c
    return d, PHSStepper(d, theta).simulate(u, y0, Partition.uniform(T, n))


@pytest.mark.parametrize("theta, order", [(1.0, 0.9), (0.5, 1.8)])
def test_joukowsky_rise_and_convergence(theta, order):
    u = closure(V0, tc=1.0)                                        # closed within 1 s < 2ℓ/c = 1.35 s
    errs = []
    for N in (20, 40, 80, 160):
        d, tr = _run(N, theta, pipe(), u)
        p = tr.boundary_effort("right")                           # the reaction at the valve
        t_read = tr.times - (1.0 - theta) * np.r_[0.0, np.diff(tr.times)]
        errs.append(np.nanmax(np.abs(p - joukowsky_exact(t_read, u))) / Z)
        assert tr.balance_residual.max() <= 1e-12
    assert np.nanmax(p) / Z == pytest.approx(1.0, abs=1e-6)         # Joukowsky: Δp = ρ c v0
    obs = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert obs[-1] > order and errs[-1] < (0.04 if theta == 1.0 else 4e-4)


def test_check_valve_closed_intervals_and_suction():
    p_in = pump_trip(Z * V0, start=0.2, duration=1.5)             # a dip to -ρcv0 at the inlet
    perrs = []
    for N in (20, 40, 80, 160):
        d, tr = _run(N, 1.0, pipe(outlet="check", inlet_input=True), p_in)
        v = tr.flows_at(N, 0)
        p = tr.boundary_effort("right")
        ve, pe, R = check_valve_exact(tr.times, p_in, V0)
        h = tr.steps[0]
        assert v.min() >= 0.0 and np.nanmax(p) <= 0.0             # flow >= 0; the valve holds suction only
        closed, exact_closed = v[1:] == 0.0, R[1:] <= 0.0
        assert np.all(p[1:][~closed] == 0.0)                       # open: p(ℓ) = 0 exactly
        a, b = tr.times[1:][np.flatnonzero(closed)[[0, -1]]]
        ae, be = tr.times[1:][np.flatnonzero(exact_closed)[[0, -1]]]
        assert abs(a - ae) <= 2 * h and abs(b - be) <= 2 * h       # one closed interval, its ends to a step
        assert np.all(closed[np.flatnonzero(exact_closed)[2:-2]])
        perrs.append(np.nanmax(np.abs(p[1:] - pe[1:])) / Z)
        assert tr.balance_residual.max() <= 1e-12
        assert tr.dissipated.max() <= 1e-14 * Z * V0 ** 2 and tr.dissipated.min() >= -1e-14 * Z * V0 ** 2   # an ideal valve: p v = 0
    obs = np.log2(np.array(perrs[:-1]) / np.array(perrs[1:]))
    assert np.all(obs[1:] > 0.85)
